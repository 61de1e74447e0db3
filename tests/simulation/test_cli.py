"""``python -m uarm_ros.simulate``: the JSON of the issue, exit codes, plot, bag, no rclpy."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from uarm_ros.control import load_gains
from uarm_ros.model import Arm
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.cli import (
    EXIT_DONE,
    EXIT_NOT_REACHED,
    EXIT_REFUSED,
    EXIT_SETTLED_OUTSIDE,
    EXIT_SLIP,
    EXIT_USAGE,
    main,
)

EX41 = ["--arm", "config/arms/uarm2.yaml", "--active", "1", "--from", "0,0", "--to", "90,90",
        "--gains", "config/gains/table4_4.yaml"]


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    out = capsys.readouterr()
    return code, (json.loads(out.out) if out.out.strip().startswith("{") else None), out.err


def test_json_of_example_4_1(capsys):
    """The issue's fields, joints 1-based, degrees; Table 4.5 delta = 1 (1.43 / 3.22 s)."""
    code, data, _ = run_json(capsys, EX41)
    assert code == EXIT_DONE
    assert data["sequence"] == [2, 1]
    assert set(data["reach_time_s"]) == {"1", "2"} == set(data["steady_state_error_deg"])
    assert data["reach_time_s"]["2"] == pytest.approx(1.43, abs=0.03)
    assert data["reach_time_s"]["1"] == pytest.approx(3.22, abs=0.1)
    assert 0 <= data["steady_state_error_deg"]["2"] <= 0.02
    assert data["final_deg"] == pytest.approx([90.0, 90.0], abs=0.02)
    assert data["done"] is True and data["slips"] == []
    api = simulate_ptp(Arm.from_yaml("config/arms/uarm2.yaml"), "2AP", [0.0, 0.0],
                       np.deg2rad([90.0, 90.0]), load_gains("config/gains/table4_4.yaml"),
                       record=False)
    assert data["energy"] == pytest.approx(api.energy, rel=1e-6)      # (4.45), as the API
    assert data["status"] == "succeeded" and data["failure"] is None and data["reached"] is True
    # the final errors as the encoders would read them: 90 deg is 1024 counts exactly, and the
    # 0.0198 deg of joint 2 is less than the half count the encoder rounds away
    assert data["error_counts"] == {"1": 0.0, "2": 0.0}
    assert data["measured_error_deg"] == data["steady_state_error_deg"]      # true sensor
    assert data["t_end_s"] == pytest.approx(data["reach_time_s"]["1"] + 0.3, abs=1e-6)
    assert any("joint 2 locked" in e for e in data["events"])


def test_explicit_sequence_delta_and_default_gains(capsys):
    code, data, _ = run_json(capsys, ["--arm", "config/arms/uarm3.yaml", "--active", "1",
                                      "--from", "0,0,0", "--to", "90,90,90", "--sequence",
                                      "2,3,1", "--delta", "1,1,1,1", "--tol", "0.05"])
    assert code == EXIT_DONE and data["sequence"] == [2, 3, 1] and data["lock_tol_deg"] == 0.05
    assert data["du"] == [1.0, 1.0, 1.0, 1.0]


def test_not_reached_by_max_time_exits_1(capsys):
    code, data, err = run_json(capsys, EX41 + ["--max-time", "2"])
    assert code == EXIT_NOT_REACHED and data["done"] is False and data["reach_time_s"]["1"] is None
    assert data["status"] == "failed" and data["failure"] == "timeout"
    assert "not every joint reached its set-point within 2 s: joints [1] short by {1: +" in err
    assert "(tolerance 0.0200 deg)" in err and "stopped at [" in err


def test_refused_motion_exits_3(capsys, tmp_path):
    """A 2-link arm whose M_21 = I2 + m2 lc2^2 + m2 l1 lc2 cos q2 vanishes at q2 = 180 deg
    (0.0225 + 0.0225 - 0.045): the P motion is refused there (Theorem 4.2)."""
    arm = tmp_path / "arm.yaml"
    arm.write_text("links:\n  - {mass: 1, inertia: 0.1, length: 0.3, com: 0.15}\n"
                   "  - {mass: 1, inertia: 0.0225, length: 0.3, com: 0.15}\n")
    args = ["--arm", str(arm), "--active", "1", "--from", "0,180", "--to", "90,90"]
    code, data, err = run_json(capsys, args)          # the guard's rollout meets it first
    assert code == EXIT_REFUSED and data["guard"] == "refused" and "status" not in data
    assert "refused before moving" in err and "not controllable" in err
    code, data, err = run_json(capsys, args + ["--no-guard"])
    assert code == EXIT_REFUSED and data["status"] == "rejected"     # before anything moved
    assert data["energy"] == 0.0 and data["reach_time_s"] == {"1": None, "2": None}
    assert "the run failed" in err and "not controllable" in err


def test_slip_exits_4_and_the_guard_prevents_it(capsys, tmp_path):
    """A-motion gains with P = 200: joint 1's A motion asks joint 2's brake for more than it holds.
    Unguarded and without the controller's brake limit the brake slips (exit 4); unguarded
    with it the brake holds (the controller scaled joint 1's torque, and says so); the guard
    refuses the sequence, naming the brake, and runs a plan whose step the brakes hold
    (exit 0)."""
    gains = tmp_path / "g.yaml"
    gains.write_text("gains:\n  P: {gamma: 10, p: 10, eps: 0.2}\n  A: {gamma: 30, p: 200, eps: 0.2}\n")
    args = ["--arm", "config/arms/uarm3.yaml", "--active", "1", "--from", "0,0,0", "--to",
            "90,0,0", "--gains", str(gains), "--plant", "uarm", "--max-time", "5"]
    code, data, err = run_json(capsys, args + ["--no-guard", "--no-brake-limit"])
    assert code == EXIT_SLIP and data["slips"] == [2]
    assert "the brake of joint(s) [2] slipped" in err
    code, data, err = run_json(capsys, args + ["--no-guard"])
    assert data["slips"] == [] and code != EXIT_SLIP
    assert "the controller scaled its torques in " in data["message"], data["message"]
    assert "so that the brakes would hold (joint 2's was asked up to " in data["message"]
    code, data, err = run_json(capsys, args)
    assert code == 0, err
    assert data["guard"] == "plan" and "joint 2's brake would slip" in data["guard_message"]


@pytest.mark.parametrize("extra, match", [
    (["--from", "0"], r"--from: expected 2 values in degrees"),
    (["--delta", "1,2"], r"--delta '1,2': one factor or four"),
    (["--delta", "0"], r"--delta '0': one factor or four"),
    (["--dt", "-1"], r"--dt -1.0: expected a finite number > 0"),
    (["--sequence", "1,2"], r"sequence \[1, 2\]: expected every joint"),
    (["--gains", "nope.yaml"], r"nope.yaml: cannot read the gains file"),
    (["--plant", "nope.yaml"], r"--plant: nope.yaml: cannot read the plant file"),
    (["--active", "1,2"], r"every joint is active"),
    (["--wrap", "3"], r"--wrap: joint 3 does not exist"),
    (["--bag-every", "0"], r"--bag-every 0: expected an integer >= 1"),
])
def test_bad_arguments_exit_2(capsys, extra, match):
    import re

    code = main(EX41 + extra)
    err = capsys.readouterr().err
    assert code == EXIT_USAGE and re.search(match, err), err


def test_missing_set_point_and_bad_bag_dir(capsys, tmp_path):
    assert main(["--arm", "config/arms/uarm2.yaml", "--active", "1", "--from", "0,0"]) == EXIT_USAGE
    assert "--to DEG,...: the set-point is required" in capsys.readouterr().err
    existing = tmp_path / "bag"
    existing.mkdir()
    assert main(EX41 + ["--bag", str(existing)]) == EXIT_USAGE
    assert "exists; a bag is always written to a new directory" in capsys.readouterr().err


def test_plot_and_bag_read_back_by_the_bag_tool(capsys, tmp_path):
    """--plot writes Figure 4.5; --bag writes a rosbag2 that ``uarm_ros.bag info/plot`` reads:
    the graph's topics, one message per written cycle."""
    from uarm_ros.recording.bagtool import main as bag_main

    png, bag = tmp_path / "fig.png", tmp_path / "run"
    assert main(EX41 + ["--plot", str(png), "--bag", str(bag), "--bag-every", "10"]) == EXIT_DONE
    capsys.readouterr()
    assert png.stat().st_size > 20_000
    assert bag_main(["info", str(bag), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    counts = {t["name"]: t["count"] for t in info["topics"]}
    # cycles at t = 0 .. 3.589 s: 3590 rows, one in 10 written
    assert counts["/uarm/joint_states"] == counts["/uarm/plant/true_state"] == 359
    assert counts["/uarm/controller/mode"] == 2 and counts["/uarm/robot_description"] == 1
    assert {"/uarm/controller/actuation", "/uarm/controller/coupling",
            "/uarm/trajectory/reference"} <= set(counts)
    out = tmp_path / "bag.png"
    assert bag_main(["plot", str(bag), "--out", str(out)]) == 0
    assert "note:" not in capsys.readouterr().err           # every axes had its data


def test_bag_messages_follow_the_topic_layouts(tmp_path):
    from uarm_ros.recording.bagfile import read_messages

    bag = tmp_path / "run"
    assert main(EX41 + ["--bag", str(bag), "--bag-every", "100"]) == EXIT_DONE
    msgs = list(read_messages(bag))
    act = [m.msg for m in msgs if m.topic == "/uarm/controller/actuation"]
    assert list(act[0].name) == ["joint1", "joint2"]
    assert act[0].position.tolist() == [0.0, 0.0] and act[-1].position.tolist() == [0.0, 1.0]
    assert act[-1].effort[1] == 0.0
    modes = [json.loads(m.msg.data) for m in msgs if m.topic == "/uarm/controller/mode"]
    assert modes[0]["strategy"] == "P" and modes[0]["controlled"] == [2]
    assert modes[1] == {"id": 1, "controller": "vsc", "strategy": "A", "controlled": [1],
                        "locked": [2], "trajectory": "setpoint"}
    js = [m for m in msgs if m.topic == "/uarm/joint_states"]
    stamp = js[1].msg.header.stamp
    assert stamp.sec + stamp.nanosec * 1e-9 == pytest.approx(0.1) and js[1].t_ns == 100_000_000
    assert np.isfinite(js[-1].msg.position).all()


def test_cartesian_mode(capsys):
    code = main(["--arm", "config/arms/uarm2.yaml", "--active", "1", "--from", "90,90",
                 "--cartesian", "x", "--amplitude", "0.13", "--duration", "2", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == EXIT_DONE and data["completed"] and data["max_error_after_1s_m"] < 5e-5
    code = main(["--arm", "config/arms/uarm2.yaml", "--active", "1", "--from", "90,90",
                 "--cartesian", "x", "--amplitude", "0.26", "--duration", "2"])
    assert code == EXIT_REFUSED and "the run stopped" in capsys.readouterr().err


def test_text_output_and_entry_point_without_rclpy():
    """The entry point runs as a module and pulls in no ROS package."""
    code = ("import sys, runpy\n"
            "sys.argv = ['simulate'] + " + repr(EX41) + "\n"
            "try:\n"
            "    runpy.run_module('uarm_ros.simulate', run_name='__main__')\n"
            "except SystemExit as e:\n"
            "    assert e.code == 0, e.code\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', "
            "'sensor_msgs', 'rosidl_runtime_py'))\n"
            "print('ROS:', bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "ROS: []" in out.stdout
    assert "sequence {2,1} (P-A) on the ideal plant" in out.stdout
    assert "energy (4.45)" in out.stdout


def test_progress_bar_only_after_a_second_and_erased():
    import io

    from uarm_ros.simulation.cli import ProgressBar

    s = io.StringIO()
    quick = ProgressBar(s, after=60.0)
    quick(1.0, 10.0)
    quick.close()
    assert s.getvalue() == ""
    bar = ProgressBar(s, after=0.0)
    bar(2.5, 10.0)
    assert "[#######" in s.getvalue() and "t =   2.500 s of at most 10 s" in s.getvalue()
    bar.close()
    assert s.getvalue().endswith("\r")


def test_animate_writes_the_run(tmp_path, capsys):
    """--animate: Appendix B's movie of the run; its frames follow the run's clock."""
    from PIL import Image

    gif = tmp_path / "ex4_1.gif"
    assert main(EX41 + ["--animate", str(gif), "--animate-speed", "4",
                        "--animate-size", "320x320"]) == EXIT_DONE
    err = capsys.readouterr().err
    assert f"animation: {gif} (" in err and "4x real time" in err
    with Image.open(gif) as im:
        assert im.size == (320, 320) and im.n_frames > 5
    assert main(EX41 + ["--animate", str(tmp_path / "x.gif"), "--animate-fps", "30"]) == EXIT_USAGE
    assert "fps 30: GIF frame delays are whole hundredths of a second" in capsys.readouterr().err


def test_delta_0_5_settles_outside_its_band_and_says_so(capsys):
    """Table 4.5's third row (tests/simulation/test_tables.py): joint 1 crosses its band at
    speed, counts as reached, and is 0.88 deg (10 counts) off when judged 0.3 s later: status
    settled_outside, exit 5, and the message says which joint left its band by how much."""
    code, data, err = run_json(capsys, EX41 + ["--delta", "0.5"])
    assert code == EXIT_SETTLED_OUTSIDE
    assert data["status"] == "settled_outside" and data["done"] is False and data["reached"]
    assert data["steady_state_error_deg"]["1"] == pytest.approx(-0.8803, abs=1e-3)
    assert data["error_counts"]["1"] == pytest.approx(-0.8803 / (360 / 4096), abs=0.5)
    assert "joint 1 reached at 2.937 s (error -0.0084 deg), then left its band by 0.8603 deg" \
        in data["message"]
    assert data["message"] in err


def test_a_pid_run_at_delta_0_5_settles_outside_its_band(capsys, tmp_path):
    """The PID (4.9) with our default gains at delta = 0.5 ends 4.08 deg off: never "done"."""
    gains = tmp_path / "pid.yaml"
    gains.write_text("gains:\n" + "".join(f"  {s}: {{kp: 100, kd: 20, ki: 0}}\n"
                                          for s in ("P", "AP", "A")))
    code, data, _ = run_json(capsys, EX41[:-1] + [str(gains), "--delta", "0.5"])
    assert code == EXIT_SETTLED_OUTSIDE and data["status"] == "settled_outside"
    assert data["steady_state_error_deg"]["1"] == pytest.approx(4.08, abs=0.01)
    assert "joint 1 reached at" in data["message"]


def test_a_plug_in_law_runs_by_name(capsys, monkeypatch):
    """--law: a plug-in of the library (the test plug-ins' PD law, kp 100, kd 20) drives
    joint 1 of the 3-link UARM to 30 deg on the ideal plant; a bad name or parameter is a
    usage error with the reason."""
    from tests.control import plugins
    from uarm_ros.control import library

    monkeypatch.setattr(library, "installed_entry_points", plugins.entry_points)
    argv = ["--arm", "config/arms/uarm3.yaml", "--active", "1", "--from", "0,0,0",
            "--to", "30,0,0", "--max-time", "5"]
    code, data, _ = run_json(capsys, [*argv, "--law", "zero(kp=100, kd=20)"])
    assert code == EXIT_DONE, data["message"]
    assert abs(data["steady_state_error_deg"]["1"]) <= 0.05
    assert main([*argv, "--law", "zero(kp=-1)"]) == EXIT_USAGE
    assert "--law: zero: kp: -1 1/s^2 is out of range; allowed [0, 10000] 1/s^2" in \
        capsys.readouterr().err
    assert main([*argv, "--law", "lqr"]) == EXIT_USAGE
    assert "--law: lqr: no control law of that name; known: vsc, pid" in capsys.readouterr().err
