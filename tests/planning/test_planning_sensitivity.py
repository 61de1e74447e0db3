"""The sensitivity S of (5.1)/(5.3), ideal P motions and the map of Figure 5.1 (Example 5.1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from tests.model import lagrange
from tests.planning.conftest import L1, LC2, M2, deg
from uarm_ros.model import Friction, JointRoles
from uarm_ros.planning import (
    PlanningAssumptionError,
    PlanningError,
    fastest_speed,
    kinetic_energy_sensitivity,
    max_sensitivity,
    sensitivity_many,
    sensitivity_map,
    simulate_ideal_p_motion,
)
from uarm_ros.planning.sensitivity import quintic


def s_5_3(q, qd):
    """(5.3): S = -2 m2 l1 lc2 sin q2 (qd1^2 + qd1 qd2), Table 5.1."""
    return -2 * M2 * L1 * LC2 * np.sin(q[..., 1]) * (qd[..., 0] ** 2 + qd[..., 0] * qd[..., 1])


@given(st.lists(st.floats(-3, 3), min_size=4, max_size=4))
@settings(max_examples=40, deadline=None)
def test_sensitivity_equals_5_3(arm2, values):
    """Example 5.1: finite differences of the model's M and the analytic field both give (5.3)."""
    q, qd = np.array(values[:2]), np.array(values[2:])
    ref = s_5_3(q, qd)
    assert kinetic_energy_sensitivity(arm2, q, qd, [1])[0] == pytest.approx(ref, abs=1e-9)
    assert sensitivity_many(arm2, q[None], qd[None], [1])[0, 0] == pytest.approx(ref, abs=1e-12)


def test_sensitivity_of_three_links_matches_an_independent_lagrange_derivation(arm3):
    """(5.1) for the UARM (Table 4.17) against tests/model/lagrange.py's complex-step dM/dq."""
    m = np.array([k.mass for k in arm3.links])
    I = np.array([k.inertia for k in arm3.links])
    lc = np.array([k.com for k in arm3.links])
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        for j in (1, 2):
            e = np.zeros(3, dtype=complex)
            e[j] = 1j * lagrange.H
            dM = np.imag(lagrange.inertia(m, I, arm3.lengths, lc, q + e)) / lagrange.H
            ref = qd @ dM @ qd
            assert sensitivity_many(arm3, q[None], qd[None], [j])[0, 0] == pytest.approx(ref, abs=1e-12)
            assert kinetic_energy_sensitivity(arm3, q, qd, [j])[0] == pytest.approx(ref, abs=1e-8)


def test_quintic_is_the_control_packages_fifth_order_polynomial():
    """One polynomial for the whole project: section 5.2's rest-to-rest profile."""
    from uarm_ros.control.trajectories import QuinticTrajectory

    traj = QuinticTrajectory([0.0], [1.0], 0.0, 2.0)
    for t in np.linspace(0, 2, 9):
        ref = traj.sample(float(t))
        p, dp, ddp = quintic(np.array(t / 2.0))
        assert (float(p), float(dp) / 2, float(ddp) / 4) == pytest.approx(
            (ref.q[0], ref.qd[0], ref.qdd[0]), abs=1e-12)


def test_ideal_p_motion_matches_an_independent_integration(arm2, roles2):
    """qdd_1 = -(M22 qdd_2 + b_2)/M21 with Pinocchio's M and b, solved by DOP853 (rtol 1e-12),
    against our RK4 on the fitted field: 1e-9 rad, 1e-8 rad/s."""
    T, D = 1.0, deg(20)[0]

    def f(t, y):
        p, dp, ddp = quintic(np.array(t / T))
        q = np.array([y[0], D * p])
        qd = np.array([y[1], D * dp / T])
        M, b = arm2.inertia(q), arm2.bias(q, qd)
        return [y[1], -(M[1, 1] * D * ddp / T**2 + b[1]) / M[1, 0]]

    sol = solve_ivp(f, (0, T), [0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-13,
                    dense_output=True)
    run = simulate_ideal_p_motion(arm2, roles2.motion((1,)), [0.0, 0.0], [D], T)
    ref = sol.sol(run.t)
    assert np.max(np.abs(run.q[:, 0] - ref[0])) < 1e-9
    assert np.max(np.abs(run.qd[:, 0] - ref[1])) < 1e-8
    assert run.q[-1, 1] == pytest.approx(D, abs=1e-15)


def test_an_ideal_motion_on_any_reference_is_the_quintics_for_the_quintic(arm3):
    """simulate_ideal_reference with the rest-to-rest quintic is simulate_ideal_p_motion
    (1e-9 rad): joint 2 of the 3-link UARM moved 40 deg in 1.5 s, joint 3 unlocked free."""
    from uarm_ros.control.trajectories import QuinticTrajectory
    from uarm_ros.planning.sensitivity import simulate_ideal_reference

    roles = JointRoles.parse("3APP")
    motion = roles.motion((1,))                       # P motion of joint 2, joint 3 locked
    q0 = deg(10, 0, 20)
    a = simulate_ideal_p_motion(arm3, motion, q0, deg(40), 1.5)
    b = simulate_ideal_reference(arm3, motion, q0, QuinticTrajectory(deg(0), deg(40), 2.0, 3.5))
    assert np.max(np.abs(a.t - b.t)) < 1e-12
    assert np.max(np.abs(a.q - b.q)) < 1e-9 and np.max(np.abs(a.qd - b.qd)) < 1e-8


def test_an_ideal_motion_through_via_points_matches_an_independent_integration(arm2, roles2):
    """A clamped cubic spline through via points (move(2, [30, -10, 20], [1s, 2s, 3s])):
    qdd_1 = -(M22 qdd_2 + b_2)/M21 with Pinocchio's M and b, by DOP853, against our RK4 on the
    fitted field: 1e-8 rad. Its joint 1 differs from the straight quintic's."""
    from uarm_ros.control.trajectories import CubicSplineTrajectory
    from uarm_ros.planning.sensitivity import simulate_ideal_reference

    spline = CubicSplineTrajectory([0.0, 1.0, 2.0, 3.0], deg(0, 30, -10, 20)[:, None])

    def f(t, y):
        s = spline.sample(float(t))
        q = np.array([y[0], s.q[0]])
        qd = np.array([y[1], s.qd[0]])
        M, b = arm2.inertia(q), arm2.bias(q, qd)
        return [y[1], -(M[1, 1] * s.qdd[0] + b[1]) / M[1, 0]]

    sol = solve_ivp(f, (0.0, 3.0), [0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-13,
                    dense_output=True)
    run = simulate_ideal_reference(arm2, roles2.motion((1,)), [0.0, 0.0], spline, steps=600)
    ref = sol.sol(run.t)
    assert np.max(np.abs(run.q[:, 0] - ref[0])) < 1e-8, np.max(np.abs(run.q[:, 0] - ref[0]))
    assert run.q[-1, 1] == pytest.approx(deg(20)[0], abs=1e-12)
    straight = simulate_ideal_p_motion(arm2, roles2.motion((1,)), [0.0, 0.0], deg(20), 3.0)
    assert abs(straight.q[-1, 0] - run.q[-1, 0]) > np.radians(1.0)
    assert run.t[-1] == pytest.approx(3.0)


@given(st.floats(2.0, 60.0), st.floats(2.0, 40.0), st.floats(1.5, 4.0))
@settings(max_examples=6, deadline=None)
def test_max_s_scales_with_the_square_of_the_speed(arm2, roles2, disp_deg, speed_deg, factor):
    """No friction, no gravity: time-scaling leaves the path and multiplies velocities, so
    max |S| scales exactly as speed^2 (1e-6 relative) and the end does not move (1e-10 rad)."""
    P = roles2.motion((1,))
    a = max_sensitivity(arm2, P, [0, 0], deg(disp_deg)[0], deg(speed_deg)[0])
    b = max_sensitivity(arm2, P, [0, 0], deg(disp_deg)[0], deg(speed_deg * factor)[0])
    assert b == pytest.approx(a * factor**2, rel=1e-6)
    d = deg(disp_deg)[0]
    slow = simulate_ideal_p_motion(arm2, P, [0, 0], [d], d / deg(speed_deg)[0])
    fast = simulate_ideal_p_motion(arm2, P, [0, 0], [d], d / deg(speed_deg * factor)[0])
    assert np.max(np.abs(slow.q - fast.q)) < 1e-10


def test_example_5_1_claims(arm2, roles2):
    """Example 5.1: 'move 20 degrees at an average angular velocity of 20 degrees/s and always
    keep S below 0.001'; section 5.4: 10 deg at 30 deg/s also below 0.001 (Figure 5.1).
    With average = displacement / duration we get 2.41e-3 and 2.73e-3 N m: both claims fail
    by a factor ~2.5. Both hold if the quoted speed is the polynomial's peak (1.875 x the
    average): 6.9e-4 and 7.8e-4. The simulation choice of section 5.3 (10 deg at 10 deg/s)
    keeps S at 3.0e-4 either way."""
    P = roles2.motion((1,))
    s20 = max_sensitivity(arm2, P, [0, 0], deg(20)[0], deg(20)[0])
    s10 = max_sensitivity(arm2, P, [0, 0], deg(10)[0], deg(30)[0])
    assert s20 == pytest.approx(2.409e-3, rel=1e-3)
    assert s10 == pytest.approx(2.734e-3, rel=1e-3)
    assert max_sensitivity(arm2, P, [0, 0], deg(20)[0], deg(20 / 1.875)[0]) < 1e-3
    assert max_sensitivity(arm2, P, [0, 0], deg(10)[0], deg(30 / 1.875)[0]) < 1e-3
    assert max_sensitivity(arm2, P, [0, 0], deg(10)[0], deg(10)[0]) == pytest.approx(3.04e-4, rel=1e-2)


def test_fastest_speed_for_a_threshold(arm2, roles2):
    """Figure 5.1's use: the fastest average speed keeping max |S| <= 1e-3 N m; the square law
    and bisection through a user simulator agree (1e-3 relative); 10 deg -> 18.1 deg/s."""
    P = roles2.motion((1,))
    v_law = fastest_speed(arm2, P, [0, 0], deg(10)[0], 1e-3)
    assert np.degrees(v_law) == pytest.approx(18.14, abs=0.05)
    assert max_sensitivity(arm2, P, [0, 0], deg(10)[0], v_law) == pytest.approx(1e-3, rel=1e-6)
    calls = []

    def runner(arm, motion, q0, target, duration):
        calls.append(duration)
        return simulate_ideal_p_motion(arm, motion, q0, target, duration)

    v_bis = fastest_speed(arm2, P, [0, 0], deg(10)[0], 1e-3, simulate=runner)
    assert v_bis == pytest.approx(v_law, rel=1e-3)
    assert len(calls) > 5
    assert fastest_speed(arm2, P, [0, 0], deg(20)[0], 1e-3) < v_law    # farther -> slower


def test_map_grows_with_speed_and_displacement(arm2, roles2):
    """Figure 5.1's two observations: max |S| grows (i) with speed for a displacement and (ii)
    with displacement for a speed (checked on a 6 x 6 map from [0, 0])."""
    smap = sensitivity_map(arm2, roles2.motion((1,)), [0, 0], deg(*np.linspace(5, 60, 6)),
                           deg(*np.linspace(5, 40, 6)))
    assert smap.max_abs_s.shape == (6, 6)
    assert np.all(np.diff(smap.max_abs_s, axis=1) > 0)
    assert np.all(np.diff(smap.max_abs_s, axis=0) > 0)
    cell = max_sensitivity(arm2, roles2.motion((1,)), [0, 0], deg(27)[0], deg(19)[0])
    assert smap.max_abs_s[2, 2] == pytest.approx(cell, rel=1e-12)


def test_map_through_a_user_simulator_equals_the_batched_ideal_map(arm2, roles2):
    P = roles2.motion((1,))
    disp, speeds = deg(10, 30), deg(10, 20)
    batched = sensitivity_map(arm2, P, [0, 0], disp, speeds)
    looped = sensitivity_map(arm2, P, [0, 0], disp, speeds, simulate=simulate_ideal_p_motion)
    assert looped.max_abs_s == pytest.approx(batched.max_abs_s, rel=1e-9)


def test_friction_breaks_the_square_law_and_bisection_takes_over(arm2, roles2):
    """With viscous friction on the passive joint the law no longer holds; fastest_speed bisects
    (the result keeps max |S| at the threshold within 1e-3)."""
    arm = arm2.replace(friction=Friction(viscous=(0.0, 0.05), coulomb=(0.0, 0.0)))
    P = JointRoles.parse([1], n=2).motion((1,))
    v = fastest_speed(arm, P, [0, 0], deg(10)[0], 1e-3)
    assert max_sensitivity(arm, P, [0, 0], deg(10)[0], v) == pytest.approx(1e-3, rel=2e-3)


def test_errors(arm2, roles2):
    P = roles2.motion((1,))
    with pytest.raises(ValueError, match="displacement: 0.0 rad; must be a nonzero"):
        max_sensitivity(arm2, P, [0, 0], 0.0, 1.0)
    with pytest.raises(ValueError, match="speed: -1.0 rad/s; must be > 0"):
        max_sensitivity(arm2, P, [0, 0], 0.1, -1.0)
    with pytest.raises(ValueError, match="threshold: 0.0 N m"):
        fastest_speed(arm2, P, [0, 0], 0.1, 0.0)
    with pytest.raises(ValueError, match="bounds"):
        fastest_speed(arm2, P, [0, 0], 0.1, 1e-3, bounds=(1.0, 0.5))
    with pytest.raises(PlanningError, match="even 10.0 rad/s"):
        fastest_speed(arm2, P, [0, 0], 0.5, 1e-9, bounds=(10.0, 20.0))
    with pytest.raises(ValueError, match="durations"):
        simulate_ideal_p_motion(arm2, P, [0, 0], [0.1], 0.0)
    with pytest.raises(ValueError, match="every displacement must be a nonzero"):
        sensitivity_map(arm2, P, [0, 0], [0.0, 0.1], [0.1])
    with pytest.raises(ValueError, match="every average speed must be > 0"):
        sensitivity_map(arm2, P, [0, 0], [0.1], [0.0])
    with pytest.raises(ValueError, match="joints: 5 is not a 0-based joint index"):
        kinetic_energy_sensitivity(arm2, [0, 0], [0, 0], [5])
    with pytest.raises(PlanningAssumptionError, match="gravity"):
        simulate_ideal_p_motion(arm2.replace(gravity=9.81), P, [0, 0], [0.1], 1.0)
