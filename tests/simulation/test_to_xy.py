"""``simulate --to-xy X,Y``: a Cartesian set-point through inverse kinematics (issue 14 item 1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uarm_ros.model import Arm, JointRoles, cartesian_tolerance, inverse_kinematics
from uarm_ros.simulation.cli import EXIT_DONE, EXIT_USAGE, main

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")


def to_xy(point: str = "0.3,0.4", *extra: str) -> list[str]:
    return ["--arm", "config/arms/uarm3.yaml", "--active", "1", "--from", "0,0,0", "--to-xy",
            point, "--gains", "config/gains/table4_11.yaml", *extra]


TO_XY = to_xy("0.3,0.4", "--json")


def run(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, (json.loads(out.out) if out.out.strip().startswith("{") else None), out.err


def test_to_xy_on_the_ideal_plant_ends_with_the_tip_within_the_control_tolerance(capsys):
    """The 3-link UARM from [0, 0, 0] to the point (0.3, 0.4) m: q^d is IK's nearest member
    (one active joint), every joint reaches it within 0.02 deg, so the tip is within
    cartesian_tolerance = 0.02 deg x (0.726 + 0.464 + 0.256) m = 0.505 mm of the point
    (measured 0.23 mm)."""
    code, data, _ = run(capsys, TO_XY)
    assert code == EXIT_DONE and data["done"] is True
    ik = data["ik"]
    expected = inverse_kinematics(UARM3, JointRoles.parse("3APP"), (0.3, 0.4), np.zeros(3))
    assert ik["q_goal_deg"] == pytest.approx(np.degrees(expected.q), abs=1e-9)
    assert ik["rule"] == "nearest" and ik["target_m"] == [0.3, 0.4]
    assert ik["tip_tolerance_m"] == pytest.approx(cartesian_tolerance(UARM3, math.radians(0.02)))
    tip = UARM3.tip(np.radians(data["final_deg"]))
    assert ik["tip_m"] == pytest.approx(tip.tolist(), abs=1e-6)
    assert ik["tip_error_m"] == pytest.approx(np.hypot(*(tip - [0.3, 0.4])), abs=1e-6)
    assert ik["tip_error_m"] <= ik["tip_tolerance_m"]
    assert all(abs(e) <= 0.02 + 1e-9 for e in data["steady_state_error_deg"].values())


def test_to_xy_on_the_uarm_plant_with_encoders(capsys):
    """The testbed's plant (friction, motor limit, brakes, power cut) with the encoders and the
    project's lock criterion there, half a count (0.044 deg; tests/simulation/test_robustness):
    done, and the true final errors within one count put the tip within
    cartesian_tolerance(one count) = 2.2 mm (measured 0.56 mm)."""
    code, data, _ = run(capsys, TO_XY + ["--plant", "uarm", "--sensor", "encoder", "--tol",
                                         f"{180 / 4096!r}", "--max-time", "20"])
    assert code == EXIT_DONE and data["done"] and data["slips"] == []
    one_count = 2 * math.pi / 4096
    assert data["ik"]["tip_error_m"] <= cartesian_tolerance(UARM3, one_count)
    assert all(abs(e) <= math.degrees(one_count) for e in data["steady_state_error_deg"].values())


def test_to_xy_on_the_uarm_plant_reaches_the_ideal_plants_tolerance(capsys):
    code, data, _ = run(capsys, TO_XY + ["--plant", "uarm", "--tol", "0.02", "--max-time", "15"])
    assert code == EXIT_DONE and data["ik"]["tip_error_m"] <= data["ik"]["tip_tolerance_m"]


def test_to_xy_text_output_and_errors(capsys):
    code = main(to_xy())
    out = capsys.readouterr().out
    assert code == EXIT_DONE
    assert "target (0.3, 0.4) m: q^d = [" in out and "deg by IK (nearest:" in out
    assert "mm from the target (joints within 0.02 deg: within 0.505 mm)" in out
    code, _, err = run(capsys, to_xy("0.9,0.1"))
    assert code == EXIT_USAGE
    assert "--to-xy: point (0.9, 0.1) m is out of reach: it is 0.905539 m from the base and the " \
           "tip reaches the disk r <= 0.726 m around it" in err
    for bad, match in (("0.3", "expected two finite numbers X,Y"),
                       ("a,b", "expected X,Y in metres")):
        code, _, err = run(capsys, to_xy(bad))
        assert code == EXIT_USAGE and match in err
    code, _, err = run(capsys, TO_XY + ["--to", "1,2,3"])
    assert code == EXIT_USAGE and "give one set-point: --to, --to-xy or --cartesian" in err
