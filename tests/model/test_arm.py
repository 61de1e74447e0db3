"""The Arm's rigid-body terms against references that do not use Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from tests.model import lagrange
from uarm_ros.model import Arm, Friction, Link

RNG = np.random.default_rng(20261212)


def random_arm(rng: np.random.Generator, n: int, gravity: float = 0.0) -> Arm:
    links = []
    for _ in range(n):
        length = rng.uniform(0.1, 1.0)
        links.append(Link(mass=rng.uniform(0.2, 3.0), inertia=rng.uniform(0.001, 0.2),
                          length=length, com=rng.uniform(0.0, length)))
    return Arm(links=tuple(links), gravity=gravity)


def params(arm: Arm):
    m = np.array([k.mass for k in arm.links])
    I = np.array([k.inertia for k in arm.links])
    lc = np.array([k.com for k in arm.links])
    return m, I, arm.lengths, lc


def test_inertia_of_two_links_equals_closed_form_3_24():
    """(3.24), the 2-link planar arm of Figure 3.2, with the Table 4.3 parameters."""
    arm = Arm.from_yaml("config/arms/uarm2.yaml")
    (m1, m2), (I1, I2), (l1, _), (lc1, lc2) = (
        [k.mass for k in arm.links], [k.inertia for k in arm.links],
        arm.lengths, [k.com for k in arm.links])
    for q2 in np.linspace(-np.pi, np.pi, 13):
        c2 = np.cos(q2)
        M11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
        M12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
        M22 = m2 * lc2**2 + I2
        expected = np.array([[M11, M12], [M12, M22]])
        np.testing.assert_allclose(arm.inertia([0.7, q2]), expected, rtol=0, atol=1e-12)


def test_printed_3_30_m12_is_a_typo_and_the_derived_one_is_the_models():
    """(3.30) prints M12 = m2 (l1^2 + lc2^2 + l1 lc2 c2) + m3 (l1^2 + lc3^2 + l1 l2 c2 + ...):
    a stray m2 l1^2, and l1^2 where m3's term has l2^2. The derived M12 (the other five
    entries print correctly) equals the model to 1e-12 for the UARM (Table 4.17, unequal
    lengths); the printed one is off by m2 l1^2 + m3 (l1^2 - l2^2) (Table 3.1's equal lengths
    hide the second term, not the first)."""
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    (m1, m2, m3), (I1, I2, I3), (l1, l2, _), (lc1, lc2, lc3) = params(arm)
    for q2, q3 in RNG.uniform(-np.pi, np.pi, (20, 2)):
        c2, c3, c23 = np.cos(q2), np.cos(q3), np.cos(q2 + q3)
        m = arm.inertia([0.3, q2, q3])
        M11 = (m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
               + m3 * (l1**2 + l2**2 + lc3**2 + 2 * l1 * l2 * c2 + 2 * l1 * lc3 * c23
                       + 2 * l2 * lc3 * c3) + I1 + I2 + I3)
        M12 = (m2 * (lc2**2 + l1 * lc2 * c2)
               + m3 * (l2**2 + lc3**2 + l1 * l2 * c2 + l1 * lc3 * c23 + 2 * l2 * lc3 * c3)
               + I2 + I3)
        printed = (m2 * (l1**2 + lc2**2 + l1 * lc2 * c2)
                   + m3 * (l1**2 + lc3**2 + l1 * l2 * c2 + l1 * lc3 * c23 + 2 * l2 * lc3 * c3)
                   + I2 + I3)
        M13 = m3 * (lc3**2 + l1 * lc3 * c23 + l2 * lc3 * c3) + I3
        M22 = m2 * lc2**2 + m3 * (l2**2 + lc3**2 + 2 * l2 * lc3 * c3) + I2 + I3
        M23 = m3 * (lc3**2 + l2 * lc3 * c3) + I3
        M33 = m3 * lc3**2 + I3
        expected = np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])
        np.testing.assert_allclose(m, expected, rtol=0, atol=1e-12)
        assert printed - m[0, 1] == pytest.approx(m2 * l1**2 + m3 * (l1**2 - l2**2), abs=1e-12)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("g", [0.0, 9.81])
def test_inertia_and_bias_equal_a_lagrange_derivation(n, g):
    """M and b = C qd + G against centre-of-mass Jacobians and complex-step Lagrange, 1e-9."""
    rng = np.random.default_rng(100 * n + int(g))
    for _ in range(5):
        arm = random_arm(rng, n, gravity=g)
        m, I, l, lc = params(arm)
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-3, 3, n)
        np.testing.assert_allclose(arm.inertia(q), lagrange.inertia(m, I, l, lc, q), atol=1e-9)
        np.testing.assert_allclose(arm.bias(q, qd), lagrange.bias(m, I, l, lc, g, q, qd), atol=1e-9)
        np.testing.assert_allclose(arm.coriolis(q, qd), lagrange.coriolis(m, I, l, lc, q, qd),
                                   atol=1e-9)
        np.testing.assert_allclose(arm.gravity_torque(q), lagrange.gravity(m, l, lc, g, q),
                                   atol=1e-9)


def test_bias_adds_viscous_and_coulomb_friction():
    arm = Arm.uniform(3).replace(friction=Friction(viscous=(0.1, 0.2, 0.3), coulomb=(1, 0, 2)))
    frictionless = Arm.uniform(3)
    q, qd = np.array([0.1, 0.2, 0.3]), np.array([1.0, -2.0, -0.5])
    expected = np.array([0.1 * 1 + 1, 0.2 * -2, 0.3 * -0.5 - 2])
    np.testing.assert_allclose(arm.bias(q, qd) - frictionless.bias(q, qd), expected, atol=1e-12)


arms = st.builds(
    lambda n, seed, g: random_arm(np.random.default_rng(seed), n, g),
    st.integers(2, 6), st.integers(0, 2**32 - 1), st.sampled_from([0.0, 9.81]))
angles = st.lists(st.floats(-2 * np.pi, 2 * np.pi), min_size=6, max_size=6)


@settings(max_examples=60, deadline=None)
@given(arm=arms, q=angles)
def test_inertia_is_symmetric_positive_definite(arm, q):
    """Property 1."""
    M = arm.inertia(np.array(q[: arm.n]))
    np.testing.assert_allclose(M, M.T, atol=1e-14)
    assert np.linalg.eigvalsh(M).min() > 0


@settings(max_examples=60, deadline=None)
@given(arm=arms, q=angles, qd=angles)
def test_mdot_minus_2c_is_skew_symmetric(arm, q, qd):
    """Property 2: N = Mdot - 2C is skew-symmetric; Mdot by central differences along qd."""
    q_, qd_ = np.array(q[: arm.n]), np.array(qd[: arm.n])
    h = 1e-6
    Mdot = (arm.inertia(q_ + h * qd_) - arm.inertia(q_ - h * qd_)) / (2 * h)
    N = Mdot - 2 * arm.coriolis(q_, qd_)
    scale = 1 + np.abs(Mdot).max()
    np.testing.assert_allclose(N + N.T, 0, atol=1e-6 * scale)


@pytest.mark.parametrize("g", [0.0, 9.81])
def test_energy_balance_along_a_free_and_a_driven_motion(g):
    """Property 3 (3.16)-(3.18): dK/dt = qd^T (tau - G); so K + V changes by the work of tau.

    3 links, joint 1 driven by a known torque, joints 2 and 3 unlocked (tau = 0).
    Integrated with scipy's DOP853 at rtol 1e-11; the balance holds to 1e-8 J.
    """
    arm = random_arm(np.random.default_rng(7), 3, gravity=g)
    drive = [lambda t: 0.0, lambda t: 0.3 * np.sin(3 * t)]
    for torque in drive:
        def rhs(t, x, torque=torque):
            q, qd = x[:3], x[3:6]
            tau = np.array([torque(t), 0.0, 0.0])
            qdd = arm.forward_dynamics(q, qd, tau)
            return np.concatenate([qd, qdd, [qd[0] * tau[0]]])  # last state: work done

        x0 = np.array([0.2, -0.4, 1.0, 0.5, -1.0, 2.0, 0.0])
        sol = solve_ivp(rhs, (0, 2.0), x0, method="DOP853", rtol=1e-11, atol=1e-12)
        xT = sol.y[:, -1]

        def energy(x):
            return arm.kinetic_energy(x[:3], x[3:6]) + arm.potential_energy(x[:3])

        assert energy(xT) - energy(x0) == pytest.approx(xT[6], abs=1e-8)


def test_jacobian_matches_2_16_and_finite_differences():
    arm = Arm.uniform(3)
    l1, l2, l3 = arm.lengths
    q = np.array([0.3, -0.7, 1.1])
    s = np.sin(np.cumsum(q))
    c = np.cos(np.cumsum(q))
    expected = np.array([
        [-l1 * s[0] - l2 * s[1] - l3 * s[2], -l2 * s[1] - l3 * s[2], -l3 * s[2]],
        [l1 * c[0] + l2 * c[1] + l3 * c[2], l2 * c[1] + l3 * c[2], l3 * c[2]],
    ])  # (2.16)
    np.testing.assert_allclose(arm.jacobian(q), expected, atol=1e-14)
    h = 1e-7
    fd = np.column_stack([(arm.tip(q + h * e) - arm.tip(q - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(arm.jacobian(q), fd, atol=1e-8)


def test_jacobian_dot_matches_finite_differences():
    arm = random_arm(RNG, 4)
    q, qd = RNG.uniform(-2, 2, 4), RNG.uniform(-2, 2, 4)
    h = 1e-6
    fd = (arm.jacobian(q + h * qd) - arm.jacobian(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(arm.jacobian_dot(q, qd), fd, atol=1e-8)


def test_forward_kinematics_stretches_along_x_at_zero():
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    fk = arm.forward_kinematics(np.zeros(3))
    np.testing.assert_allclose(fk[:, 1], 0)
    np.testing.assert_allclose(fk[:, 0], np.concatenate([[0], np.cumsum(arm.lengths)]))
    np.testing.assert_allclose(arm.tip([np.pi / 2, 0, 0]), [0, arm.lengths.sum()], atol=1e-15)


def test_inertia_many_equals_inertia_row_by_row():
    arm = random_arm(RNG, 3)
    Q = RNG.uniform(-np.pi, np.pi, (50, 3))
    stack = arm.inertia_many(Q)
    for k in range(50):
        np.testing.assert_array_equal(stack[k], arm.inertia(Q[k]))


def test_scaled_applies_b1_and_keeps_the_nominal_arm():
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    est = arm.scaled([2.0, 0.5, 1.5, 3.0])
    for nominal, estimate in zip(arm.links, est.links, strict=True):
        assert estimate.mass == pytest.approx(2.0 * nominal.mass)
        assert estimate.length == pytest.approx(0.5 * nominal.length)
        assert estimate.com == pytest.approx(1.5 * nominal.com)   # may exceed l: an estimate
        assert estimate.inertia == pytest.approx(3.0 * nominal.inertia)
    assert arm.links[0].mass == 0.994
    with pytest.raises(ValueError, match="must be > 0"):
        arm.scaled([1, 1, 0, 1])


def test_wrong_vector_length_is_refused():
    arm = Arm.uniform(3)
    with pytest.raises(ValueError, match="expected a vector of 3 values"):
        arm.inertia([0.0, 0.0])


def test_urdf_round_trips_through_pinocchio_urdf_parser():
    """URDF export read back by Pinocchio's own URDF parser gives the same M and b."""
    arm = Arm.from_yaml("config/arms/uarm3.yaml").replace(gravity=9.81)
    urdf = arm.to_urdf()
    model = pin.buildModelFromXML(urdf)
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3))
    data = model.createData()
    assert [model.names[i] for i in range(1, model.njoints)] == ["joint1", "joint2", "joint3"]
    np.testing.assert_allclose(model.lowerPositionLimit, np.deg2rad([-120] * 3))
    for _ in range(5):
        q, qd = RNG.uniform(-2, 2, 3), RNG.uniform(-2, 2, 3)
        np.testing.assert_allclose(pin.crba(model, data, q), arm.inertia(q), atol=1e-12)
        np.testing.assert_allclose(pin.nonLinearEffects(model, data, q, qd), arm.bias(q, qd),
                                   atol=1e-12)
