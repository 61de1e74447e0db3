"""The sequential point-to-point runner (uarm_ros.control.goals.sequential) cycle by cycle,
driven with chosen measured states (no plant): what it locks, when, what it commands, what it
reports, and every refusal. The goals around it (settle window, verdict, slips) are in
tests/control/test_goals.py; the tables of chapter 4 are reproduced through the simulation in
tests/simulation/."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.control import ControlSequence, SequenceError, gains_from_dict, load_gains
from uarm_ros.control.errors import GainsError
from uarm_ros.control.goals import (
    DEFAULT_LOCK_TOL,
    EventKind,
    PointToPoint,
    PTPStatus,
    RestCriterion,
    wrap_angles,
)
from uarm_ros.model import Arm, JointRoles, Strategy

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES2 = JointRoles.parse("2AP")
ROLES3 = JointRoles.parse("3APP")
G44 = load_gains("config/gains/table4_4.yaml")
G411 = load_gains("config/gains/table4_11.yaml")
GOAL2 = np.deg2rad([90.0, 90.0])
GOAL3 = np.deg2rad([90.0, 90.0, 90.0])
TOL = DEFAULT_LOCK_TOL
Z2 = np.zeros(2)


def kinds(events):
    return [e.kind for e in events]


def test_default_criterion_is_the_0_02_deg_the_tables_are_consistent_with():
    """docs/errata.md#lock-criterion: the tables' passive-joint errors (0.0200, 0.0199,
    0.0202 deg) are those of joints locked where their error first came within 0.02 deg."""
    assert math.degrees(DEFAULT_LOCK_TOL) == pytest.approx(0.02, rel=1e-12)
    c = RestCriterion()
    assert c.locks(TOL, 0.0) and c.locks(-TOL, 1e3) and not c.locks(1.0001 * TOL, 0.0)
    v = RestCriterion(lock_velocity=0.01)
    assert v.locks(0.0, 0.01) and not v.locks(0.0, -0.0101)


def test_p_then_a_cycle_by_cycle():
    """2AP (Example 4.1's roles): P motion of joint 2 with joint 1, joint 2 locked on the first
    cycle its error is within 0.02 deg, the A motion from that cycle on, done when joint 1 is
    within 0.02 deg too; the passive joint's torque is always 0."""
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1")
    assert ptp.status is PTPStatus.IDLE and ptp.sequence.label() == "{2,1}"
    c0 = ptp.update(0.0, Z2, Z2)
    assert kinds(c0.events) == [EventKind.PHASE_START]
    assert c0.strategy is Strategy.P and c0.phase == 0 and c0.brakes.tolist() == [False]
    assert c0.tau[1] == 0.0 and c0.tau[0] != 0.0 and c0.rho_tau > 0
    # joint 2 just outside the tolerance: nothing happens
    q = np.array([-0.5, GOAL2[1] - 1.001 * TOL])
    c1 = ptp.update(0.001, q, Z2)
    assert c1.events == () and c1.strategy is Strategy.P
    # inside: locked at this cycle, the A motion computes this cycle's torque
    q = np.array([-0.5, GOAL2[1] - 0.999 * TOL])
    c2 = ptp.update(0.002, q, Z2)
    assert kinds(c2.events) == [EventKind.LOCK, EventKind.PHASE_END,
                                EventKind.PHASE_START]
    assert c2.brakes.tolist() == [True] and c2.strategy is Strategy.A and c2.phase == 1
    assert math.isnan(c2.rho_tau) and c2.tau[1] == 0.0
    assert ptp.reach_times == {1: 0.002}
    assert ptp.reach_errors[1] == pytest.approx(0.999 * TOL)
    assert c2.events[0].joint == 2 and "joint 2 locked" in c2.events[0].message
    # joint 1 reaches: done; the runner keeps holding with the A motion
    q = np.array([GOAL2[0] + 0.5 * TOL, GOAL2[1] - 0.999 * TOL])
    c3 = ptp.update(0.003, q, Z2)
    assert kinds(c3.events) == [EventKind.REACHED, EventKind.DONE]
    assert ptp.done and c3.status is PTPStatus.DONE and ptp.reach_times[0] == 0.003
    c4 = ptp.update(0.004, q, Z2)
    assert c4.events == () and c4.strategy is Strategy.A and c4.status is PTPStatus.DONE
    assert [e.kind for e in ptp.events] == [EventKind.PHASE_START, EventKind.LOCK,
                                            EventKind.PHASE_END, EventKind.PHASE_START,
                                            EventKind.REACHED, EventKind.DONE]


def test_p_p_a_locks_each_joint_and_brakes_follow_the_motion():
    """3APP, {2,3,1} (Example 4.3): joint 3 is held by its brake during the first P motion,
    released for its own, both locked in the A motion."""
    ptp = PointToPoint(UARM3, ROLES3, GOAL3, G411, sequence=[2, 3, 1])
    c = ptp.update(0.0, np.zeros(3), np.zeros(3))
    assert c.brakes.tolist() == [False, True] and c.motion.controlled_joints == [2]
    q = np.array([-1.0, GOAL3[1], 0.0])
    c = ptp.update(0.01, q, np.zeros(3))
    assert c.brakes.tolist() == [True, False] and c.motion.controlled_joints == [3]
    assert c.phase == 1 and c.strategy is Strategy.P
    q[2] = GOAL3[2]
    c = ptp.update(0.02, q, np.zeros(3))
    assert c.brakes.tolist() == [True, True] and c.strategy is Strategy.A and c.phase == 2
    assert set(ptp.reach_times) == {1, 2}


def test_auto_sequence_is_the_optimal_one_of_section_4_6():
    """"auto" = optimal_sequence (Example 4.3's pair: {3,2,1}, tests/control/test_optimal_sequence)."""
    ptp = PointToPoint(UARM3, ROLES3, GOAL3, G411, q0=np.zeros(3))
    assert ptp.sequence.label() == "{3,2,1}"
    late = PointToPoint(UARM3, ROLES3, GOAL3, G411)          # no q0: planned at the first cycle
    assert late.sequence is None
    late.update(0.0, np.zeros(3), np.zeros(3))
    assert late.sequence.label() == "{3,2,1}"
    explicit = ControlSequence(((1,), (2,), (0,)), (Strategy.P, Strategy.P, Strategy.A))
    assert PointToPoint(UARM3, ROLES3, GOAL3, G411, sequence=explicit).sequence is explicit


def test_a_joint_already_at_its_set_point_is_locked_at_the_start_and_its_phase_skipped():
    ptp = PointToPoint(UARM3, ROLES3, np.deg2rad([90.0, 0.0, 90.0]), G411, sequence="2,3,1")
    c = ptp.update(0.0, np.zeros(3), np.zeros(3))
    assert kinds(c.events) == [EventKind.LOCK, EventKind.PHASE_END,
                               EventKind.PHASE_START]
    assert c.phase == 1 and c.motion.controlled_joints == [3] and ptp.reach_times == {1: 0.0}
    # nothing to do at all: straight to the A motion, every brake engaged
    ptp = PointToPoint(UARM3, ROLES3, np.deg2rad([90.0, 0.0, 0.0]), G411, sequence="2,3,1")
    c = ptp.update(0.0, np.zeros(3), np.zeros(3))
    assert c.strategy is Strategy.A and c.brakes.tolist() == [True, True]


def test_velocity_bound_delays_the_lock():
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1",
                       criterion=RestCriterion(lock_velocity=0.01))
    ptp.update(0.0, Z2, Z2)
    q = np.array([0.0, GOAL2[1]])
    assert ptp.update(0.001, q, np.array([0.0, 0.02])).strategy is Strategy.P
    assert ptp.update(0.002, q, np.array([0.0, 0.005])).strategy is Strategy.A


def test_refusal_at_a_phase_start_fails_safe():
    """Theorem 4.2's precheck refuses the P motion where M_21 = 0 (the configuration of
    tests/control/test_controller): the runner reports REFUSED and commands the safe state."""
    arm = Arm.from_dict({"links": [{"mass": 1, "inertia": 0.1, "length": 0.3, "com": 0.15},
                                   {"mass": 1, "inertia": 0.001, "length": 0.3, "com": 0.1}]})
    q = np.array([0.0, np.arccos(-(0.01 + 0.001) / 0.03)])
    ptp = PointToPoint(arm, ROLES2, GOAL2, G44, sequence="2,1")
    c = ptp.update(0.0, q, Z2)
    assert kinds(c.events) == [EventKind.REFUSED] and c.status is PTPStatus.FAILED
    assert "P motion: controlled [2], locked [] refused" in ptp.error
    assert "not controllable" in ptp.error
    assert c.tau.tolist() == [0.0, 0.0] and c.brakes.tolist() == [True]


def test_refusal_during_a_motion_fails_safe():
    """A state the strategy cannot compute (non-finite) mid-motion: REFUSED, safe state."""
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1")
    ptp.update(0.0, Z2, Z2)
    c = ptp.update(0.001, np.array([0.0, np.nan]), Z2)
    assert c.status is PTPStatus.FAILED and kinds(c.events) == [EventKind.REFUSED]
    assert "not finite" in ptp.error


def test_abort():
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1")
    ptp.update(0.0, Z2, Z2)
    ev = ptp.abort(0.5, "stop requested")
    assert kinds(ev) == [EventKind.ABORTED] and ptp.error == "stop requested"
    assert ptp.update(0.6, Z2, Z2).tau.tolist() == [0.0, 0.0]
    assert ptp.abort(0.7) == ()


def test_wrapped_joint_is_measured_modulo_a_turn():
    np.testing.assert_allclose(wrap_angles(np.deg2rad([-182.0, 540.0, 30.0]), [0, 1]),
                               np.deg2rad([178.0, -180.0, 30.0]), atol=1e-12)
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1", wrap=[0])
    ptp.update(0.0, Z2, Z2)
    ptp.update(0.001, np.array([0.0, GOAL2[1]]), Z2)
    c = ptp.update(0.002, np.array([GOAL2[0] + 2 * np.pi, GOAL2[1]]), Z2)
    assert ptp.done and kinds(c.events) == [EventKind.REACHED, EventKind.DONE]


def test_group_of_two_passive_joints_locks_joint_by_joint():
    """4 links, joints 1 and 2 active, 3 and 4 passive (n_a = 2): one P motion of {3, 4}; when
    joint 3 reaches first it is locked and an AP motion (joint 1 with joint 4, gains "AP") goes
    on until joint 4 is locked; then the A motion."""
    arm = Arm.uniform(4)
    roles = JointRoles.parse("4AAPP")
    goal = np.deg2rad([30.0, 40.0, 50.0, 60.0])
    gains = gains_from_dict({"gains": {s: {"gamma": 10, "p": 10, "eps": 0.2}
                                       for s in ("P", "AP", "A")}})
    ptp = PointToPoint(arm, roles, goal, gains, sequence="3,4,1,2")
    q = np.deg2rad([10.0, 20.0, 30.0, 40.0])
    c = ptp.update(0.0, q, np.zeros(4))
    assert c.strategy is Strategy.P and c.motion.controlled_joints == [3, 4]
    q[2] = goal[2]
    c = ptp.update(0.001, q, np.zeros(4))
    assert kinds(c.events) == [EventKind.LOCK, EventKind.PHASE_START]
    assert c.strategy is Strategy.AP and c.motion.controlled_joints == [1, 4]
    assert c.brakes.tolist() == [True, False] and c.phase == 0
    q[3] = goal[3]
    c = ptp.update(0.002, q, np.zeros(4))
    assert c.strategy is Strategy.A and c.brakes.tolist() == [True, True] and c.phase == 1
    with pytest.raises(GainsError, match="no entry for strategy AP"):
        PointToPoint(arm, roles, goal, load_gains("config/gains/table4_4.yaml"),
                     sequence="3,4,1,2")


@settings(max_examples=60, deadline=None)
@given(e=st.floats(-3 * TOL, 3 * TOL), q1=st.floats(-3.0, 3.0))
def test_locks_exactly_when_the_error_is_within_the_tolerance(e, q1):
    """The lock law: a passive joint is locked at a cycle iff |q^d - q| <= tol there; the
    passive joints' torque is zero and the brake command is that of the motion."""
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1")
    ptp.update(0.0, Z2, Z2)
    c = ptp.update(0.001, np.array([q1, GOAL2[1] - e]), Z2)
    locked = abs(e) <= TOL
    assert (1 in ptp.reach_times) is locked
    assert c.brakes.tolist() == [locked] and c.tau[1] == 0.0
    assert c.strategy is (Strategy.A if locked else Strategy.P)


@pytest.mark.parametrize("kw, match", [
    ({"q_goal": [1.0]}, r"q_goal: expected 2 finite joint angles in rad"),
    ({"q_goal": [1.0, np.inf]}, r"q_goal: expected 2 finite"),
    ({"q0": [0.0]}, r"q0: expected 2 finite"),
    ({"wrap": [2]}, r"wrap: \[2\]; expected 0-based joint indices in 0..1"),
])
def test_bad_construction(kw, match):
    args = {"q_goal": GOAL2, **kw}
    goal = args.pop("q_goal")
    with pytest.raises(ValueError, match=match):
        PointToPoint(UARM2, ROLES2, goal, G44, sequence="2,1", **args)


def test_bad_sequences_criteria_and_roles():
    with pytest.raises(SequenceError, match=r"sequence \[1, 2\]: expected every joint"):
        PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="1,2")
    with pytest.raises(ValueError, match=r"roles 3APP are for 3 joints, the model 'uarm2' has 2"):
        PointToPoint(UARM2, ROLES3, GOAL2, G44)
    with pytest.raises(ValueError, match=r"lock_tol: 0; must be a finite number > 0"):
        RestCriterion(lock_tol=0)
    with pytest.raises(ValueError, match=r"lock_velocity: -1 rad/s; must be > 0"):
        RestCriterion(lock_velocity=-1)
    with pytest.raises(GainsError, match=r"no entry for strategy P"):
        PointToPoint(UARM2, ROLES2, GOAL2, gains_from_dict({"gains": {"A": {
            "gamma": 1, "p": 1, "eps": 1}}}), sequence="2,1")


def test_bad_calls():
    ptp = PointToPoint(UARM2, ROLES2, GOAL2, G44, sequence="2,1")
    with pytest.raises(ValueError, match=r"q, qd: expected 2 values each"):
        ptp.update(0.0, np.zeros(3), Z2)
    ptp.update(1.0, Z2, Z2)
    with pytest.raises(ValueError, match=r"t: 0.5 s is before the previous cycle at 1.0 s"):
        ptp.update(0.5, Z2, Z2)
    with pytest.raises(ValueError, match=r"start: the runner is already running"):
        ptp.start(1.2, Z2)
