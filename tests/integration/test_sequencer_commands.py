"""Commands through the real graph in lockstep (one uarm3 graph shared by this module's
tests, in order): a Cartesian motion refused at a singularity; every kind of rejected
command with its line and column and nothing sent to the controller; a command failing at
run time with the reason; a parallel list whose branches run together; a parallel list
failing when a branch fails, stopping the other; the control object and the brakes switched
at run time; a Cartesian sinusoid of the tip (section 4.7); the trajectory node restarted
in the middle of a move (the move fails with the reason, the next one succeeds).
(Graphs never overlap in time: this module's graph is gone before the next module starts.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.integration.session import COUNT, Session, write_config
from uarm_msgs_py.status import State


@pytest.fixture(scope="module")
def uarm3(ctx, tmp_path_factory):
    cfg = write_config(tmp_path_factory.mktemp("uarm3") / "graph.yaml")
    with Session(ctx, cfg) as s:
        yield s


def test_a_cartesian_motion_at_a_kinematic_singularity_is_refused(uarm3):
    """At q = 0 the arm is stretched along x: the free joints 1 and 2 cannot move the tip
    along x (section 4.7's J is singular); refused before anything moves."""
    cid, end = uarm3.run("cartesian(x, 0.6, 1)")
    assert end.state is State.FAILED
    assert "J is singular: a kinematic singularity of the free joints" in end.message
    assert np.all(uarm3.graph.plant_node.state.q == 0.0)


REJECTED = [
    ("ptq(1, 2, 3)", 1, "unknown command 'ptq'"),                      # unknown name
    ("ptp(1, 2)", 9, "expected 3 angles"),                              # wrong arity
    ("ptp(0, 0, 130)", 11, "outside the limits of joint 3"),           # joint limits
    ("move(1, 30kg, 1)", 9, "unit 'kg' is not an angle unit"),         # bad units
    ("move(1, 30, 2deg)", 13, "unit 'deg' is not a time unit"),
    ("ptp(1,,2", 7, "unexpected ','"),                                  # syntax
    ("par(move(1, 30, 1), move(1, 60, 1))", 21, "both drive joint 1"),  # parallel conflict
    ("seq(wait(1), abort())", 14, "abort() stands alone"),
    ("lock(1)", 6, "joint 1 has a motor, not a brake"),
]


@pytest.mark.parametrize(("text", "column", "why"), REJECTED, ids=[r[0] for r in REJECTED])
def test_each_kind_of_bad_command_is_rejected_with_line_and_column(uarm3, text, column, why):
    before = len(uarm3.controller)
    cid = uarm3.send(text)
    events = uarm3.of(cid)
    assert [e.state for e in events] == [State.REJECTED]
    assert events[0].message.startswith(f"line 1, column {column}: ")
    assert why in events[0].message
    assert len(uarm3.controller) == before          # nothing was sent to the controller


def test_a_command_failing_at_run_time_reports_the_reason(uarm3):
    """Table 4.11 has gains P1 and P2 but no P entry: gains(P, gamma=5) cannot be completed."""
    cid, end = uarm3.run("gains(P, gamma=5)")
    assert end.state is State.FAILED
    assert "no vsc entry for P yet" in end.message and "missing ['p', 'eps']" in end.message


def test_a_parallel_list_runs_its_branches_together(uarm3):
    """par(move(1, 30, 1), wait(0.5)): the wait ends about 0.5 s in while the move goes on;
    the list ends with the move, about 1 s in (not 1.5 s), joint 1 at 30 deg."""
    cid = uarm3.send("par(move(1, 30, 1), wait(0.5))")
    end = uarm3.wait(cid)
    assert end.state is State.SUCCEEDED, end.message
    timed = uarm3.timed(cid)
    t0 = next(t for t, e in timed if e.state is State.RUNNING and e.task is None)
    t_end = next(t for t, e in timed if e.terminal)
    wait_done = next(t for t, e in timed if e.task and "wait" in e.task
                     and e.state is State.SUCCEEDED)
    move_done = next(t for t, e in timed if e.task and "move" in e.task
                     and e.state is State.SUCCEEDED)
    assert wait_done - t0 == pytest.approx(0.5, abs=0.05)
    assert wait_done < move_done
    assert 1.0 <= t_end - t0 < 1.4                # together: not 1 + 0.5 s
    q = uarm3.graph.plant_node.state.q
    assert abs(q[0] - math.radians(30.0)) <= COUNT
    assert np.all(np.abs(q[1:]) <= 2 * COUNT)      # the brakes held joints 2 and 3


def test_a_parallel_list_fails_when_a_branch_fails_and_stops_the_others(uarm3):
    cid, end = uarm3.run("par(wait(1), seq(wait(0.2), gains(P, gamma=5)))")
    assert end.state is State.FAILED
    assert end.message.startswith("branch 2 (1:14 seq(wait(0.2), gains(P, gamma=5))) failed: "
                                  "1:29 gains(P, gamma=5) failed: gains P: no vsc entry")
    assert end.message.endswith("stopped the other branches")
    aborted = [e for e in uarm3.of(cid) if e.state is State.ABORTED]
    assert [e.task for e in aborted] == ["1:5 wait(1)"]
    assert "branch 2" in aborted[0].message




def test_the_control_object_and_the_brakes_switch_at_run_time(uarm3):
    """PID for one move, VSC again, joint 2 unlocked (a P motion holding it) and locked, then
    a move of the passive joint 2 driven through joint 1 (P motion). The move of joint 1 ends
    within its band (one count). The P motion of joint 2 may stall a count or two short (dry
    friction on the "uarm" plant, issue 9; it is then locked where it is after the lock
    timeout): the verdict is honest either way, succeeded exactly when its measured error is
    within the band, settled outside with by how much otherwise; the true angle ends within
    two counts."""
    ctl = uarm3.graph["controller"]
    cid, end = uarm3.run("controller(pid); move(1, -20, 1)")
    assert end.state is State.SUCCEEDED, end.message
    assert ctl.messages.kind == "pid"
    assert abs(uarm3.graph.plant_node.state.q[0] - math.radians(-20.0)) <= 2 * COUNT
    before = len([c for c in uarm3.controller if c.kind == "mode"])
    cid, end = uarm3.run("controller(vsc); unlock(2); lock(2)")
    assert end.state is State.SUCCEEDED, end.message    # each ended with the controller's answer
    modes = [c for c in uarm3.controller if c.kind == "mode"]
    assert len(modes) == before + 3
    assert [c.state for c in modes[-3:]] == ["succeeded"] * 3 and ctl.messages.kind == "vsc"
    cid, end = uarm3.run("move(2, 20, 1)")
    [verdict] = [c for c in uarm3.controller if c.kind == "follow" and c.terminal][-1:]
    within = abs(verdict.error_counts[2]) <= 1.0
    assert verdict.state == ("succeeded" if within else "settled_outside"), verdict.message
    assert (end.state is State.SUCCEEDED) == within
    if not within:
        assert "settled outside its band of +-0.0879 deg: joint 2 " in end.message
    q = uarm3.graph.plant_node.state.q
    assert abs(q[1] - math.radians(20.0)) <= 2 * COUNT and abs(q[2]) <= 2 * COUNT
    assert ctl.runner.goal.motion.strategy.value == "A"   # joint 2 locked again, joint 1 held


def test_a_cartesian_sinusoid_of_the_tip(uarm3):
    """Section 4.7 with joint 2 unlocked and joint 3 locked: the tip's y follows
    3 cm at 1 s for 2 s. Observed: largest tracking error 2.5 mm."""
    cid, end = uarm3.run("ptp(0, 60, 0); cartesian(y, amplitude=0.03, period=1, duration=2)")
    assert end.state is State.SUCCEEDED, end.message
    done = [e for e in uarm3.of(cid) if e.task and "cartesian" in e.task
            and e.state is State.SUCCEEDED]
    largest = float(done[0].message.split("largest ")[1].split(" mm")[0])
    assert largest < 5.0


def test_the_trajectory_node_restarted_mid_move_fails_the_move_and_the_next_one_runs(uarm3):
    g = uarm3.graph
    cid = uarm3.send("move(1, 40, 3)")
    t0 = uarm3.t
    assert g.spin_until(lambda: uarm3.t >= t0 + 0.5, timeout=60)
    g.remove("trajectory")
    g.add("trajectory")
    end = uarm3.wait(cid)
    assert end.state is State.FAILED
    assert "did not finish by 2 s after its end" in end.message
    assert "was the trajectory node restarted?" in end.message
    cid, end = uarm3.run("move(1, 0, 1)")
    assert end.state is State.SUCCEEDED, end.message

