"""G_rc of (5.4) and the A/P/AP surfaces (Examples 5.1-5.3) against closed forms and laws."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from tests.planning.conftest import I2, L1, LC2, M2, deg, random_arm
from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning import (
    PlanningAssumptionError,
    SingularGainError,
    surface_curve,
    surface_path,
    velocity_gain,
)
from uarm_ros.planning.inertia_field import InertiaField
from uarm_ros.planning.sensitivity import simulate_ideal_p_motion


def gain_5_5(q2: float) -> float:
    """(5.5) read with M22 = m2 lc2^2 + I2 (docs/errata.md#eq-5-5): G = -M22 / M21."""
    m22 = M2 * LC2**2 + I2
    m21 = M2 * (LC2**2 + L1 * LC2 * np.cos(q2)) + I2
    return -m22 / m21


def q1_5_6(q2: float) -> float:
    """(5.6): the closed-form P surface from [0, 0], a = m2 lc2^2 + I2, b = m2 l1 lc2."""
    a, b = M2 * LC2**2 + I2, M2 * L1 * LC2
    w = np.sqrt(a * a - b * b)

    def f(theta: float) -> float:
        return 2.0 / w * np.arctan(w / (a + b) * np.tan(theta / 2.0))

    return a * (f(0.0) - f(q2))


@given(st.floats(-2.1, 2.1))
@settings(max_examples=40, deadline=None)
def test_gain_equals_5_5(arm2, roles2, q2):
    """Example 5.2: G_rc(q2) = -M22/M21 (5.5), a scalar, to 1e-12; q1 does not enter."""
    g = velocity_gain(arm2, roles2.motion((1,)), [0.7, q2])
    assert g.shape == (1, 1)
    assert g[0, 0] == pytest.approx(gain_5_5(q2), rel=1e-12)


def test_m21_is_bounded_away_from_zero_inside_theta(arm2):
    """Example 5.2: M21 > 0 inside Theta = [-120, 120]^2 deg, so G_rc is defined everywhere."""
    q2 = deg(*np.linspace(-120, 120, 241))
    m = InertiaField.of(arm2).inertia(np.stack([np.zeros_like(q2), q2], axis=1))
    assert np.min(m[:, 1, 0]) > 0.05   # 0.0557 kg m^2 at q2 = +-120 deg


def test_p_surface_from_rest_at_zero_matches_quadrature_and_5_6(arm2, roles2):
    """Examples 5.1/5.2: the P surface from [0, 0]; q1(q2) = integral of -M22/M21 (scipy quad,
    1e-13) and the closed form (5.6); agreement to 1e-9 rad. Section 5.3 quotes ~[-55, 80]."""
    path = surface_path(arm2, roles2.motion((1,)), [0.0, 0.0], deg(80))
    q = path.q
    assert q[-1, 1] == deg(80)[0]
    for k in (len(q) // 4, len(q) // 2, len(q) - 1):
        ref = quad(gain_5_5, 0.0, q[k, 1], epsabs=1e-13, epsrel=1e-13)[0]
        assert q[k, 0] == pytest.approx(ref, abs=1e-9)
        assert q[k, 0] == pytest.approx(q1_5_6(q[k, 1]), abs=1e-9)
    assert np.degrees(q[-1, 0]) == pytest.approx(-55.0, abs=0.5)
    assert np.max(np.abs(np.diff(np.degrees(q), axis=0))) <= 0.25 + 1e-9


def test_a_surface_keeps_the_passive_joint_and_spans_theta(arm2, roles2):
    """Example 5.2: an A motion moves along q2 = k2 from limit to limit."""
    curve = surface_curve(arm2, roles2.motion((0,)), deg(10, -80))
    assert np.all(curve.q[:, 1] == deg(-80)[0])
    assert np.degrees(curve.q[[0, -1], 0]) == pytest.approx([-120.0, 120.0], abs=1e-9)
    assert curve.end_reason == "limit"


def test_p_surfaces_of_example_5_3_are_translates_in_q1(arm2, roles2):
    """Figure 5.2 (20 deg grid): M does not depend on q1, so the P surface through [k, 0] is
    the one through [0, 0] shifted by k in q1 (to 1e-9 rad)."""
    P = roles2.motion((1,))
    ref = surface_path(arm2, P, [0.0, 0.0], deg(-100)).q
    for k in (-40.0, 20.0, 60.0):
        shifted = surface_path(arm2, P, deg(k, 0), deg(-100)).q
        assert shifted[:, 0] - deg(k)[0] == pytest.approx(ref[:, 0], abs=1e-9)


def test_example_5_3_p_steps_follow_the_p_surface(arm2, roles2):
    """Example 5.3: 10 deg P steps at 10 deg/s from [0, -80] (ideal closed loop) stay close to
    the P surface: each step's end lies within 0.1 deg of the surface's point in q1 (we get
    0.082 deg for the first step, less later; S makes k of (5.2) drift within a step)."""
    P = roles2.motion((1,))
    q = deg(0, -80)
    for _ in range(4):
        target = q[1] + deg(10)[0]
        run = simulate_ideal_p_motion(arm2, P, q, [target], 1.0)
        on_surface = surface_path(arm2, P, q, [target]).q[-1]
        assert np.degrees(abs(run.q[-1, 0] - on_surface[0])) < 0.1
        q = run.q[-1]


@given(st.integers(0, 10_000), st.sampled_from([(3, (0, 1)), (4, (0, 2)), (3, (0,)), (5, (1, 3))]))
@settings(max_examples=12, deadline=None)
def test_surface_paths_keep_the_unlocked_momentum_zero(seed, case):
    """(5.2) with k = 0 for any n and n_a: along every P/AP path M_u(q) dq/ds = 0 (Pinocchio's M
    at the samples, dq/ds by central differences of the samples; 1e-6 relative)."""
    n, active = case
    rng = np.random.default_rng(seed)
    arm = random_arm(rng, n)
    roles = JointRoles(n, active)
    passive = roles.passive
    controlled = tuple(sorted(rng.choice(passive, size=min(len(passive), roles.n_a), replace=False)))
    controlled = controlled + tuple(active[: roles.n_a - len(controlled)])
    motion = roles.motion(controlled)
    q0 = rng.uniform(-1.0, 1.0, n)
    target = q0[list(motion.controlled)] + rng.uniform(-0.3, 0.3, roles.n_a)
    try:
        q = surface_path(arm, motion, q0, target, step=np.radians(0.05)).q
    except SingularGainError:
        reject()                     # a random arm without coupling there: not a case of (5.2)
    dq = (q[2:] - q[:-2]) / 2.0
    M = arm.inertia_many(q[1:-1])[:, list(motion.unlocked), :]
    mom = np.einsum("kuj,kj->ku", M, dq)
    scale = np.einsum("kuj,kj->ku", np.abs(M), np.abs(dq))
    assert np.all(np.abs(mom) <= 1e-6 * scale + 1e-12)
    for j in motion.locked:
        assert np.all(q[:, j] == q0[j])


def test_inertia_field_reproduces_pinocchio_for_random_arms():
    """The exact trigonometric fit of M, its derivative and C qd against the model (1e-12)."""
    rng = np.random.default_rng(7)
    for n in (2, 3, 4, 6):
        arm = random_arm(rng, n)
        field = InertiaField.of(arm)
        Q = rng.uniform(-np.pi, np.pi, (20, n))
        QD = rng.uniform(-2, 2, (20, n))
        assert np.max(np.abs(field.inertia(Q) - arm.inertia_many(Q))) < 1e-12
        cq = np.array([arm.bias(q, qd) for q, qd in zip(Q, QD, strict=True)])
        assert np.max(np.abs(field.coriolis_vector(Q, QD) - cq)) < 1e-11
        h = 1e-6
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            fd = (arm.inertia_many(Q + e) - arm.inertia_many(Q - e)) / (2 * h)
            assert np.max(np.abs(field.inertia_derivative(Q)[:, j] - fd)) < 1e-8


def test_gravity_is_refused(arm2, roles2):
    """Section 5.2 assumes horizontal arms or no gravity."""
    heavy = arm2.replace(gravity=9.81)
    with pytest.raises(PlanningAssumptionError, match="gravity 9.81.*section 5.2"):
        velocity_gain(heavy, roles2.motion((1,)), [0, 0])
    with pytest.raises(PlanningAssumptionError, match="horizontal arms"):
        surface_path(heavy, roles2.motion((1,)), [0, 0], [0.1])


def test_singular_m_ur_is_refused():
    """Example 3.3's arm: M21 = 0.2 + 0.316 cos q2 vanishes at q2 = +-129.3 deg."""
    arm = Arm.from_yaml("config/arms/example3_3.yaml")
    P = JointRoles.parse([1], n=2).motion((1,))
    q2s = np.arccos(-(1.0 * 0.316**2 + 0.1) / (1.0 * 1.0 * 0.316))
    with pytest.raises(SingularGainError, match="M_ur is singular at q = .* G_rc of \\(5.4\\)"):
        velocity_gain(arm, P, [0.0, q2s])
    with pytest.raises(SingularGainError, match="singular near q"):
        surface_path(arm, P, [0.0, 0.0], deg(170))
    # q1 diverges only logarithmically there: give it room so that the singularity stops the curve
    curve = surface_curve(arm, P, [0.0, 0.0], limits=[[-1e3, 1e3], [-np.pi, np.pi]])
    assert curve.end_reason == "singular"
    assert np.max(np.abs(curve.q[:, 1])) < q2s


def test_bad_arguments_are_refused(arm2, roles2):
    P = roles2.motion((1,))
    with pytest.raises(ValueError, match="q_c_end: expected 1 values"):
        surface_path(arm2, P, [0, 0], [0.1, 0.2])
    with pytest.raises(ValueError, match="q0: expected 2 joint angles"):
        surface_path(arm2, P, [0, 0, 0], [0.1])
    with pytest.raises(ValueError, match="step: .* must be > 0"):
        surface_path(arm2, P, [0, 0], [0.1], step=0.0)
    with pytest.raises(ValueError, match="outside the joint limits"):
        surface_curve(arm2, P, deg(0, 130))
    with pytest.raises(ValueError, match="axis: 1"):
        surface_curve(arm2, P, [0, 0], axis=1)
