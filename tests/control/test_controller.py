"""JointController: one cycle's torques and diagnostics, run-time switching, Example 4.1."""

from __future__ import annotations

import numpy as np
import pytest

from tests.control.ideal_plant import simulate
from uarm_ros.analysis.controllability import NotControllableError
from uarm_ros.analysis.coupling import rho_tau
from uarm_ros.control import (
    ControlError,
    JointController,
    NotInvertibleError,
    PIDController,
    Reference,
    SetPoint,
    TorqueLimiter,
    VariableStructureController,
    feedback_linearisation,
    load_gains,
    open_loop,
)
from uarm_ros.model import Arm, JointRoles, Strategy

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES2 = JointRoles.parse("2AP")
ROLES3 = JointRoles.parse("3APP")
LOCK_DEG = 0.02      # Tables 4.5-4.14 lock within 0.02 deg: docs/errata.md#lock-criterion


def vsc(n=1):
    return VariableStructureController(10.0, 20.0, 0.2, n=n)


def test_compute_returns_torques_for_the_active_joints_only():
    motion = ROLES3.motion(controlled=(1,))
    law = vsc()
    ctl = JointController(UARM3, motion, law)
    q, qd = np.deg2rad([10, 20, 30]), np.array([0.1, -0.2, 0.0])
    r = Reference(np.array([1.0]), np.array([0.0]), np.array([0.0]))
    out = ctl.compute(0.0, q, qd, r)
    assert out.tau.shape == (3,) and out.tau[1] == 0.0 and out.tau[2] == 0.0
    assert out.strategy is Strategy.P and out.limited == ()
    # the same numbers as Table 4.1 + (4.7) + (4.38) by hand
    u = VariableStructureController(10.0, 20.0, 0.2).update(0.0, q[[1]], qd[[1]], r)
    tau_a = feedback_linearisation(open_loop(UARM3, q, qd, motion), u)
    np.testing.assert_allclose(out.tau[0], tau_a[0], rtol=1e-14)
    np.testing.assert_array_equal(out.tau_a, out.tau[[0]])
    # rho_tau (3.37) of joint 1 on joint 2 with joint 3 locked, from uarm_ros.analysis
    assert out.rho_tau == pytest.approx(rho_tau(UARM3, q, (0,), (1,)), rel=1e-9)
    assert out.condition == open_loop(UARM3, q, qd, motion).condition
    assert out.s is law.surface


def test_switch_takes_effect_at_the_next_call():
    q, qd = np.deg2rad([10, 20, 30]), np.array([0.1, -0.2, 0.0])
    r = SetPoint([1.0]).sample(0.0)
    ctl = JointController(UARM3, ROLES3.motion(controlled=(1,)), vsc())
    ctl.compute(0.0, q, qd, r)
    a_motion = ROLES3.motion(controlled=(0,))
    ctl.switch(a_motion, vsc(), q=q)
    out = ctl.compute(0.001, q, qd, r)
    fresh = JointController(UARM3, a_motion, vsc()).compute(0.001, q, qd, r)
    assert out.strategy is Strategy.A and ctl.motion is a_motion
    np.testing.assert_array_equal(out.tau, fresh.tau)


def test_switch_without_a_law_keeps_and_resets_the_law():
    law = PIDController(100.0, 20.0, 10.0)
    ctl = JointController(UARM3, ROLES3.motion(controlled=(1,)), law)
    r = SetPoint([1.0]).sample(0.0)
    ctl.compute(0.0, np.zeros(3), np.zeros(3), r)
    ctl.compute(0.5, np.zeros(3), np.zeros(3), r)
    assert law.integral[0] == pytest.approx(0.5)
    ctl.switch(ROLES3.motion(controlled=(2,)))
    assert ctl.law is law and law.integral[0] == 0.0


def test_a_refused_switch_keeps_the_current_motion():
    """The precheck (controllability, Theorem 4.2) refuses a motion where M_ua vanishes."""
    arm = Arm.from_dict({"links": [{"mass": 1, "inertia": 0.1, "length": 0.3, "com": 0.15},
                                   {"mass": 1, "inertia": 0.001, "length": 0.3, "com": 0.1}]})
    q = np.array([0.0, np.arccos(-(0.01 + 0.001) / 0.03)])   # M_21 = 0 (test_strategies)
    a_motion = ROLES2.motion(controlled=(0,))
    ctl = JointController(arm, a_motion, vsc(), q=q)
    with pytest.raises(NotControllableError, match=r"P motion controlling joints \[2\].* not "
                                                   r"controllable"):
        ctl.switch(ROLES2.motion(controlled=(1,)), vsc(), q=q)
    assert ctl.motion is a_motion
    ctl.precheck = None                       # without it, the computation's own test refuses
    with pytest.raises(NotInvertibleError, match="M_ua"):
        ctl.switch(ROLES2.motion(controlled=(1,)), vsc(), q=q)
    assert ctl.motion is a_motion


@pytest.mark.parametrize("make, match", [
    (lambda: JointController(UARM3, ROLES3.motion(controlled=(1,)), vsc(2)),
     r"controls 2 coordinates; the P motion controls 1 joints \[2\]"),
    (lambda: JointController(UARM3, ROLES3.motion(controlled=(1,)), vsc(),
                             TorqueLimiter([1.0, 2.0])), "limits: 2 given for 1 active joints"),
])
def test_bad_controller_parts(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_switch_to_other_joint_roles_is_refused():
    ctl = JointController(UARM3, ROLES3.motion(controlled=(1,)), vsc())
    other = JointRoles.parse("3PAP").motion(controlled=(0,))
    with pytest.raises(ValueError, match=r"its active joints \[2\] differ from this "
                                         r"controller's \[1\]"):
        ctl.switch(other)


def test_reference_of_the_wrong_size_is_refused():
    ctl = JointController(UARM3, ROLES3.motion(controlled=(1,)), vsc())
    with pytest.raises(ValueError, match=r"reference for 2 coordinates; the P motion controls "
                                         r"joints \[2\]"):
        ctl.compute(0.0, np.zeros(3), np.zeros(3), SetPoint([1.0, 2.0]).sample(0.0))


def test_limiter_in_the_loop_reports_the_joint_it_limits():
    lim = TorqueLimiter(0.05)
    ctl = JointController(UARM3, ROLES3.motion(controlled=(1,)), vsc(), lim)
    out = ctl.compute(0.0, np.zeros(3), np.zeros(3), SetPoint([1.5]).sample(0.0))
    assert out.limited == (1,) and lim.count == 1
    assert abs(out.tau[0]) == 0.05 and abs(out.tau_a[0]) > 0.05


def _lock_when_reached(ctl, roles, q_goal, times, gains):
    """on_step for a P-A run: lock the passive joint within LOCK_DEG, then start the A motion."""
    def on_step(t, q, qd, out):
        m = ctl.motion
        if m.strategy is Strategy.P:
            j = m.unlocked[0]
            if abs(np.rad2deg(q[j] - q_goal[j])) < LOCK_DEG:
                times[j + 1] = t
                qd = qd.copy()
                qd[j] = 0.0                           # the brake engages
                a = roles.motion(controlled=roles.active)
                ctl.switch(a, gains.law(a), q=q)
                return q, qd
        elif 1 not in times and abs(np.rad2deg(q[0] - q_goal[0])) < LOCK_DEG:
            times[1] = t
        return None
    return on_step


def test_example_4_1_p_motion_reaches_its_set_point():
    """Example 4.1 (Table 4.3 arm, Table 4.4 gains): joint 2 driven 0 -> 90 deg by joint 1
    reaches its set-point (within 0.02 deg) at t = 1.43 s in the text. Tolerance 0.05 s: the
    text's integrator and step are not given (ours: RK4, 1 ms)."""
    gains = load_gains("config/gains/table4_4.yaml")
    motion = ROLES2.motion(controlled=(1,))
    ctl = JointController(UARM2, motion, gains.law(motion), q=np.zeros(2))
    t, q, qd, tau = simulate(UARM2, ctl, SetPoint([np.pi / 2]), np.zeros(2), 3.0)
    err = np.abs(np.rad2deg(q[:, 1]) - 90.0)
    reach = t[np.argmax(err < LOCK_DEG)]
    assert reach == pytest.approx(1.43, abs=0.05)
    assert err[-1] < 1e-3                           # and it converges (sliding mode, (4.39))
    assert np.all(np.abs(tau[:, 1]) == 0.0)


def test_example_4_1_p_then_a_motion_table_4_5_nominal():
    """Table 4.5, delta = 1: joint 2 at 1.43 s, joint 1 at 3.22 s, steady-state errors
    [0.0013, 0.0200] deg. Joint 2 locked within 0.02 deg (docs/errata.md#lock-criterion), then the A motion
    starts from the state the P motion left. Tolerances: 0.05 s for joint 2, 0.15 s for
    joint 1 (the text's criterion for an active joint is not given; ours: first within
    0.02 deg), errors below 0.02 deg."""
    gains = load_gains("config/gains/table4_4.yaml")
    q_goal = np.deg2rad([90.0, 90.0])
    motion = ROLES2.motion(controlled=(1,))
    ctl = JointController(UARM2, motion, gains.law(motion), q=np.zeros(2))
    times: dict[int, float] = {}

    def reference(t, m):
        return SetPoint(q_goal[list(m.controlled)]).sample(t)

    t, q, qd, tau = simulate(UARM2, ctl, reference, np.zeros(2), 5.0,
                             on_step=_lock_when_reached(ctl, ROLES2, q_goal, times, gains))
    assert times[2] == pytest.approx(1.43, abs=0.05)
    assert times[1] == pytest.approx(3.22, abs=0.15)
    final_err = np.abs(np.rad2deg(q[-1] - q_goal))
    assert final_err[1] <= LOCK_DEG and final_err[0] < 0.0013
    locked = t > times[2]
    assert np.all(np.abs(np.rad2deg(q[locked, 1] - q_goal[1])) <= LOCK_DEG)   # held exactly


def test_pid_baseline_drives_the_p_motion_with_the_exact_model():
    """(4.9) as the outer loop (the Arai-Tachi baseline) also converges with the exact model."""
    motion = ROLES2.motion(controlled=(1,))
    ctl = JointController(UARM2, motion, PIDController(kp=100.0, kd=20.0, ki=0.0))
    t, q, qd, tau = simulate(UARM2, ctl, SetPoint([np.pi / 2]), np.zeros(2), 2.0)
    assert abs(np.rad2deg(q[-1, 1]) - 90.0) < 0.01


@pytest.mark.parametrize("controlled, match", [
    ((1,), r"P motion \(controlled joints \[2\]\): the model terms are not finite"),
    ((0,), r"A motion \(controlled joints \[1\]\): non-finite torque"),
])
def test_a_non_finite_state_is_refused_not_passed_on(controlled, match):
    """NaN in, no torque out: never a silent NaN torque (or a check that NaN slips past)."""
    ctl = JointController(UARM3, ROLES3.motion(controlled=controlled), vsc())
    q = np.array([0.1, np.nan, 0.2])
    with pytest.raises(ControlError, match=match):
        ctl.compute(0.0, q, np.zeros(3), SetPoint([1.0]).sample(0.0))
    with pytest.raises(ControlError, match="non-finite torque"):
        ctl.compute(0.0, np.zeros(3), np.zeros(3),
                    Reference(np.array([np.nan]), np.zeros(1), np.zeros(1)))
