"""Table 4.1 and feedback linearisation (4.7)-(4.8): with the exact model, qdd_c = u."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest

from tests.control.ideal_plant import brake_torques, free_accelerations, free_joints
from uarm_ros.analysis.coupling import rho_tau
from uarm_ros.control import (
    DEFAULT_MAX_CONDITION,
    ControlError,
    NotInvertibleError,
    StrategyPlan,
    check_motion,
    feedback_linearisation,
    joint_torques,
    open_loop,
)
from uarm_ros.model import Arm, Friction, JointRoles, Strategy

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
# a vertical arm with friction, so that b holds every term of (3.1)
VERTICAL3 = Arm.uniform(3, gravity=9.81).replace(
    friction=Friction(viscous=(0.1, 0.05, 0.02), coulomb=(0.2, 0.1, 0.05)))


def all_motions(n):
    """Every motion of every joint-role assignment of an n-joint arm (A, P and AP)."""
    for n_a in range(1, n):
        for active in combinations(range(n), n_a):
            roles = JointRoles(n, active)
            for c in combinations(range(n), n_a):
                if len([i for i in c if i in roles.passive]) <= n_a:
                    yield roles.motion(controlled=c)


MOTIONS = [(arm, m) for arm in (UARM2,) for m in all_motions(2)] + \
          [(arm, m) for arm in (UARM3, VERTICAL3) for m in all_motions(3)]


def test_every_strategy_appears():
    assert {m.strategy for _, m in MOTIONS} == {Strategy.A, Strategy.P, Strategy.AP}


@pytest.mark.parametrize("arm, motion", MOTIONS, ids=lambda x: getattr(x, "name", None) or
                         f"{x.roles.label()}-c{x.controlled_joints}")
def test_feedback_linearisation_gives_qdd_c_equal_u(arm, motion):
    """(4.8): tau_a of (4.7) applied to the ideal plant (locked joints held) yields qdd_c = u,
    at random states, to 1e-9 (relative to the size of u and of the velocity terms)."""
    rng = np.random.default_rng(7)
    free = free_joints(motion)
    checked = 0
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        qd = rng.normal(0.0, 2.0, arm.n)
        qd[list(motion.locked)] = 0.0                # locked joints do not move
        u = rng.normal(0.0, 10.0, motion.roles.n_a)
        try:
            ol = open_loop(arm, q, qd, motion)
        except NotInvertibleError:
            continue                                  # a configuration without coupling
        tau = joint_torques(motion, feedback_linearisation(ol, u))
        qdd = free_accelerations(arm, q, qd, tau, free)
        scale = 1.0 + np.abs(u).max() + np.abs(qd).max() ** 2
        assert np.abs(qdd[list(motion.controlled)] - u).max() <= 1e-9 * scale
        assert np.all(tau[list(motion.roles.passive)] == 0.0)
        checked += 1
    assert checked >= 15


def test_ideal_plant_agrees_with_forward_dynamics_and_brake_torques():
    """The test plant: arm.forward_dynamics with the brake torque of the locked joints."""
    motion = JointRoles.parse("3APP").motion(controlled=(1,))
    q, qd = np.array([0.3, -0.5, 1.1]), np.array([0.4, -1.0, 0.0])
    tau = np.array([0.7, 0.0, 0.0])
    free = free_joints(motion)
    held = brake_torques(UARM3, q, qd, tau, free)
    qdd = UARM3.forward_dynamics(q, qd, held)
    np.testing.assert_allclose(qdd, free_accelerations(UARM3, q, qd, tau, free), atol=1e-12)
    assert abs(qdd[2]) < 1e-12


def test_table_4_1_against_the_inverse_of_the_free_inertia():
    """Independent route: qdd_f = M_ff^-1 (tau_f - b_f), so Mbar^-1 = (M_ff^-1)[c, a] and
    bbar = Mbar (M_ff^-1)[c, f] b_f; and for P, Mbar^-1 is W_ua of (4.12), rho_tau its |det|."""
    rng = np.random.default_rng(3)
    for arm, motion in MOTIONS:
        q = rng.uniform(-2, 2, arm.n)
        qd = rng.normal(size=arm.n)
        try:
            ol = open_loop(arm, q, qd, motion)
        except NotInvertibleError:
            continue
        f = list(free_joints(motion))
        Minv = np.linalg.inv(arm.inertia(q)[np.ix_(f, f)])
        rows = [f.index(i) for i in motion.controlled]
        cols = [f.index(i) for i in motion.roles.active]
        Mbar = np.linalg.inv(Minv[np.ix_(rows, cols)])
        bbar = Mbar @ Minv[rows] @ arm.bias(q, qd)[f]
        np.testing.assert_allclose(ol.Mbar, Mbar, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ol.bbar, bbar, rtol=1e-8, atol=1e-10)
        if motion.strategy is not Strategy.A:
            expected = rho_tau(arm, q, motion.roles.active, motion.unlocked)   # (3.37)
            assert ol.rho_tau == pytest.approx(expected, rel=1e-9)


def test_strategy_a_is_the_fully_actuated_arm_with_brakes():
    """(4.2): Mbar = M_aa, bbar = b_a; controlled order sets the columns."""
    motion = JointRoles.parse("3APA").motion(controlled=(2, 0))
    q, qd = np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, -0.5])
    ol = open_loop(UARM3, q, qd, motion)
    M, b = UARM3.inertia(q), UARM3.bias(q, qd)
    np.testing.assert_array_equal(ol.Mbar, M[np.ix_([0, 2], [2, 0])])
    np.testing.assert_array_equal(ol.bbar, b[[0, 2]])
    assert np.isnan(ol.condition) and np.isnan(ol.rho_tau)


def test_p_motion_refuses_where_m_ua_vanishes():
    """(3.25): M_ua = m2 (lc2^2 + l1 lc2 cos q2) + I2 of a 2-link arm vanishes at
    cos q2 = -(m2 lc2^2 + I2) / (m2 l1 lc2): no torque at joint 1 moves joint 2 (Theorem 4.2);
    with m2 = 1 kg, lc2 = 0.1 m, I2 = 0.001 kg m^2, l1 = 0.3 m that is q2 = 111.5 deg."""
    arm = Arm.from_dict({"links": [{"mass": 1, "inertia": 0.1, "length": 0.3, "com": 0.15},
                                   {"mass": 1, "inertia": 0.001, "length": 0.3, "com": 0.1}]})
    q2 = np.arccos(-(0.01 + 0.001) / 0.03)
    q = np.array([0.0, q2])
    assert abs(arm.inertia(q)[1, 0]) < 1e-15
    motion = JointRoles.parse("2AP").motion(controlled=(1,))
    with pytest.raises(NotInvertibleError,
                       match=r"P motion \(controlled joints \[2\], locked \[\]\) at q = "
                             r"\[0.0, 111.51\] deg: M_ua (is singular|is not invertible)") as info:
        open_loop(arm, q, np.zeros(2), motion)
    assert info.value.strategy == "P" and info.value.joints == [2] and info.value.matrix == "M_ua"
    assert info.value.q_deg == [0.0, 111.51]
    away = open_loop(arm, q + [0, 0.3], np.zeros(2), motion)     # away from it: computed
    assert np.isfinite(away.Mbar).all() and 1.0 <= away.condition < DEFAULT_MAX_CONDITION
    assert away.rho_tau == pytest.approx(rho_tau(arm, q + [0, 0.3], (0,), (1,)), rel=1e-9)


def test_condition_threshold_is_a_parameter_and_names_the_matrix():
    motion = JointRoles.parse("3APP").motion(controlled=(2,))
    q = np.deg2rad([0, 0, 120])
    kappa = open_loop(UARM3, q, np.zeros(3), motion).condition
    assert 1 < kappa < 1e3
    with pytest.raises(NotInvertibleError, match=r"M_ua is not invertible: kappa = .* exceeds "
                                                 r"max_condition = 2"):
        open_loop(UARM3, q, np.zeros(3), motion, max_condition=2.0)
    ap = JointRoles.parse("3APA").motion(controlled=(0, 1))
    with pytest.raises(NotInvertibleError, match=r"AP motion \(controlled joints \[1, 2\], "
                                                 r"locked \[\]\) .* M_ur is not invertible"):
        open_loop(UARM3, q, np.zeros(3), ap, max_condition=1.5)


@pytest.mark.parametrize("value", [1.0, 0.5, float("inf"), float("nan")])
def test_bad_max_condition(value):
    with pytest.raises(ValueError, match="max_condition: .* must be a finite number > 1"):
        StrategyPlan(JointRoles.parse("2AP").motion(controlled=(1,)), value)


def test_motion_for_another_arm_is_refused():
    motion = JointRoles.parse("3APP").motion(controlled=(1,))
    with pytest.raises(ControlError, match=r"the motion is for a 3-joint arm, the model "
                                           r"'uarm2' has 2 joints"):
        open_loop(UARM2, np.zeros(2), np.zeros(2), motion)
    with pytest.raises(ControlError, match="3-joint arm"):
        check_motion(UARM2, np.zeros(2), motion)


def test_check_motion_passes_where_the_computation_is_possible():
    motion = JointRoles.parse("3APP").motion(controlled=(1,))
    check_motion(UARM3, np.deg2rad([0, 30, 60]), motion)
    with pytest.raises(NotInvertibleError, match="M_ua"):
        check_motion(UARM3, np.deg2rad([0, 30, 60]), motion, max_condition=1.01)
