"""``move`` through via points (section 4.8.2's cubic spline follower): the command, its
refusals with their positions, the robot's trajectory goal, and the spline's overshoot.

Arm: the UARM of Table 4.17 (config/arms/uarm3.yaml, limits +-120 deg) as 3APP."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from uarm_ros.control import CubicSplineTrajectory
from uarm_ros.model import Arm, JointRoles
from uarm_ros.sequencing import ArmSpec, CommandError, Move, compile_command
from uarm_ros.sequencing.graph_robot import GraphRobot
from uarm_ros.sequencing.limits import MAX_VIA_POINTS

ROOT = Path(__file__).resolve().parents[2]
UARM3 = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")
APP = ArmSpec.from_arm(UARM3, "3APP")
DEG = math.pi / 180


def test_move_through_via_points_in_degrees_and_seconds():
    cmd = compile_command("move(1, [30, 60, 45], [1s, 2500ms, 4])", APP)
    assert isinstance(cmd, Move)
    assert (cmd.joint, cmd.profile) == (0, "cubic")              # cubic is the default
    assert cmd.target == pytest.approx(45 * DEG, rel=1e-15)
    assert cmd.duration == 4.0
    assert cmd.via == pytest.approx((30 * DEG, 60 * DEG), rel=1e-15)
    assert cmd.via_times == (1.0, 2.5)
    lin = compile_command("move(2, [10], [2], linear)", APP)
    assert isinstance(lin, Move)
    assert (lin.joint, lin.profile, lin.via, lin.via_times, lin.duration) == (1, "linear", (),
                                                                              (), 2.0)
    assert lin.target == pytest.approx(10 * DEG, rel=1e-15)


@pytest.mark.parametrize(("text", "column", "match"), [
    ("move(1, [30, 60, 45], [1, 2.5, 2.5])", 32,
     r"time 3: 2.5 \(2.5 s\) is not after time 2 \(2.5 s\); the times of the points must "
     r"increase strictly"),
    ("move(1, [30, 60], [2, 1])", 23, r"time 2: 1 \(1 s\) is not after time 1 \(2 s\)"),
    ("move(1, [30, 130, 45], [1, 2, 3])", 14,
     r"angle 2: 130 deg is outside the limits of joint 1, \[-120, 120\] deg"),
    ("move(1, [30, 60], [1, 2, 3])", 19, r"2 angles and 3 times; give one time"),
    ("move(1, [30, 60], 2)", 19, r"through via points the times are a list"),
    ("move(1, 30, [1, 2])", 9, r"through via points the angles are a list"),
    ("move(1, [], [])", 9, r"give at least one angle"),
    ("move(1, [30, 60], [0, 1])", 20, r"time 1: 0 must be a positive duration"),
    ("move(1, [30, 60], [1, 2], quintic)", 27,
     r"profile 'quintic' goes straight to one target; through via points the profile is "
     r"cubic \(the default\) or linear"),
    ("move(1, [30, 1rad], [1, 2m])", 25, r"time 2: unit 'm' is not a time unit"),
])
def test_via_point_refusals_say_where_and_why(text, column, match):
    with pytest.raises(CommandError, match=match) as info:
        compile_command(text, APP)
    assert (info.value.line, info.value.column) == (1, column), str(info.value)


def test_too_many_via_points_is_refused_at_the_first_point_too_many():
    n = MAX_VIA_POINTS + 1
    angles = ", ".join(["1"] * n)
    times = ", ".join(str(k + 1) for k in range(n))
    text = f"move(1, [{angles}], [{times}])"
    with pytest.raises(CommandError, match=rf"{n} points; the limit of one move through via "
                                           rf"points is {MAX_VIA_POINTS}") as info:
        compile_command(text, APP)
    assert info.value.column == 10 + 3 * MAX_VIA_POINTS          # "1, " per point
    ok = ", ".join(["1"] * MAX_VIA_POINTS)
    okt = ", ".join(str(k + 1) for k in range(MAX_VIA_POINTS))
    assert len(compile_command(f"move(1, [{ok}], [{okt}])", APP).via) == MAX_VIA_POINTS - 1


def test_graph_robot_sends_the_via_points_of_the_moved_joint():
    sent: list[str] = []
    q = np.array([0.1, 0.2, -0.3])
    robot = GraphRobot(UARM3, JointRoles.parse("3APP"), send_goal=lambda t: None,
                       send_mode=lambda t: None, send_trajectory=sent.append,
                       joint_state=lambda: q, clock=lambda: 0.0)
    robot.start_move(0, 45 * DEG, 4.0, None, (30 * DEG, 60 * DEG), (1.0, 2.5))
    goal = json.loads(sent[-1])
    assert goal["joints"] == [1] and goal["profile"] == "cubic"
    assert goal["via"] == [[pytest.approx(30 * DEG, rel=1e-15)],
                           [pytest.approx(60 * DEG, rel=1e-15)]]
    assert goal["via_times"] == [1.0, 2.5] and goal["duration"] == 4.0
    assert goal["start"] == [0.1]
    # a passive joint is controlled through the coupling (strategy P): its reference is the
    # one controlled coordinate, through its via point
    robot.start_move(1, 20 * DEG, 2.0, "linear", (10 * DEG,), (1.0,))
    goal = json.loads(sent[-1])
    assert goal["joints"] == [2] and goal["profile"] == "linear" and goal["start"] == [0.2]
    assert goal["via"] == [[pytest.approx(10 * DEG, rel=1e-15)]] and goal["via_times"] == [1.0]


def test_spline_passes_its_via_points_and_starts_and_ends_at_rest():
    times = [0.0, 1.0, 2.5, 4.0]
    points = np.array([[0.0], [30 * DEG], [60 * DEG], [45 * DEG]])
    s = CubicSplineTrajectory(times, points)
    for t, p in zip(times[:-1], points[:-1], strict=True):
        assert abs(s.sample(t).q[0] - p[0]) <= 1e-9
    assert abs(s.sample(4.0 - 1e-12).q[0] - points[-1][0]) <= 1e-9
    assert abs(s.sample(0.0).qd[0]) <= 1e-12                         # clamped: zero velocity
    assert abs(s.sample(4.0 - 1e-12).qd[0]) <= 1e-9
    # the extremes: dense sampling never exceeds them, and comes within 1e-6 rad of them
    lo, hi = s.extremes()
    dense = np.array([s.sample(float(t)).q[0] for t in np.linspace(0.0, 4.0, 400_001)])
    assert dense.min() >= lo[0] - 1e-12 and dense.max() <= hi[0] + 1e-12
    assert dense.max() - hi[0] > -1e-6 and dense.min() - lo[0] < 1e-6
    assert hi[0] > 60 * DEG + 1e-3                   # it overshoots the 60 deg via point
