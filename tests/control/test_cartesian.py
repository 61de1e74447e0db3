"""Section 4.7: the Cartesian open-loop relation (4.46) and the Cartesian VSC (4.47)-(4.48)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.control.ideal_plant import free_accelerations, rk4_step
from uarm_ros.control import (
    NotInvertibleError,
    SetPoint,
    Sinusoid,
    TorqueLimiter,
    VariableStructureController,
)
from uarm_ros.control.cartesian import CartesianController, CartesianMotion
from uarm_ros.control.errors import ControlError
from uarm_ros.model import Arm, JointRoles, JointRolesError
from uarm_ros.model.kinematics import planar_kinematics

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
VERTICAL3 = Arm.uniform(3, gravity=9.81)

CASES = [
    (UARM2, "2AP", "x", None), (UARM2, "2AP", "y", None), (UARM2, "2PA", "x", None),
    (UARM3, "3APP", "x", (1,)), (UARM3, "3APP", "y", (2,)), (VERTICAL3, "3PAP", "x", (0,)),
    (UARM3, "3AAP", "xy", None), (VERTICAL3, "3APA", "xy", None),
]


def vsc(n=1):
    return VariableStructureController(10.0, 20.0, 0.2, n=n)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_fused_kinematics_equal_the_models(n):
    """planar_kinematics (the hot path's tip, J of (3.40) and Jdot qd) against Arm's."""
    arm = Arm.uniform(n, length=0.4)
    rng = np.random.default_rng(n)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.normal(size=n)
        tip, J, Jdqd = planar_kinematics(tuple(arm.lengths), q, qd)
        np.testing.assert_allclose(tip, arm.tip(q), atol=1e-14)
        np.testing.assert_allclose(J, arm.jacobian(q), atol=1e-14)
        np.testing.assert_allclose(Jdqd, arm.jacobian_dot(q, qd) @ qd, atol=1e-13)


@pytest.mark.parametrize("arm, spec, coords, unlocked", CASES)
def test_4_46_gives_xdd_a_equal_u_on_the_ideal_plant(arm, spec, coords, unlocked):
    """(4.46) as read in docs/errata.md#eq-4-46, applied with tau_a = Mbar u + bbar: the active
    coordinates' acceleration xdd = J qdd + Jdot qd equals u (1e-9), locked joints held."""
    roles = JointRoles.parse(spec)
    motion = CartesianMotion.make(roles, coords, unlocked)
    ctl = CartesianController(arm, motion, vsc(len(coords)))
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        qd = rng.normal(0.0, 1.0, arm.n)
        locked = [i for i in roles.passive if i not in motion.unlocked]
        qd[locked] = 0.0
        u = rng.normal(0.0, 5.0, len(coords))
        try:
            Mbar, bbar, *_ = ctl.open_loop(q, qd)
        except NotInvertibleError:
            continue
        tau = np.zeros(arm.n)
        tau[list(roles.active)] = Mbar @ u + bbar
        qdd = free_accelerations(arm, q, qd, tau, motion.free)
        xdd = arm.jacobian(q) @ qdd + arm.jacobian_dot(q, qd) @ qd
        scale = 1.0 + np.abs(u).max() + np.abs(qd).max() ** 2
        assert np.abs(xdd[list(motion.coordinates)] - u).max() <= 1e-9 * scale
        checked += 1
    assert checked >= 15


def _run(ctl, plant, traj, q0, duration, dt=1e-3):
    q, qd = np.deg2rad(q0), np.zeros(plant.n)
    err = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        out = ctl.compute(t, q, qd, traj.sample(t))
        q, qd = rk4_step(plant, q, qd, out.tau, ctl.motion.free, dt)
        err.append(traj.sample(t + dt).q[0] - plant.tip(q)[0])
    return np.abs(np.array(err))


def test_cartesian_vsc_reaches_a_set_point():
    """x of the 2-link UARM's tip (Example 4.5's arm) to 5 cm from where it starts."""
    q0 = [90.0, 90.0]
    motion = CartesianMotion.make(JointRoles.parse("2AP"), "x")
    x0 = UARM2.tip(np.deg2rad(q0))[0]
    err = _run(CartesianController(UARM2, motion, vsc()), UARM2, SetPoint([x0 - 0.05]), q0, 3.0)
    assert err[-1000:].max() < 1e-6


@pytest.mark.parametrize("du, tol", [(1.0, 2e-5), (1.3, 2e-3)])
def test_cartesian_vsc_follows_a_sinusoid(du, tol):
    """(4.47)-(4.48) following x_d = x0 + 0.05 sin(2 pi t) m (Example 4.5's period) with the
    exact model and with the dynamics' parameters scaled by du = 1.3 (B.1), kinematics
    calibrated: the error stays small, larger with the uncertainty (Figure 4.17's point)."""
    q0 = [90.0, 90.0]
    motion = CartesianMotion.make(JointRoles.parse("2AP"), "x")
    x0 = UARM2.tip(np.deg2rad(q0))[0]
    est = UARM2.scaled(du)
    ctl = CartesianController(est, motion, vsc(), kinematics=UARM2)
    err = _run(ctl, UARM2, Sinusoid([x0], 0.05, 1.0), q0, 3.0)
    assert err[-1000:].max() < tol


def test_uncontrollable_where_m_u_k_p_vanishes():
    """2-link arm, x active, at q = (0, 90 deg): J = [[-l2, -l2], [l1, 0]], so K_p (the y
    column of J^-1) is (1, -1)/l1 and M_u K_p = (M_21 - M_22)/l1 = m2 lc2 cos q2 = 0."""
    motion = CartesianMotion.make(JointRoles.parse("2AP"), "x")
    ctl = CartesianController(UARM2, motion, vsc())
    with pytest.raises(NotInvertibleError, match=r"Cartesian motion: controlled \['x'\], unlocked "
                                                 r"\[2\], locked \[\] at q = \[0.0, 90.0\] deg: "
                                                 r"M_u K_p .*not controllable"):
        ctl.compute(0.0, np.deg2rad([0.0, 90.0]), np.zeros(2), SetPoint([0.3]).sample(0.0))


def test_kinematic_singularity_is_refused():
    motion = CartesianMotion.make(JointRoles.parse("2AP"), "x")
    ctl = CartesianController(UARM2, motion, vsc())
    with pytest.raises(NotInvertibleError, match=r"J is singular: a kinematic singularity"):
        ctl.open_loop(np.zeros(2), np.zeros(2))
    with pytest.raises(NotInvertibleError, match=r"J has condition .* > max_condition"):
        ctl.open_loop(np.array([0.3, 1e-7]), np.zeros(2))


def test_a_non_finite_state_is_refused():
    ctl = CartesianController(UARM2, CartesianMotion.make(JointRoles.parse("2AP"), "x"), vsc())
    with pytest.raises(ControlError, match=r"the model terms are not finite at q = \[nan, 90.0\]"):
        ctl.compute(0.0, np.deg2rad([np.nan, 90.0]), np.zeros(2), SetPoint([0.1]).sample(0.0))


def test_limiter_and_outputs():
    motion = CartesianMotion.make(JointRoles.parse("2AP"), "x")
    lim = TorqueLimiter(0.01)
    ctl = CartesianController(UARM2, motion, vsc(), lim)
    q = np.deg2rad([90.0, 90.0])
    out = ctl.compute(0.0, q, np.zeros(2), SetPoint([0.0]).sample(0.0))
    assert out.limited == (1,) and abs(out.tau[0]) == 0.01 and out.tau[1] == 0.0
    np.testing.assert_allclose(out.x, UARM2.tip(q)[[0]])
    assert out.xd[0] == 0.0                                      # at rest
    np.testing.assert_allclose(out.s, 10.0 * (0.0 - out.x), rtol=1e-12)   # (4.47), Gamma = 10


@pytest.mark.parametrize("spec, coords, unlocked, match", [
    ("2AP", "xy", None, r"2 active Cartesian coordinates \['x', 'y'\] for 1 actuators"),
    ("2AP", "z", None, r"coordinates 'z': use 'x', 'y' or 'xy'"),
    ("2AP", (0, 0), None, r"each of x \(0\) and y \(1\) at most once"),
    ("3APP", "x", None, r"unlocked: choose 1 of the passive joints \[2, 3\]"),
    ("3APP", "x", (1, 2), r"Cartesian control of the tip's \(x, y\) needs exactly 2 free joints"),
    ("3APP", "x", (0,), r"joints \[1\] cannot be unlocked"),
])
def test_bad_cartesian_motions(spec, coords, unlocked, match):
    with pytest.raises(JointRolesError, match=match):
        CartesianMotion.make(JointRoles.parse(spec), coords, unlocked)


def test_bad_cartesian_controllers():
    motion = CartesianMotion.make(JointRoles.parse("2AP"), "x")
    with pytest.raises(ControlError, match=r"the motion is for a 2-joint arm, the model 'uarm3'"):
        CartesianController(UARM3, motion, vsc())
    with pytest.raises(ValueError, match=r"controls 2 coordinates; the motion controls \['x'\]"):
        CartesianController(UARM2, motion, vsc(2))
    with pytest.raises(ValueError, match=r"max_condition: 1.0"):
        CartesianController(UARM2, motion, vsc(), max_condition=1.0)
    ctl = CartesianController(UARM2, motion, vsc())
    with pytest.raises(ValueError, match=r"reference for 2 coordinates"):
        ctl.compute(0.0, np.deg2rad([90, 90]), np.zeros(2), SetPoint([0.1, 0.2]).sample(0.0))


def test_the_brake_limit_bounds_what_a_cartesian_motion_asks_of_the_locked_brake():
    """3APP, x controlled with joint 2 unlocked: joint 3 stays locked, and the brake limit
    scales joint 1's torque so that joint 3's brake holds at most 95 % of 5.65 N m (the hold
    of the scaled torque, by the KKT system of tests/control/test_brake_limit.py, at the
    bound); a motion with no joint locked (2AP) is left as it is."""
    from tests.control.test_brake_limit import kkt_holds
    from uarm_ros.control.brake_limit import BrakeLimit

    motion = CartesianMotion.make(JointRoles.parse("3APP"), "x", (1,))
    big = VariableStructureController(10.0, 2000.0, 0.2, n=1)
    q, qd = np.deg2rad([20.0, 60.0, -40.0]), np.zeros(3)
    ref = SetPoint([0.0]).sample(0.0)
    free = CartesianController(UARM3, motion, big).compute(0.0, q, qd, ref)
    lim = BrakeLimit(5.65)
    out = CartesianController(UARM3, motion, VariableStructureController(10.0, 2000.0, 0.2, n=1),
                              brake_limit=lim).compute(0.0, q, qd, ref)
    M, b = UARM3.inertia(q), UARM3.bias(q, qd)
    before = kkt_holds(M, b, free.tau, [2])
    after = kkt_holds(M, b, out.tau, [2])
    assert abs(before[0]) > lim.bound and not free.brake_limited
    assert out.brake_limited and lim.count == 1
    assert abs(after[0]) == pytest.approx(lim.bound, rel=1e-9)
    assert 0.0 < out.tau[0] / free.tau[0] < 1.0
    two = CartesianController(UARM2, CartesianMotion.make(JointRoles.parse("2AP"), "x"),
                              vsc(), brake_limit=BrakeLimit(5.65))
    assert not two.compute(0.0, np.deg2rad([90.0, 90.0]), np.zeros(2), ref).brake_limited
