"""``python -m uarm_ros.robustness``: its output (table, JSON, plot) on a few seeded runs, and
its refusals (exit 2, one line on stderr)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from uarm_ros.simulation.robustness_cli import EXIT_OK, EXIT_USAGE, main


def test_json_table_and_plot(capsys, tmp_path):
    """3 rows of du (seed 1996, all four factors in [0.5, 2]) for both laws: the JSON has the
    summaries and every run; VSC 3/3, PID 2/3 (row 1 settles outside its band, as in
    tests/simulation/test_robustness.py), 3/3 when judged 3 s after reaching (--settle 3);
    the plot is a PNG."""
    png = tmp_path / "mc.png"
    argv = ["--example", "4.1", "--samples", "3", "--jobs", "1"]
    assert main([*argv, "--json", "--plot", str(png)]) == EXIT_OK
    out = json.loads(capsys.readouterr().out)
    assert out["samples"] == 3 and out["seed"] == 1996 and out["vary"] == "m=0.5:2,l=0.5:2,lc=0.5:2,I=0.5:2"
    assert out["band_deg"] == pytest.approx(0.02, abs=1e-12) and out["settle_s"] == 0.3
    assert out["laws"]["vsc"]["converged"] == 3 and out["laws"]["pid"]["converged"] == 2
    assert out["laws"]["vsc"]["final_error_worst_deg"] <= 0.02
    assert 3.0 < out["laws"]["vsc"]["reach_time_worst_s"] < 3.4
    assert [(r["law"], r["index"]) for r in out["runs"] if not r["converged"]] == [("pid", 1)]
    assert len(out["runs"]) == 6 and all(len(r["du"]) == 4 for r in out["runs"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert main(argv) == EXIT_OK
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("Example 4.1: 3 samples of du (m=0.5:2,l=0.5:2,lc=0.5:2,I=0.5:2), seed 1996; "
                        "converged: within +-0.02 deg and at rest 0.3 s after reaching")
    assert lines[2].split()[:3] == ["vsc", "3/3", "(100%)"]
    assert lines[3].split()[:3] == ["pid", "2/3", "(67%)"]
    assert lines[4].strip() == "not converged: 1 settled_outside"
    assert lines[5].strip().startswith("e.g. row 1, du = [0.663, 1.352, 0.552, 0.812]: settled "
                                       "outside its band")
    assert main([*argv, "--laws", "pid", "--settle", "3", "--json"]) == EXIT_OK
    slow = json.loads(capsys.readouterr().out)["laws"]["pid"]       # judged 3 s after reaching
    assert slow["converged"] == 3 and slow["final_error_worst_deg"] <= 0.02


def test_a_custom_example_and_a_gains_file_per_law(capsys, tmp_path):
    """--arm/--active/--from/--to as simulate takes them, and pid=FILE: a stiffer PID
    (kp 400, kd 40) on uarm2 [0,0] -> [0,60] deg, only m varied."""
    pid = tmp_path / "pid.yaml"
    pid.write_text("gains:\n  P: {kp: 400, kd: 40, ki: 0}\n  A: {kp: 400, kd: 40, ki: 0}\n")
    assert main(["--arm", "config/arms/uarm2.yaml", "--active", "1", "--from", "0,0",
                 "--to", "0,60", "--laws", f"pid={pid}", "--vary", "m=0.8:1.25",
                 "--samples", "2", "--jobs", "1", "--json"]) == EXIT_OK
    out = json.loads(capsys.readouterr().out)
    assert list(out["laws"]) == ["pid"] and out["laws"]["pid"]["runs"] == 2
    assert all(r["du"][1:] == [1.0, 1.0, 1.0] and 0.8 <= r["du"][0] < 1.25 for r in out["runs"])


@pytest.mark.parametrize(("argv", "message"), [
    (["--laws", "vsc,lqr"], "lqr: no control law of that name; known: vsc, pid (plug-ins: entry "
                              "points of group 'uarm_ros.control_laws')"),
    (["--vary", "m=2:0.5"], "m=2:0.5; a range LOW:HIGH of factors with 0 < LOW <= HIGH"),
    (["--vary", "m=0:1"], "m=0:1; a range"),
    (["--vary", "m=a:b"], "LOW and HIGH must be numbers"),
    (["--vary", "mass=0.5:2"], "unknown parameter 'mass'; allowed: m, l, lc, I"),
    (["--vary", "m"], "expected NAME=LOW:HIGH"),
    (["--laws", "pid=config/gains/table4_4.yaml"], "entries of another law"),
    (["--example", "4.9"], "example: '4.9'; known: 4.1"),
    (["--samples", "0"], "--samples 0: expected an integer >= 1"),
    (["--jobs", "0"], "--jobs 0: expected an integer >= 1"),
    (["--settle", "-1"], "--settle -1.0: expected a finite number >= 0"),
    (["--active", "1"], "--active: only with --arm"),
    (["--from", "0,0,0"], "--from: expected 2 values in degrees"),
    (["--gravity", "nan"], "--gravity nan: expected a finite number"),
    (["--arm", "config/arms/uarm2.yaml", "--active", "1"], "--arm needs --from, --to"),
])
def test_bad_arguments_exit_2_with_one_line(capsys, argv, message):
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.startswith("robustness: ") and message in err
    assert err.count("\n") == 1


def test_the_module_runs_with_a_progress_bar():
    """The entry point, as a user runs it: the table on stdout, the bar ("k/N runs") on stderr."""
    p = subprocess.run([sys.executable, "-m", "uarm_ros.robustness", "--samples", "1",
                        "--jobs", "1", "--laws", "vsc", "--progress"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "vsc        1/1 (100%)" in p.stdout
    assert "1/1 runs" in p.stderr


def test_ctrl_c_stops_the_workers_with_one_line():
    """SIGINT once the first runs are done (waited for on the progress bar, not a fixed
    sleep): exit 130, one line saying how many runs were done, no worker's traceback."""
    import signal
    import time

    # SIGINT at its default in the child: a test run started in the background (nohup, &)
    # inherits it ignored, and Python then installs no KeyboardInterrupt (the CLI, rightly,
    # ran all 200 runs and exited 0)
    p = subprocess.Popen([sys.executable, "-m", "uarm_ros.robustness", "--samples", "200",
                          "--jobs", "2", "--laws", "vsc", "--progress"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert p.stderr is not None
    seen = ""
    deadline = time.monotonic() + 240
    while "runs" not in seen and time.monotonic() < deadline:
        ch = p.stderr.read(1)
        if not ch:
            break
        seen += ch
    assert "runs" in seen, seen
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    err = (seen + err).replace("\r", "\n")
    assert p.returncode == 130, err
    assert "Traceback" not in err and out == ""
    last = [line for line in err.splitlines() if line.strip()][-1]
    assert last.startswith("robustness: interrupted after ") and last.endswith(
        " of 200 runs; nothing printed"), err


def test_a_one_value_range_is_table_4_5s_delta_column(capsys):
    """--vary all=2:2 with one sample is Table 4.5's delta = 2 run (as
    tests/simulation/test_tables.py has it: joint 2 at 1.293 s, joint 1 at 3.124 s; the text
    1.32 and 3.14 s)."""
    assert main(["--vary", "all=2:2", "--samples", "1", "--laws", "vsc", "--jobs", "1",
                 "--json"]) == EXIT_OK
    run = json.loads(capsys.readouterr().out)["runs"][0]
    assert run["du"] == [2.0, 2.0, 2.0, 2.0] and run["converged"]
    assert run["reach_time_s"]["1"] == pytest.approx(3.124, abs=1e-3)
    assert run["reach_time_s"]["2"] == pytest.approx(1.293, abs=1e-3)
