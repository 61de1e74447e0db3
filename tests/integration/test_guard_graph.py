"""The guard on the graph (issue 9): the real nodes in lockstep on the "uarm" plant with the
4096-count encoders. Before a ptp, a move of a passive joint or a plan's steps the sequencer
has the guard (uarm_ros/control/guard.py) predict the motion in its planning worker process;
the status says what it decided: the sequence chosen among the limit-respecting ones, a
plan instead, or a refusal before any torque.

- The issue's scenario ``seq(ptp(0, 45, -30), wait(0.2))`` from [0, 0, 0]: accepted (a
  sequence whose prediction stays inside), and every joint inside its range throughout by
  the plant's true state.
- ``ptp(0, 30, 0)`` from [0, 0, 0] (it stalled for 60 s before the breakaway VSC): succeeds.
- From [-100, 0, 0], ``move(2, 100, 2s)`` would swing joint 1 to about -170 deg, and
  ``ptp(-100, 60, 0, sequence=[2, 3, 1])`` to about -139 deg; ``move(3, 30, 0.01)`` (and
  ``move(1, -10, 0.01)``) need more torque at joint 1 than the chain's 15 N m: all refused
  before moving (the arm does not move, no goal reaches the controller).
- From [-100, 0, 0], ``ptp(-100, 60, 0)``: both sequences would swing joint 1 out of its
  power range; the guard falls back to a plan (turn joint 1 first) and the plan's steps run,
  joint 1 inside its range throughout.
"""

from __future__ import annotations

import math
import re

import numpy as np
from rclpy.parameter import Parameter

from tests.integration.session import COUNT, Session, write_config
from uarm_msgs_py.status import State

TABLE_4_11 = "config/gains/table4_11.yaml"
LIMIT = math.radians(120.0)         # uarm3.yaml: every joint (joint 1: its power range)


def messages(s: Session, cid: int) -> str:
    return " | ".join(e.message for e in s.of(cid))


def test_the_issue_scenario_and_a_short_p_motion_succeed_inside_the_ranges(ctx, tmp_path):
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg, true_state=True) as s:
        cid, end = s.run("seq(ptp(0, 45, -30), wait(0.2))")
        text = messages(s, cid)
        assert end.state is State.SUCCEEDED, text
        assert "guard: sequence {" in text and "chosen among the sequences whose predicted " \
            "motion stays inside the allowed space" in text, text
        q = np.array([js.q for js in s.true])
        assert len(q) > 1000                       # the whole motion was seen (1 kHz)
        assert np.all(np.abs(q) <= LIMIT), np.degrees(np.abs(q).max(axis=0))
        final = s.graph.plant_node.state.q
        assert np.all(np.abs(final - np.radians([0.0, 45.0, -30.0])) <= COUNT), \
            np.degrees(final)

        cid, end = s.run("reset(0, 0, 0)")
        assert end.state is State.SUCCEEDED, messages(s, cid)
        s.true.clear()
        cid, end = s.run("ptp(0, 30, 0)")
        text = messages(s, cid)
        assert end.state is State.SUCCEEDED, text
        assert "guard: sequence {" in text, text
        q = np.array([js.q for js in s.true])
        assert np.all(np.abs(q) <= LIMIT)
        final = s.graph.plant_node.state.q
        assert np.all(np.abs(final - np.radians([0.0, 30.0, 0.0])) <= COUNT), np.degrees(final)


def test_a_refused_move_does_not_move_and_a_ptp_falls_back_to_a_plan(ctx, tmp_path):
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg, true_state=True) as s:
        cid, end = s.run("reset(-100, 0, 0)")
        assert end.state is State.SUCCEEDED, messages(s, cid)
        start = s.graph.plant_node.state.q.copy()
        goals_before = len([c for c in s.controller if c.kind == "follow"])
        s.true.clear()
        cid, end = s.run("move(2, 100, 2s)")
        text = messages(s, cid)
        assert end.state is State.FAILED, text
        assert "refused before moving: move joint 2: joint 1 would reach" in end.message, text
        assert "power range [-120, +120] deg" in end.message
        q = np.array([js.q for js in s.true])
        assert np.all(np.abs(q - start) <= COUNT), np.degrees(np.abs(q - start).max(axis=0))
        assert len([c for c in s.controller if c.kind == "follow"]) == goals_before
        # a move faster than the motor can drive: the ideal prediction tracks it, but needs
        # thousands of N m at joint 1 (the controller's chain lets 15 through; it would
        # saturate and joint 3 overshoot by 48 deg, as it did before this check)
        cid, end = s.run("move(3, 30, 0.01)")
        assert end.state is State.FAILED, messages(s, cid)
        found = re.search(r"refused before moving: move joint 3: too fast for the motor: the "
                          r"model needs ([0-9.e+]+) N m at joint 1 .*beyond its torque limit "
                          r"15 N m; a duration of about ([0-9.]+) s", end.message)
        assert found, end.message
        assert float(found.group(1)) > 1000.0 and 0.1 < float(found.group(2)) < 0.3
        # the same for a move of the active joint, which leaves no joint uncontrolled (it
        # saturated and ended 19 counts off before)
        cid, end = s.run("move(1, -10, 0.01)")
        assert end.state is State.FAILED, messages(s, cid)
        assert re.search(r"refused before moving: move joint 1: too fast for the motor: the "
                         r"model needs [0-9.e+]+ N m at joint 1 ", end.message), end.message
        # within the motor (13.5 N m of 15) but not the braked joint 2's FB-22 (6.5 N m of
        # 5.65 needed: on the uarm plant it slipped 1.5 deg)
        cid, end = s.run("move(1, -10, 0.46)")
        assert end.state is State.FAILED, messages(s, cid)
        assert re.search(r"refused before moving: move joint 1: joint 2's brake would slip: "
                         r"holding it needs 6\.[0-9]+ N m .*beyond 80% of the 5.65 N m it holds; "
                         r"a duration of about 0\.6[0-9]* s", end.message), end.message
        q = np.array([js.q for js in s.true])
        assert np.all(np.abs(q - start) <= COUNT)
        assert len([c for c in s.controller if c.kind == "follow"]) == goals_before
        # a ptp asked with a sequence that leaves the range: refused, no ptp goal, no motion
        cid, end = s.run("ptp(-100, 60, 0, sequence=[2, 3, 1])")
        assert end.state is State.FAILED, messages(s, cid)
        assert end.message.startswith("refused before moving: the sequence asked for leaves "
                                      "the allowed space: {2,3,1}: joint 1 would reach -13"), \
            end.message
        assert not [c for c in s.controller if c.kind == "ptp"]
        q = np.array([js.q for js in s.true])
        assert np.all(np.abs(q - start) <= COUNT)

        s.true.clear()
        cid, end = s.run("ptp(-100, 60, 0)")
        text = messages(s, cid)
        assert end.state is State.SUCCEEDED, text
        assert "guard: plan A-P" in text and "no control sequence stays inside" in text, text
        q = np.array([js.q for js in s.true])
        assert np.all(np.abs(q) <= LIMIT), np.degrees(np.abs(q).max(axis=0))
        final = s.graph.plant_node.state.q
        assert np.all(np.abs(final - np.radians([-100.0, 60.0, 0.0])) <= math.radians(0.5)), \
            np.degrees(final)


PLAIN_VSC = """description: "Table 4.11 without the breakaway integral (the plain VSC stalls)"
gains:
  P1: {gamma: 10, p: 10, eps: 0.2}
  P2: {gamma: 10, p: 10, eps: 0.2}
  A:  {gamma: 10, p: 10, eps: 0.2}
"""


def test_a_stall_is_reported_and_the_next_ptp_starts_from_where_the_arm_stopped(ctx, tmp_path):
    """Issue 9 items 3-4 on the graph: with the plain VSC (no breakaway integral) joint 2 of
    ``ptp(0, 30, 0)`` stalls a count or two short on the "uarm" plant. The ptp fails at its
    timeout naming the joint that stalled, how far and for how long, and where the arm
    stopped -- which is where it is (the measured joint state, within a count); the arm is
    held there on its brakes inside its range (joint 1 held by its motor, not coasting);
    with the shipped gains (breakaway) the next ptp starts from there and succeeds.
    The guard is off here: this is the controller's supervision."""
    plain = tmp_path / "plain.yaml"
    plain.write_text(PLAIN_VSC)
    cfg = write_config(tmp_path / "graph.yaml", controller={"gains": str(plain),
                                                            "ptp_timeout_s": 8.0},
                       sequencer={"guard": False})
    with Session(ctx, cfg, true_state=True) as s:
        cid, end = s.run("ptp(0, 30, 0)")
        text = messages(s, cid)
        assert end.state is State.FAILED, text
        assert "not every joint reached its set-point within 8 s" in end.message, text
        m = re.search(r"joint (\d) stalled (\d+(?:\.\d)?) counts? from its set-point for "
                      r"(\d+\.\d) s", end.message)
        assert m, end.message
        assert m.group(1) in ("2", "3") and 0.5 <= float(m.group(2)) <= 3.0
        assert 1.0 <= float(m.group(3)) <= 8.0
        stopped = re.search(r"stopped at \[([-\d., ]+)\] deg", end.message)
        assert stopped, end.message
        where = np.radians([float(v) for v in stopped.group(1).split(",")])
        t_fail = s.t
        _, waited = s.run("wait(1)")            # lockstep: the run holds while idle
        assert waited.state is State.SUCCEEDED and s.t >= t_fail + 1.0
        q = s.graph.plant_node.state.q
        assert np.all(np.abs(q - where) <= COUNT), (np.degrees(q), np.degrees(where))
        assert np.all(np.abs(q) <= LIMIT)
        assert np.all(np.abs(s.graph.plant_node.state.qd) < math.radians(0.5))

        s.graph["controller"].set_parameters([Parameter("gains", value=TABLE_4_11)])
        cid, end = s.run("ptp(0, 30, 0)")
        assert end.state is State.SUCCEEDED, messages(s, cid)
        final = s.graph.plant_node.state.q
        assert np.all(np.abs(final - np.radians([0.0, 30.0, 0.0])) <= COUNT), np.degrees(final)


TWO_POINTS = """name: two_points
description: "the first three points of set A (a test tour)"
start_deg: [0, 0, 0]
points:
  - [0.6000, 0.0000]
  - [0.6375, 0.1708]
  - [0.4677, 0.2700]
"""


def test_ptp_xy_and_a_tour_reach_their_points_through_the_guard(ctx, tmp_path, monkeypatch):
    """Issue 14 item 4 on the graph: ``ptp_xy(0.3, 0.4)`` (IK from the measured state, then a
    guarded ptp) puts the tip within the Cartesian tolerance of one count per joint
    (cartesian_tolerance); ``tour(name)`` runs one guarded ptp_xy per point of
    config/tours/<name>.yaml (here a three-point file in the working directory), each
    ending within the same tolerance of its point."""
    from uarm_ros.model import Arm
    from uarm_ros.model.inverse_kinematics import cartesian_tolerance

    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    tol = cartesian_tolerance(arm, COUNT)
    cfg = write_config(tmp_path / "graph.yaml")
    (tmp_path / "config" / "tours").mkdir(parents=True)
    (tmp_path / "config" / "tours" / "two_points.yaml").write_text(TWO_POINTS)
    with Session(ctx, cfg) as s:
        cid, end = s.run("ptp_xy(0.3, 0.4)")
        text = messages(s, cid)
        assert end.state is State.SUCCEEDED, text
        assert "inverse kinematics: (0.3, 0.4) m -> [" in text and "guard: sequence {" in text
        tip = arm.tip(s.graph.plant_node.state.q)
        assert float(np.hypot(*(tip - [0.3, 0.4]))) <= tol, tip

        monkeypatch.chdir(tmp_path)
        cid, end = s.run("tour(two_points)")
        text = messages(s, cid)
        assert end.state is State.SUCCEEDED, text
        assert text.count("guard: sequence {") == 3, text
        tip = arm.tip(s.graph.plant_node.state.q)
        assert float(np.hypot(*(tip - [0.4677, 0.2700]))) <= tol, tip
