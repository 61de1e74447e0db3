"""``python -m uarm_ros.plan``: JSON, text, plot, exit codes and one-line reasons."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.planning.conftest import BINS, ENCLOSED, UARM2
from uarm_ros.planning.cli import main

BASE = ["--arm", UARM2, "--active", "1", "--from", "0,0", "--to", "90,0", "--obstacles", BINS]


def test_json_is_exactly_the_issue_schema(capsys):
    assert main(BASE + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"path", "switches", "resolution_deg"}     # + issue 14's resolutions
    assert out["resolution_deg"] == {"map": 1.0, "A": 1.0, "P": 1.0}
    assert out["switches"] == len(out["path"]) - 1 == 2
    assert [e["strategy"] for e in out["path"]] == ["P", "A", "P"]
    assert [e["controlled"] for e in out["path"]] == [[2], [1], [2]]     # 1-based
    for e in out["path"]:
        assert set(e) == {"strategy", "controlled", "to_deg"} and len(e["to_deg"]) == 2
    assert out["path"][-1]["to_deg"] == [90.0, 0.0]
    assert out["path"][0]["to_deg"][1] == pytest.approx(80.0, abs=3.0)


def test_text_output_and_plot(tmp_path, capsys):
    png = tmp_path / "plan.png"
    assert main(BASE + ["--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("3 motions, 2 switches")
    assert "2. A  controlled [1]" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_path_exits_1_with_one_line(capsys):
    argv = BASE[:-1] + [ENCLOSED, "--json"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("plan: no path: goal [90, 0] deg is enclosed")
    assert captured.err.count("\n") == 1


@pytest.mark.parametrize("change, match", [
    (["--arm", "config/arms/none.yaml"], "cannot read the arm file"),
    (["--active", "1,2"], "every joint is active"),
    (["--active", "5"], "joint 5 does not exist"),
    (["--from", "0,0,0"], "--from: expected 2 values"),
    (["--to", "a,b"], "--to: 'a,b' is not a comma-separated list"),
    (["--obstacles", "config/obstacles/none.yaml"], "cannot read the obstacle file"),
    (["--resolution", "0"], "--resolution 0.0: expected a cell size"),
    (["--margin", "-1"], "--margin -1.0"),
    (["--max-segments", "0"], "--max-segments 0"),
    (["--plant", "uarm"], "--plant: only with --execute"),
    (["--sensor", "encoder", "--tolerance", "2"], "--sensor, --tolerance: only with --execute"),
    (["--execute", "--plant", "bogus"], "--plant 'bogus': plant preset 'bogus'; allowed"),
    (["--execute", "--plant", "config/plant/none.yaml"], "cannot read the plant file"),
    (["--execute", "--gains", "config/gains/none.yaml"], "cannot read the gains file"),
    (["--execute", "--tolerance", "-1"], "--tolerance -1.0: expected a deviation >= 0 deg"),
    (["--execute", "--dt", "0"], "--dt 0.0: expected a step in (0, 0.01] s"),
    (["--animate", "x.gif"], "--animate: only with --execute"),
    (["--execute", "--animate", "x.gif", "--animate-fps", "30"], "fps 30: GIF frame delays"),
])
def test_bad_arguments_exit_2(change, match, capsys):
    argv = list(BASE)
    flag = change[0]
    if flag in argv:
        argv[argv.index(flag) + 1] = change[1]
    else:
        argv += change
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("plan: error: ") and err.count("\n") == 1
    assert match in err


def test_gravity_arm_exits_2(tmp_path, capsys):
    arm = tmp_path / "heavy.yaml"
    arm.write_text(open(UARM2).read().replace("gravity: 0.0", "gravity: 9.81"))
    argv = list(BASE)
    argv[1] = str(arm)
    assert main(argv) == 2
    assert "section 5.2" in capsys.readouterr().err


def test_entry_point_runs_as_a_module():
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-m", "uarm_ros.plan", *BASE, "--json"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["switches"] == 2
    bad = subprocess.run([sys.executable, "-m", "uarm_ros.plan", *BASE[:-1], ENCLOSED],
                         capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 1 and "enclosed" in bad.stderr


# ------------------------------------------------------------------ --execute
EXEC = BASE + ["--margin", "0.01", "--execute"]


def test_execute_json_reports_the_closed_loop_and_plots_it(tmp_path, capsys):
    """Section 5.3's plan run closed loop on the ideal plant (the default): the plan's JSON plus
    an "executed" object; the plot overlays the executed path on Figures 5.5/5.6."""
    png = tmp_path / "executed.png"
    gif = tmp_path / "executed.gif"
    assert main(EXEC + ["--json", "--plot", str(png), "--no-progress", "--animate", str(gif),
                        "--animate-speed", "8", "--animate-size", "320x320"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"path", "switches", "resolution_deg", "executed"}
    ex = out["executed"]
    assert {"max_deviation_deg", "min_clearance_m", "collisions", "final_error_deg",
            "completed", "events", "simulated_s", "wall_s"} <= set(ex)
    assert ex["plant"] == "ideal" and ex["sensor"] == "true" and ex["completed"]
    assert ex["steps_run"] == ex["steps"] == 20   # 19 planned + the closing A step
    assert 0.0 < ex["max_deviation_deg"] <= 0.6                   # as the API test
    assert ex["min_clearance_m"] >= 0.01 and ex["collisions"] == 0
    assert len(ex["final_error_deg"]) == 2 and abs(ex["final_error_deg"][1]) <= 0.02
    assert ex["tolerance_deg"] == 1.0 and ex["deviates"] is False
    assert ex["events"] == []
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    from uarm_ros.visualization import frame_times

    with Image.open(gif) as im:          # 0.4 s of the run per frame, then the last sample
        expected = len(frame_times(0.0, ex["simulated_s"], 20, 8))
        assert abs(im.n_frames - expected) <= 1 and im.size == (320, 320)


def test_execute_beyond_the_tolerance_exits_3(capsys):
    assert main(EXEC + ["--tolerance", "0.1"]) == 3
    captured = capsys.readouterr()
    assert "executed 20 of 20 steps on the ideal plant (true sensor)" in captured.out
    assert "DEVIATES" in captured.out
    assert captured.err.startswith("plan: the execution failed its check: the executed path "
                                   "deviates")
    assert "(tolerance 0.1 deg)" in captured.err


def test_execute_on_the_uarm_plant_with_encoders(capsys):
    argv = EXEC + ["--plant", "uarm", "--sensor", "encoder", "--tolerance", "3", "--json"]
    assert main(argv) == 0
    ex = json.loads(capsys.readouterr().out)["executed"]
    assert ex["plant"] == "uarm" and ex["sensor"] == "encoder"
    assert ex["collisions"] == 0 and ex["slips"] == [] and ex["min_clearance_m"] >= 0.01
    assert 1.0 < ex["max_deviation_deg"] <= 3.0                  # measured 2.2
    assert abs(ex["final_error_deg"][1]) <= 0.18                  # two encoder counts
