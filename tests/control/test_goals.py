"""The goals and their runner (uarm_ros.control.goals) cycle by cycle, driven with chosen measured
states (no plant): the one rest criterion and its settle judgement, the slip monitor, the
rest-motion rule, point-to-point and follow verdicts, rejection before anything moves, and
the runner's supervision (staleness, power range, slips, what follows a failure). The
tables are reproduced through the simulation (tests/simulation); the drivers' agreement is
in tests/simulation/test_drivers.py."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.control import load_gains
from uarm_ros.control.goals import (
    EventKind,
    Failure,
    FinalErrors,
    FollowGoal,
    GoalContext,
    GoalRunner,
    GoalState,
    PtpGoal,
    RestCriterion,
    RestGoal,
    SafeGoal,
    Settle,
    SlipMonitor,
    TrajectoryReference,
    rest_motion,
)
from uarm_ros.control.trajectories import SetPoint
from uarm_ros.model import Arm, JointRoles, Strategy

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES2 = JointRoles.parse("2AP")
ROLES3 = JointRoles.parse("3APP")
G44 = load_gains("config/gains/table4_4.yaml")
G411 = load_gains("config/gains/table4_11.yaml")
GOAL2 = np.deg2rad([90.0, 90.0])
Z2, Z3 = np.zeros(2), np.zeros(3)
TOL = math.radians(0.02)
COUNT = 2 * math.pi / 4096


def runner(arm=UARM2, roles=ROLES2, gains=G44, criterion=None, **kw):
    ctx = GoalContext(arm, roles, gains, criterion=criterion)
    return GoalRunner(ctx, **kw)


def kinds(r):
    return [ev.kind for _, ev in r.take()]


# ------------------------------------------------------------------ the rest criterion
def test_one_factory_for_the_defaults():
    """docs/errata.md#lock-criterion: the tables' 0.02 deg read exactly; the encoders' half
    count to lock, one count to judge, a 0.1 s hold (a joint creeping at v changes count every
    count / v s); one rest velocity, 1 deg/s, everywhere."""
    exact = RestCriterion.for_sensor("true")
    assert exact == RestCriterion() and exact.band == exact.lock_tol == TOL
    enc = RestCriterion.for_sensor("encoder")
    assert enc.lock_tol == pytest.approx(COUNT / 2) and enc.band == pytest.approx(COUNT)
    assert enc.hold == 0.1 and enc.velocity == exact.velocity == math.radians(1.0)
    assert RestCriterion.for_sensor("true", dry_friction=True).lock_tol == pytest.approx(COUNT)
    assert (exact.settle, exact.lock_timeout, exact.move_lock_timeout, exact.rest_timeout) == \
        (0.3, 0.5, 2.0, 2.0)
    with pytest.raises(ValueError, match=r"sensor: 'camera'; allowed: 'true' or 'encoder'"):
        RestCriterion.for_sensor("camera")  # type: ignore[arg-type]


def test_strict_settle_judges_outside_at_the_end_of_the_window():
    c = RestCriterion()
    s = Settle(c, 1.0, strict=True)
    slow = np.zeros(2)
    assert s.update(0.5, [5 * TOL, 0.0], slow, slow) is None     # before the window's end
    assert s.update(1.0, [2 * TOL, 0.0], slow, slow) == (GoalState.SETTLED_OUTSIDE, None)
    assert s.outside == [0]
    inside = Settle(c, 1.0, strict=True)
    for t in np.arange(0.9, 1.0, 0.001):
        inside.watch(float(t), slow)                                 # at rest since 0.9 s
    assert inside.update(1.0, [TOL, -TOL], slow, slow) == (GoalState.SUCCEEDED, None)


def test_follow_settle_waits_for_a_converging_joint_then_says_why():
    """Not strict: a held joint outside its band may still come in (the A motion drives it),
    so only the rest timeout settles it outside; within the band but moving at the timeout:
    failed, not at rest; a braked joint (fixed) outside its band settles it once at rest."""
    c = RestCriterion(hold=0.02, rest_timeout=1.0)
    moving, z = np.array([0.5, 0.0]), np.zeros(2)
    s = Settle(c, 0.0, strict=False)
    assert s.update(0.5, [10 * TOL, 0.0], z, z) is None
    assert s.update(1.0, [10 * TOL, 0.0], z, z) == (GoalState.SETTLED_OUTSIDE, None)
    s = Settle(c, 0.0, strict=False)
    assert s.update(0.5, [0.0, 0.0], z, moving) is None
    assert s.update(1.0, [0.0, 0.0], z, moving) == (GoalState.FAILED, Failure.NOT_AT_REST)
    s = Settle(c, 0.0, strict=False)
    assert s.update(0.0, [0.0, 3 * TOL], z, z, fixed=[1]) is None
    assert s.update(0.02, [0.0, 3 * TOL], z, z, fixed=[1]) == \
        (GoalState.SETTLED_OUTSIDE, None)


def test_with_encoders_a_joint_dithering_between_two_counts_is_at_rest():
    """A held joint hunting between two adjacent counts reads +-11 deg/s at every count
    change (the differentiation) and is never at rest by its speed; having stayed within one
    count from the judgement to the rest timeout, it has not moved by what the encoder can
    tell: at rest then. One creeping at 2.5 deg/s (a count every 35 ms) is not."""
    c = RestCriterion.for_sensor("encoder")
    dither = Settle(c, 0.0, strict=True)
    for k in range(1200):
        q = np.array([(1000 + k % 2) * COUNT])
        verdict = dither.update(k * 2e-3, [0.0], q, np.array([0.2 if k % 2 else -0.2]))
        if verdict is not None:
            break
    assert verdict == (GoalState.SUCCEEDED, None) and dither.hunting
    assert k * 2e-3 == pytest.approx(c.rest_timeout)
    creep = Settle(c, 0.0, strict=True)
    last = None
    for k in range(1100):
        t = k * 2e-3
        count = math.floor(t * math.radians(2.5) / COUNT)
        q = np.array([count * COUNT])
        verdict = creep.update(t, [0.0], q, np.array([0.2 if count != last else 0.0]))
        last = count
        assert verdict != (GoalState.SUCCEEDED, None), t
        if verdict is not None:
            break
    assert verdict == (GoalState.FAILED, Failure.NOT_AT_REST)


@settings(max_examples=80, deadline=None)
@given(errors=st.lists(st.floats(-4 * TOL, 4 * TOL), min_size=1, max_size=3),
       speeds=st.lists(st.floats(0.0, 0.05), min_size=10, max_size=40),
       strict=st.booleans())
def test_a_success_is_within_the_band_and_at_rest(errors, speeds, strict):
    """The law of the verdict: whenever Settle says succeeded, every judged error is within
    the band and every speed has been below the rest velocity for the hold; it never says
    settled outside with every error inside."""
    c = RestCriterion(hold=0.005)
    s = Settle(c, 0.0, strict=strict)
    history = []
    for k, v in enumerate(speeds):
        t = k * 1e-3
        history.append(v)
        verdict = s.update(t, errors, np.zeros(1), np.array([v]))
        if verdict is None:
            continue
        state, _ = verdict
        if state is GoalState.SUCCEEDED:
            assert all(abs(e) <= c.band for e in errors)
            assert all(x <= c.velocity for x in history[-6:])
        if state is GoalState.SETTLED_OUTSIDE:
            assert any(abs(e) > c.band for e in errors)
        break


# ------------------------------------------------------------------ slips and rest motion
def test_a_slip_is_reported_once_per_engagement_from_where_the_brake_engaged():
    mon = SlipMonitor((1, 2), threshold=0.003)
    brakes = np.array([True, False])
    mon.follow(brakes, np.array([0.0, 0.2, 0.0]))          # joint 2 braked at 0.2 rad
    assert mon.check(0.0, np.array([0.0, 0.2029, 5.0])) == []   # joint 3 is free
    [ev] = mon.check(0.1, np.array([0.0, 0.1969, 0.0]))
    assert ev.kind is EventKind.SLIP and ev.joint == 2 and ev.value == pytest.approx(-0.0031)
    assert "joint 2 slipped" in ev.message and "(measured)" in ev.message
    assert mon.check(0.2, np.array([0.0, 0.0, 0.0])) == []      # once per engagement
    mon.follow(np.array([True, True]), np.array([0.0, 0.0, 1.0]))   # joint 3 engaged now
    [ev] = mon.check(0.3, np.array([0.0, 0.0, 1.0]), flags=[False, True])
    assert ev.joint == 3 and "reported by the plant" in ev.message
    assert mon.slipped == (2, 3)
    mon.restart()
    assert mon.slipped == () and mon.check(0.4, np.array([0.0, 9.0, 9.0])) == []
    with pytest.raises(ValueError, match=r"slipped: expected 2 flag\(s\)"):
        mon.check(0.5, np.zeros(3), flags=[True])


def test_the_rest_motion_rule():
    """The rest of a group with the lowest-numbered active joints (or those preferred), the
    active joints a motion controlled first; none pending: the A motion."""
    roles = JointRoles.parse("4AAPP")
    p_group = roles.motion(controlled=(2, 3))
    m = rest_motion(p_group, [3])
    assert m.strategy is Strategy.AP and m.controlled == (0, 3) and m.locked == (2,)
    assert rest_motion(p_group, [3], prefer=[1]).controlled == (1, 3)
    ap = roles.motion(controlled=(1, 3))
    assert rest_motion(ap, []).controlled == (1, 0)          # its own active joint first
    assert rest_motion(ap, []).strategy is Strategy.A


# ------------------------------------------------------------------ point-to-point verdicts
def drive(r, t, q, qd=None, **kw):
    return r.update(t, np.asarray(q, float), np.zeros(len(q)) if qd is None else qd, **kw)


def test_a_ptp_goal_succeeds_only_at_rest_within_its_band_at_the_end_of_the_window():
    r = runner()
    goal = PtpGoal(GOAL2, sequence="2,1", id=3)
    assert r.start(goal, 0.0, Z2, Z2)
    drive(r, 0.0, Z2)
    drive(r, 0.1, [0.0, GOAL2[1]])                          # joint 2 locked
    at = np.array(GOAL2)
    drive(r, 0.2, at)                                         # joint 1 reached: done
    assert goal.state is GoalState.RUNNING
    drive(r, 0.49, at)
    assert goal.state is GoalState.RUNNING                   # 0.3 s window not over
    drive(r, 0.5, at)
    assert goal.state is GoalState.SUCCEEDED
    assert goal.result.reach_times == {1: 0.2, 2: 0.1}
    assert goal.result.message.startswith("every joint reached its set-point and is at rest")
    assert isinstance(r.goal, RestGoal)                       # goes on holding at the goal
    cmd = drive(r, 0.51, at)
    assert cmd.brakes.tolist() == [True] and cmd.motion.strategy is Strategy.A


def test_a_ptp_goal_whose_joint_left_its_band_settles_outside_and_says_by_how_much():
    r = runner()
    goal = PtpGoal(GOAL2, sequence="2,1", id=3)
    r.start(goal, 0.0, Z2, Z2)
    drive(r, 0.0, Z2)
    drive(r, 0.1, [0.0, GOAL2[1]])
    drive(r, 0.2, GOAL2 + [0.5 * TOL, 0.0])                 # joint 1 "reached"
    drive(r, 0.5, GOAL2 - [0.01, 0.0])                       # ... and 0.57 deg past it
    assert goal.state is GoalState.SETTLED_OUTSIDE and goal.result.failure is None
    msg = goal.result.message
    left = math.degrees(0.01) - 0.02
    assert f"joint 1 reached at 0.200 s (error -0.0100 deg), then left its band by {left:.4f}" \
        in msg and "joint 2" not in msg
    assert isinstance(r.goal, RestGoal)


def test_the_strict_judgement_is_the_ideal_simulators_only():
    """Appendix B judges at the end of the window (the tables' errors are those of that
    instant): strict on the frictionless plant read exactly; with encoders or dry friction a
    controlled joint outside its band there has until the rest timeout to come back."""
    assert RestCriterion.for_sensor("true").strict
    assert not RestCriterion.for_sensor("encoder").strict
    assert not RestCriterion.for_sensor("true", dry_friction=True).strict
    with pytest.raises(ValueError, match="strict: 1; must be True or False"):
        RestCriterion(strict=1)  # type: ignore[arg-type]


def test_a_non_strict_ptp_goal_waits_for_its_active_joint_to_come_back_into_its_band():
    crit = RestCriterion(tol=TOL, hold=0.02, strict=False)
    r = runner(criterion=crit)
    goal = PtpGoal(GOAL2, sequence="2,1", id=3)
    r.start(goal, 0.0, Z2, Z2)
    drive(r, 0.0, Z2)
    drive(r, 0.1, [0.0, GOAL2[1]])
    drive(r, 0.2, GOAL2 + [0.5 * TOL, 0.0])                 # joint 1 "reached"
    out = GOAL2 - [3 * TOL, 0.0]
    for t in np.arange(0.3, 0.8, 0.01):                      # stopped 3 TOL past it ...
        drive(r, float(t), out)
    assert goal.state is GoalState.RUNNING
    for t in np.arange(0.8, 0.9, 0.01):                      # ... and brought back
        drive(r, float(t), GOAL2)
    assert goal.state is GoalState.SUCCEEDED
    assert re.search(r"joint\(s\) 1 outside the band at the end of the settle window, back "
                     r"in it 0\.3[0-9]{2} s later", goal.result.message), goal.result.message


def test_a_non_strict_ptp_goal_settles_outside_at_the_rest_timeout_or_once_a_braked_joint_rests():
    crit = RestCriterion(tol=TOL, hold=0.02, rest_timeout=1.0, strict=False)
    r = runner(criterion=crit)
    goal = PtpGoal(GOAL2, sequence="2,1", id=3)
    r.start(goal, 0.0, Z2, Z2)
    drive(r, 0.0, Z2)
    drive(r, 0.1, [0.0, GOAL2[1]])
    drive(r, 0.2, GOAL2 + [0.5 * TOL, 0.0])
    for t in np.arange(0.3, 1.49, 0.01):                     # the active joint stays out
        drive(r, float(t), GOAL2 - [3 * TOL, 0.0])
    assert goal.state is GoalState.RUNNING
    drive(r, 1.5, GOAL2 - [3 * TOL, 0.0])                    # 1 s after the window's end
    assert goal.state is GoalState.SETTLED_OUTSIDE
    assert "1 s after the 0.3 s settle window: joint 1 reached at 0.200 s" in goal.result.message
    r = runner(criterion=crit)                                # the braked passive joint 2
    goal = PtpGoal(GOAL2, sequence="2,1", id=4)
    r.start(goal, 0.0, Z2, Z2)
    drive(r, 0.0, Z2)
    drive(r, 0.1, [0.0, GOAL2[1]])
    drive(r, 0.2, GOAL2)
    drive(r, 0.5, GOAL2 - [0.0, 3 * TOL])                    # slipped out: cannot come back
    drive(r, 0.52, GOAL2 - [0.0, 3 * TOL])
    assert goal.state is GoalState.SETTLED_OUTSIDE


def test_on_the_testbed_plant_a_joint_knocked_out_of_its_band_in_the_window_is_brought_back():
    """Closed loop, the "uarm" plant (dry friction) read by the 4096-count encoders, Table
    4.11's gains, ptp(5, 0, 0) of the 3-link UARM: 20 ms before the end of the settle window
    joint 1 is moved 3 counts past its set-point, at rest (the graph under load saw it 1.1
    counts out there). The strict judgement settles it outside; the default one lets the
    controller bring it back, and the goal succeeds at rest within a count."""
    from uarm_ros.plant import Plant
    from uarm_ros.sensing import Encoder
    from uarm_ros.simulation.run import criterion_for, goal_context, plant_config

    cfg = plant_config("uarm", 1e-3)
    count = 2 * math.pi / cfg.counts_per_rev
    target = np.radians([5.0, 0.0, 0.0])

    def run(strict: bool) -> PtpGoal:
        crit = criterion_for(cfg, "encoder").replace(strict=strict)
        r = GoalRunner(goal_context(UARM3, ROLES3, G411, crit))
        plant = Plant(UARM3, ROLES3, cfg)
        state = plant.reset(Z3, 0.0, np.ones(2, dtype=bool))
        enc = Encoder(3)
        goal = PtpGoal(target, id=1)
        knocked = False
        for _ in range(10000):
            q, qd = enc.update(plant.counts(), state.t)
            if goal.state is GoalState.IDLE:
                r.start(goal, state.t, q, qd)
            cmd = r.update(state.t, q, qd, state.slipped)
            if goal.terminal:
                break
            if not knocked and goal.settle is not None and \
                    state.t >= goal.settle.t_from - 0.02:
                knocked = True
                qk = state.q.copy()
                qk[0] = target[0] + 3 * count
                state = plant.reset(qk, 0.0, cmd.brakes, t=state.t)
            state = plant.step(cmd.tau[:1], cmd.brakes)
        assert knocked and goal.terminal
        return goal

    assert run(True).state is GoalState.SETTLED_OUTSIDE
    goal = run(False)
    assert goal.state is GoalState.SUCCEEDED, goal.result.message
    assert "joint(s) 1 outside the band at the end of the settle window" in goal.result.message
    assert abs(goal.result.q_end[0] - target[0]) <= count + 1e-12


def test_a_ptp_goal_is_rejected_before_anything_moves():
    r = runner(arm=UARM3, roles=ROLES3, gains=G411)
    drive(r, 0.0, Z3)                                         # resting
    held = r.goal
    outside = PtpGoal(np.deg2rad([0.0, 0.0, 130.0]), id=1)
    assert not r.start(outside, 0.01, Z3, Z3)
    assert outside.state is GoalState.REJECTED and outside.result.failure is Failure.REFUSED
    assert "joint 3 target 130.000 deg is outside its limits [-120.0, 120.0] deg" in \
        outside.result.message
    assert r.goal is held                                     # the rest goes on
    # a motion the precheck refuses (Theorem 4.2: M_21 = 0 here): no torque, nothing changed
    arm = Arm.from_dict({"links": [{"mass": 1, "inertia": 0.1, "length": 0.3, "com": 0.15},
                                   {"mass": 1, "inertia": 0.001, "length": 0.3, "com": 0.1}]})
    from uarm_ros.analysis.controllability import require_controllable

    ctx = GoalContext(arm, ROLES2, G44, precheck=require_controllable)
    r2 = GoalRunner(ctx)
    q = np.array([0.0, np.arccos(-(0.01 + 0.001) / 0.03)])
    refused = PtpGoal(GOAL2, sequence="2,1", id=2)
    assert not r2.start(refused, 0.0, q, Z2)
    assert "not controllable" in refused.result.message
    assert [k for k in kinds(r2)] == [EventKind.REJECTED]
    # and a guard's check runs before anything moves (issue 9's pre-start check)
    def guard(runner, q0):
        from uarm_ros.control.goals import GoalRejected

        raise GoalRejected(f"{runner.sequence.label()} would leave the power range")

    guarded = PtpGoal(GOAL2, sequence="2,1", check=guard, id=3)
    assert not runner().start(guarded, 0.0, Z2, Z2)
    assert guarded.result.message == "{2,1} would leave the power range"


def test_a_stalled_ptp_goal_fails_and_the_arm_is_held_where_it_stopped():
    r = runner()
    goal = PtpGoal(GOAL2, sequence="2,1", timeout=1.0, id=5)
    r.start(goal, 0.0, Z2, Z2)
    stop = np.array([-0.3, GOAL2[1] - 3 * TOL])              # joint 2 stalled short
    drive(r, 0.0, Z2)
    drive(r, 0.999, stop)
    assert goal.state is GoalState.RUNNING
    cmd = drive(r, 1.0, stop)
    res = goal.result
    assert res.state is GoalState.FAILED and res.failure is Failure.TIMEOUT
    assert res.message.startswith("not every joint reached its set-point within 1 s: joints "
                                  "[1, 2] short by {1: +107.1887, 2: +0.0600} deg")
    assert "stopped at [-17.189, 89.940] deg" in res.message
    assert not Failure.TIMEOUT.safe and isinstance(r.goal, RestGoal)
    cmd = drive(r, 1.001, stop)
    assert cmd.brakes.tolist() == [True] and cmd.motion.strategy is Strategy.A
    assert cmd.tau[0] == pytest.approx(0.0, abs=1e-9)         # held at rest where it is


def test_a_ptp_goal_that_times_out_names_the_joint_that_stalled_and_how_long():
    """Issue 9: the runner's one stall watch (goals/stalls.py) reports a controlled joint
    held still short of its set-point, in counts with an encoder's resolution: joint 2 held
    1 count short from t = 0.5 s to the 3 s timeout is judged still at the first window's
    end (0.25 s windows) and has been still since t = 0.5 s: 2.5 s within one window."""
    crit = RestCriterion.for_sensor("encoder")
    r = runner(criterion=crit)
    goal = PtpGoal(GOAL2, sequence="2,1", timeout=3.0, id=6)
    r.start(goal, 0.0, Z2, Z2)
    stop = np.array([0.0, GOAL2[1] - COUNT])
    for k in range(1501):
        t = 0.002 * k
        drive(r, t, Z2 if t < 0.5 else stop)
        if goal.terminal:
            break
    res = goal.result
    assert res.state is GoalState.FAILED and res.failure is Failure.TIMEOUT
    m = re.search(r"joint 2 stalled 1 count from its set-point for (\d+\.\d) s", res.message)
    assert m, res.message
    assert 2.25 <= float(m.group(1)) <= 2.5
    assert res.message.index("stalled 1 count") < res.message.index("stopped at")
    assert "stopped at [0.000, 89.912] deg" in res.message


# ------------------------------------------------------------------ the runner's supervision
def test_a_stale_joint_state_holds_on_the_brakes_fails_the_goal_and_recovers():
    """Issue 13: the age of the measured state is checked every cycle; older than the limit
    (here 3 cycles of 2 ms) the goal fails with the reason, the arm is held on its brakes with
    zero torque and no goal starts; the first fresh state rests the arm where it is, and a
    new goal can start."""
    r = runner(stale_after=0.006)
    goal = PtpGoal(GOAL2, sequence="2,1", id=1)
    r.start(goal, 0.0, Z2, Z2)
    assert drive(r, 0.002, Z2, age=0.002).tau[0] != 0.0
    r.take()
    cmd = drive(r, 0.04, Z2, age=0.040)
    assert [(g, ev.kind) for g, ev in r.take()] == [(goal, EventKind.FAILED)]
    assert cmd.tau.tolist() == [0.0, 0.0] and cmd.brakes.tolist() == [True]
    assert goal.result.failure is Failure.STALE and Failure.STALE.safe
    assert goal.result.message.startswith("joint state 0.040 s old, limit 0.006 s: holding on "
                                          "the brakes")
    late = PtpGoal(GOAL2, sequence="2,1", id=2)
    assert not r.start(late, 0.042, Z2, Z2) and "stale" in late.result.message
    assert drive(r, 0.044, Z2, age=0.044).tau.tolist() == [0.0, 0.0]
    cmd = drive(r, 0.046, Z2, age=0.001)                      # fresh again
    assert isinstance(r.goal, RestGoal) and EventKind.FRESH in kinds(r)
    assert r.start(PtpGoal(GOAL2, sequence="2,1", id=3), 0.048, Z2, Z2)


def test_a_cycle_after_the_driver_stood_still_fails_the_goal_and_holds_the_arm():
    """kill -STOP of the controller for 1.5 s in a move, one process per node: on SIGCONT it
    went on with the goal (the actuator's watchdog had braked the arm meanwhile) and, in a
    4 s stop, after the sequencer had failed the command. A cycle more than ``max_gap``
    after the previous one now fails the running goal (LATE) and holds the arm where it is
    (not the safe state: the measurements are fresh); a gap at the limit does not."""
    r = runner(max_gap=0.5)
    goal = PtpGoal(GOAL2, sequence="2,1", id=1)
    r.start(goal, 0.0, Z2, Z2)
    for t in (0.001, 0.002, 0.502):                          # 0.5 s: at the limit, goes on
        drive(r, t, Z2)
    assert goal.state is GoalState.RUNNING
    r.take()
    q = np.array([0.3, -0.2])
    cmd = drive(r, 2.002, q)                                 # 1.5 s later
    assert [(g, ev.kind) for g, ev in r.take()] == [(goal, EventKind.FAILED)]
    assert goal.result.failure is Failure.LATE and not Failure.LATE.safe
    assert goal.result.message.startswith("the controller did not run for 1.500 s (limit "
                                          "0.500 s between cycles)")
    assert isinstance(r.goal, RestGoal) and cmd.brakes.tolist() == [True]
    assert cmd.motion.strategy is Strategy.A and r.goal.ref.q.tolist() == [0.3]  # held there
    assert r.start(PtpGoal(GOAL2, sequence="2,1", id=2), 2.003, q, Z2)   # a new goal starts
    # a long gap on a stale measurement is the stale rule's: STALE, safe, naming the age
    g2 = PtpGoal(GOAL2, sequence="2,1", id=3)
    r2 = runner(max_gap=0.5, stale_after=0.05)
    r2.start(g2, 0.0, Z2, Z2)
    drive(r2, 0.001, Z2)
    drive(r2, 1.2, Z2, age=1.013)          # a peer's death blocked a publisher for 1 s
    assert g2.result.failure is Failure.STALE
    assert g2.result.message.startswith("joint state 1.013 s old")
    # at rest (no goal of the user's) a long gap fails nothing and reports nothing
    drive(r, 5.0, q)
    assert goal.state is GoalState.FAILED
    with pytest.raises(ValueError, match=r"max_gap: 0 s; must be > 0 \(inf for no limit\)"):
        runner(max_gap=0)


def test_an_active_joint_outside_its_power_range_fails_safe():
    r = runner(power_range=[[-2.0, 2.0]])
    goal = PtpGoal(GOAL2, sequence="2,1", id=1)
    r.start(goal, 0.0, Z2, Z2)
    cmd = drive(r, 0.001, [2.1, 0.0])
    assert goal.result.failure is Failure.POWER_CUT and isinstance(r.goal, SafeGoal)
    assert "joint 1 at +120.321 deg left its power range [-114.592, 114.592] deg" in \
        goal.result.message
    assert cmd.tau.tolist() == [0.0, 0.0] and cmd.brakes.tolist() == [True]


def test_a_slip_with_on_slip_fail_holds_the_arm_where_it_is():
    """The brake of joint 3 (held during the P motion of joint 2) slips as the plant reports:
    the goal fails (SLIP), every passive joint braked, the active joint held (not coasting)."""
    r = runner(arm=UARM3, roles=ROLES3, gains=G411, on_slip="fail")
    goal = PtpGoal(np.deg2rad([90.0] * 3), sequence="2,3,1", id=4)
    r.start(goal, 0.0, Z3, Z3)
    drive(r, 0.0, Z3, slipped=[False, False])
    cmd = drive(r, 0.001, Z3, slipped=np.array([False, True]))
    assert goal.result.failure is Failure.SLIP and goal.result.slipped == (3,)
    assert goal.result.message.startswith("joint 3 slipped")
    assert isinstance(r.goal, RestGoal)
    assert cmd.brakes.tolist() == [True, True] and cmd.motion.strategy is Strategy.A


def test_a_reported_slip_is_named_in_the_goals_verdict():
    """on_slip="report" (the controller's default): the goal goes on, and its verdict, whatever
    it is, says which brake slipped (on the graph a plan step that failed 'not at rest' hid the
    creep of joint 2's brake under chattering stiff gains)."""
    r = runner(arm=UARM3, roles=ROLES3, gains=G411)
    goal = PtpGoal(np.deg2rad([90.0] * 3), sequence="2,3,1", id=5)
    r.start(goal, 0.0, Z3, Z3)
    drive(r, 0.0, Z3, slipped=[False, False])
    drive(r, 0.001, Z3, slipped=np.array([False, True]))
    assert goal.state is GoalState.RUNNING and goal.result is None
    assert r.cancel(5, "cancelled by the test", 0.002, Z3)
    assert goal.result is not None and goal.result.slipped == (3,)
    assert "the brake of joint(s) [3] slipped during the goal: the load on it exceeded what " \
        "it holds" in goal.result.message, goal.result.message


def test_a_refused_motion_mid_run_goes_to_the_safe_state():
    r = runner()
    goal = PtpGoal(GOAL2, sequence="2,1", id=1)
    r.start(goal, 0.0, Z2, Z2)
    cmd = drive(r, 0.001, [0.0, np.nan])
    assert goal.result.failure is Failure.REFUSED and "not finite" in goal.result.message
    assert cmd.tau.tolist() == [0.0, 0.0] and isinstance(r.goal, SafeGoal)


def test_a_new_goal_replaces_the_running_one_and_cancel_and_hold():
    r = runner()
    first = PtpGoal(GOAL2, sequence="2,1", id=1)
    r.start(first, 0.0, Z2, Z2)
    drive(r, 0.0, Z2)
    second = PtpGoal(Z2 + 0.1, sequence="2,1", id=2)
    r.start(second, 0.001, Z2, Z2)
    assert first.result.failure is Failure.REPLACED and first.result.message == \
        "replaced by goal 2"
    assert not r.cancel(1, "cancelled (request 3)", 0.002, Z2)
    assert r.cancel(2, "cancelled (request 3)", 0.002, Z2)
    assert second.result.failure is Failure.CANCELLED and isinstance(r.goal, RestGoal)
    third = PtpGoal(GOAL2, sequence="2,1", id=4)
    r.start(third, 0.003, Z2, Z2)
    r.hold("aborted (hold request 5)", 0.004, Z2)
    assert third.result.failure is Failure.CANCELLED and isinstance(r.goal, SafeGoal)
    assert drive(r, 0.005, Z2).tau.tolist() == [0.0, 0.0]


# ------------------------------------------------------------------ follow verdicts
@pytest.mark.parametrize(("step", "timeout", "param"), [
    (True, 0.5, "lock_timeout_s"), (False, 2.0, "move_lock_timeout_s")])
def test_a_follow_goal_locks_late_joints_where_they_are_and_settles_outside(step, timeout, param):
    """A P motion of joint 2 along a 0.1 s set-point: joint 2 never gets within its lock band,
    so the lock timeout after the reference ended (a plan step's 0.5 s, a move's 2 s) it is
    locked where it is (LOCK_TIMEOUT); braked outside its band, the goal settles outside as
    soon as the arm is at rest, naming the controller's parameter that sets it."""
    r = runner()
    motion = ROLES2.motion(controlled=(1,))
    goal = FollowGoal(motion, TrajectoryReference(SetPoint([1.0], t_start=0.1)), targets=[1.0],
                      step=step, id=9)
    assert goal.lock_timeout(r.ctx.criterion) == timeout
    r.start(goal, 0.0, Z2, Z2)
    q = np.array([0.0, 0.9])
    for k in range(0, 2700):
        drive(r, k * 1e-3, q)
        if goal.terminal:
            break
    ev = [e for _, e in r.take()]
    late = [e for e in ev if e.kind is EventKind.LOCK_TIMEOUT]
    assert len(late) == 1 and late[0].t == pytest.approx(0.1 + timeout)
    assert goal.state is GoalState.SETTLED_OUTSIDE
    assert "joint 2 5.7096 deg outside (error +5.7296 deg)" in goal.result.message
    assert goal.result.message.endswith(
        f"; joint(s) [2] braked by the lock timeout ({timeout:g} s after the reference ended): "
        f"a longer one (the controller's {param}) gives the controller time to bring a joint "
        "in against dry friction")
    assert goal.result.reach_times == {2: pytest.approx(0.1 + timeout)}


def test_final_errors_measured_in_counts_and_true():
    fe = FinalErrors.of({0: 1.0, 1: 0.5}, [0.9, 0.5], q_true=[0.95, 0.5], counts_per_rev=4096)
    assert fe.measured == {1: pytest.approx(0.1), 2: 0.0}
    assert fe.counts == {1: pytest.approx(0.1 * 4096 / (2 * math.pi), abs=1e-3), 2: 0.0}
    assert fe.true == {1: pytest.approx(0.05), 2: 0.0}
    assert fe.describe().startswith("{1: +5.7296, 2: +0.0000} deg measured ({1: +65.19, "
                                    "2: +0.00} counts), true {1: +2.8648")
    assert FinalErrors.of({0: 1.0}, [1.0]).describe().endswith("true state not available")


def test_ptp_goal_from_steps_runs_follow_goals_to_rest():
    """A goal made of steps (guard's fallback to the planner): each step a follow goal on a
    quintic; here an A step of joint 1 and its verdict, at rest at its target."""

    class Step:
        motion = ROLES2.motion(controlled=(0,))
        q_c_target = np.array([0.2])
        duration = 0.05
        end_q = np.array([0.2, 0.0])

    r = runner()
    goal = PtpGoal.from_steps([Step()], id=7)
    assert r.start(goal, 0.0, Z2, Z2)
    for k in range(200):
        drive(r, k * 1e-3, [0.2, 0.0])
        if goal.terminal:
            break
    assert goal.state is GoalState.SUCCEEDED and goal.targets() == {0: 0.2, 1: 0.0}
    with pytest.raises(ValueError, match="steps: none given"):
        PtpGoal.from_steps([])


def test_a_stale_state_at_rest_is_reported_by_the_runner_itself():
    r = runner(stale_after=0.006)
    drive(r, 0.0, Z2)                                         # at rest
    r.take()
    drive(r, 0.01, Z2, age=0.01)
    [(g, ev)] = r.take()
    assert g is None and ev.kind is EventKind.STALE and isinstance(r.goal, SafeGoal)
    assert ev.message == "joint state 0.010 s old, limit 0.006 s: holding on the brakes"
