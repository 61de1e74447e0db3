"""Moves through via points and composite commands on the real graph in lockstep (one uarm3
graph, the "uarm" plant: friction brakes, dry friction, encoders): joint 1 follows the cubic
spline through its via points within a stated tracking error and ends within its band; a
spline that would swing beyond the joint limits is refused before anything moves; the
shipped definitions (config/commands/examples.def) run, and definitions set at run time on
the sequencer replace them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory

from tests.integration.session import COUNT, Session, write_config
from uarm_msgs_py.convert import msg_to_reference
from uarm_msgs_py.names import REFERENCE
from uarm_msgs_py.qos import STATE_LOG_QOS
from uarm_msgs_py.status import State

TRACKING_BOUND_DEG = 0.25
"""Largest |q1 - q1^d| along the spline, true angle against reference at the same simulated
time (measured 0.078 deg; in lockstep the figure does not depend on the machine's load)."""


@pytest.fixture(scope="module")
def uarm3(ctx, tmp_path_factory):
    cfg = write_config(tmp_path_factory.mktemp("motions") / "graph.yaml")
    with Session(ctx, cfg, true_state=True) as s:
        refs: list = []
        s.node.create_subscription(JointTrajectory, REFERENCE,
                                   lambda m: refs.append(msg_to_reference(m)), STATE_LOG_QOS)
        s.refs = refs                       # type: ignore[attr-defined]
        yield s


def test_joint_1_follows_the_cubic_spline_through_its_via_points(uarm3):
    start = len(uarm3.refs)
    true_start = len(uarm3.true)
    cid, end = uarm3.run("move(1, [30, 60, 45], [1s, 2.5s, 4s])")
    assert end.state is State.SUCCEEDED, end.message
    refs = [r for r in uarm3.refs[start:] if r.names == ("joint1",)]
    true = {round(s.t, 6): s.q[0] for s in uarm3.true[true_start:]}
    # the reference passes its via points (the spline's knots; 100 Hz samples land on them)
    by_t = {round(r.t, 6): r for r in refs}
    moving = [r for r in refs if abs(r.qd[0]) > 1e-9]   # the goal's first cycle has qd = 0
    t0 = round(moving[0].t - 0.01, 6)                   # (to rounding): 10 ms before
    for dt, deg in ((1.0, 30.0), (2.5, 60.0), (4.0, 45.0)):
        ref = by_t[round(t0 + dt, 6)]
        assert abs(ref.q[0] - math.radians(deg)) <= 1e-9, (dt, math.degrees(ref.q[0]))
    assert abs(by_t[t0].qd[0]) <= 1e-12 and by_t[round(t0 + 4.0, 6)].qd[0] == 0.0
    # the arm follows it: the true angle at the reference's times
    errors = [abs(true[round(r.t, 6)] - r.q[0]) for r in refs
              if t0 <= r.t <= t0 + 4.0 and round(r.t, 6) in true]
    assert len(errors) >= 350                            # 4 s of 100 Hz samples, nearly all
    largest = math.degrees(max(errors))
    print(f"largest tracking error along the spline: {largest:.3f} deg")
    assert largest <= TRACKING_BOUND_DEG
    q = uarm3.graph.plant_node.state.q
    assert abs(q[0] - math.radians(45.0)) <= 2 * COUNT
    assert np.all(np.abs(q[1:]) <= 2 * COUNT)          # the brakes held joints 2 and 3


def test_a_spline_swinging_beyond_the_limits_is_refused_before_anything_moves(uarm3):
    q_before = uarm3.graph.plant_node.state.q.copy()
    cid, end = uarm3.run("move(1, [115, 0], [0.8s, 1s])")
    assert end.state is State.FAILED
    assert "the cubic spline through the via points swings to" in end.message
    assert "outside its limits [-120.0, 120.0] deg" in end.message
    assert np.max(np.abs(uarm3.graph.plant_node.state.q - q_before)) <= 2 * COUNT


def test_a_passive_joint_moved_through_via_points_locks_on_its_last_point(uarm3):
    """Joint 2 (brake only) through via points on the uarm plant: it overshoots its last
    point and stops a count or two past it against the dry friction; the move's lock
    timeout (move_lock_timeout_s, 2 s) leaves the breakaway integral the time to bring it
    in (with a plan step's 0.5 s it was braked 2.2 counts short: tests/control/
    test_breakaway.py). Its follow goal is not a plan step, and locks within half a count."""
    seen = len(uarm3.controller)
    cid, end = uarm3.run("seq(ptp(0, 0, 0), move(2, [60, 10], [1.5s, 3s]))")
    assert end.state is State.SUCCEEDED, end.message
    follows = [s for s in uarm3.controller[seen:] if s.kind == "follow" and s.state != "running"]
    assert [s.state for s in follows] == ["succeeded"], [s.message for s in follows]
    assert "locked where it is" not in follows[0].message
    q = uarm3.graph.plant_node.state.q
    assert abs(q[1] - math.radians(10.0)) <= COUNT, math.degrees(q[1])
    assert abs(q[2]) <= 2 * COUNT                        # joint 3's brake held


def test_composite_commands_from_the_shipped_file_and_from_one_set_at_run_time(uarm3, tmp_path):
    cid, end = uarm3.run("pick(20)")                    # seq(ptp(x, 0, 0), wait(0.5), home)
    assert end.state is State.SUCCEEDED, end.message
    tasks = [e.task for e in uarm3.of(cid) if e.task and e.state is State.SUCCEEDED]
    assert tasks == ["1:1 ptp(20, 0, 0)", "1:1 wait(0.5)", "1:1 ptp(0, 0, 0)"]
    assert np.all(np.abs(uarm3.graph.plant_node.state.q) <= 2 * COUNT)
    mine = tmp_path / "mine.def"
    mine.write_text("define out_and_back(a) = seq(move(1, a, 1), move(1, 0, 1))\n")
    [r] = uarm3.graph["sequencer"].set_parameters([Parameter("definitions",
                                                             value=[str(mine)])])
    assert r.successful, r.reason
    cid = uarm3.send("pick(20)")
    assert [e.state for e in uarm3.of(cid)] == [State.REJECTED]
    assert "unknown command 'pick'" in uarm3.of(cid)[0].message
    cid, end = uarm3.run("out_and_back(-25)")
    assert end.state is State.SUCCEEDED, end.message
    assert abs(uarm3.graph.plant_node.state.q[0]) <= 2 * COUNT
