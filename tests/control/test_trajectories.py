"""Trajectories: boundary conditions (to 1e-12), derivatives, holding, input validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.control import (
    CubicSplineTrajectory,
    LinearInterpolation,
    QuinticTrajectory,
    SetPoint,
    Sinusoid,
    Trajectory,
    TrajectoryError,
)

TIMES = [0.5, 1.0, 2.5, 3.0]
POINTS = [[0.0, 1.0], [0.3, -0.2], [1.2, 0.4], [1.5, 1.5]]


def fd(traj, t, h=1e-6):
    """Central differences of q and qd at t."""
    a, b = traj.sample(t - h), traj.sample(t + h)
    return (b.q - a.q) / (2 * h), (b.qd - a.qd) / (2 * h)


def test_every_trajectory_is_a_trajectory():
    for traj in (SetPoint([1.0]), LinearInterpolation(TIMES, POINTS),
                 CubicSplineTrajectory(TIMES, POINTS), QuinticTrajectory([0], [1], 0, 1),
                 Sinusoid([0.0], 0.26, 1.0)):
        assert isinstance(traj, Trajectory)
        r = traj.sample(0.7)
        assert r.q.shape == r.qd.shape == r.qdd.shape == (traj.dim,)


def test_set_point():
    r = SetPoint([1.0, 2.0]).sample(123.0)
    np.testing.assert_array_equal(r.q, [1.0, 2.0])
    assert not r.qd.any() and not r.qdd.any()
    with pytest.raises(ValueError):
        r.q[0] = 5.0                                          # shared, read-only


def test_linear_interpolation_passes_through_the_points_and_holds():
    traj = LinearInterpolation(TIMES, POINTS)
    for t, p in zip(TIMES, POINTS, strict=True):
        np.testing.assert_allclose(traj.sample(t).q, p, atol=1e-12)
    np.testing.assert_allclose(traj.sample(1.0).qd, (np.array(POINTS[2]) - POINTS[1]) / 1.5)
    assert not traj.sample(3.5).qd.any() and not traj.sample(0.0).qd.any()
    np.testing.assert_array_equal(traj.sample(0.0).q, POINTS[0])
    np.testing.assert_array_equal(traj.sample(9.0).q, POINTS[-1])
    np.testing.assert_allclose(fd(traj, 1.7)[0], traj.sample(1.7).qd, atol=1e-8)


def test_cubic_spline_through_via_points_with_zero_end_velocities():
    traj = CubicSplineTrajectory(TIMES, POINTS)
    for t, p in zip(TIMES, POINTS, strict=True):
        np.testing.assert_allclose(traj.sample(t).q, p, atol=1e-12)
    end = traj.sample(TIMES[-1] - 1e-15)
    np.testing.assert_allclose(traj.sample(TIMES[0]).qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(end.qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(end.q, POINTS[-1], atol=1e-12)
    for t in (0.6, 1.0 + 1e-3, 2.2, 2.9):                     # q' = qd, qd' = qdd
        dq, dqd = fd(traj, t)
        r = traj.sample(t)
        np.testing.assert_allclose(dq, r.qd, atol=1e-7)
        np.testing.assert_allclose(dqd, r.qdd, atol=1e-5)
    # the same values as scipy's spline everywhere
    from scipy.interpolate import CubicSpline
    ref = CubicSpline(TIMES, POINTS, bc_type="clamped")
    for t in np.linspace(0.5, 2.99, 17):
        r = traj.sample(float(t))
        np.testing.assert_allclose(r.q, ref(t), atol=1e-13)
        np.testing.assert_allclose(r.qd, ref(t, 1), atol=1e-12)
        np.testing.assert_allclose(r.qdd, ref(t, 2), atol=1e-11)


@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0, 5), st.floats(0.1, 5))
def test_quintic_boundary_conditions(q0, qf, t0, T):
    """Fifth-order polynomial (chapter 5): q(t0) = q0, q(tf) = qf, zero velocity and
    acceleration at both ends. Exact at the ends (held values); the polynomial itself
    meets them: at the floats next to the ends, in the normalised units q / dq, qd T / dq
    and qdd T^2 / dq (dq = qf - q0), within 1e-12."""
    traj = QuinticTrajectory([q0], [qf], t0, t0 + T)
    start, end = traj.sample(t0), traj.sample(t0 + T)
    assert start.q[0] == q0 and end.q[0] == qf
    assert not (start.qd.any() or start.qdd.any() or end.qd.any() or end.qdd.any())
    dq = abs(qf - q0) + 1e-300
    for t, q_end in ((np.nextafter(t0, np.inf), q0), (np.nextafter(t0 + T, -np.inf), qf)):
        r = traj.sample(t)
        assert abs(r.q[0] - q_end) / dq <= 1e-12
        assert abs(r.qd[0]) * T / dq <= 1e-12
        assert abs(r.qdd[0]) * T**2 / dq <= 1e-12
    mid = traj.sample(t0 + T / 2)
    assert mid.q[0] == pytest.approx((q0 + qf) / 2, abs=1e-12)
    assert mid.qd[0] == pytest.approx(1.875 * (qf - q0) / T, abs=1e-12)   # peak speed 15/8


def test_quintic_derivatives():
    traj = QuinticTrajectory([0.0, 1.0], [1.5, -1.0], 1.0, 3.0)
    for t in (1.3, 2.0, 2.7):
        dq, dqd = fd(traj, t)
        np.testing.assert_allclose(dq, traj.sample(t).qd, atol=1e-8)
        np.testing.assert_allclose(dqd, traj.sample(t).qdd, atol=1e-6)


def test_sinusoid_of_example_4_5():
    traj = Sinusoid([0.3], 0.26, 1.0)
    for t in (0.0, 0.25, 0.6):
        r = traj.sample(t)
        assert r.q[0] == pytest.approx(0.3 + 0.26 * np.sin(2 * np.pi * t), abs=1e-15)
        dq, dqd = fd(traj, t + 1e-3)
        np.testing.assert_allclose(dq, traj.sample(t + 1e-3).qd, atol=1e-7)
        np.testing.assert_allclose(dqd, traj.sample(t + 1e-3).qdd, atol=1e-5)
    assert traj.sample(-1.0).q[0] == pytest.approx(0.3)


@pytest.mark.parametrize("make, match", [
    (lambda: LinearInterpolation([0, 1, 1], [[0], [1], [2]]),
     r"times must increase strictly: times\[1\] = 1.0 s, times\[2\] = 1.0 s"),
    (lambda: CubicSplineTrajectory([0, 2, 1], [[0], [1], [2]]), r"times must increase strictly"),
    (lambda: LinearInterpolation([0], [[0]]), r"times: expected at least 2 times"),
    (lambda: LinearInterpolation([0, 1], [0, 1]), r"points: expected shape \(2, dim\)"),
    (lambda: CubicSplineTrajectory([0, 1], [[0], [1], [2]]), r"points: expected shape \(2, dim\)"),
    (lambda: LinearInterpolation([0, float("nan")], [[0], [1]]), r"times: .* non-finite"),
    (lambda: LinearInterpolation([0, 1], [[0], [float("inf")]]), r"points: holds a non-finite"),
    (lambda: QuinticTrajectory([0], [1], 1.0, 1.0), r"tf = 1.0 s must be later than t0 = 1.0 s"),
    (lambda: QuinticTrajectory([0], [1, 2], 0, 1), r"q0 has 1 coordinates, qf 2"),
    (lambda: QuinticTrajectory([0], [1], 0, "1"), r"tf: '1' is not a number of seconds"),
    (lambda: SetPoint([[1.0]]), r"q: expected a 1-D vector of coordinates, got shape \(1, 1\)"),
    (lambda: SetPoint([]), r"q: expected a 1-D vector"),
    (lambda: Sinusoid([0.0], 0.26, 0.0), r"period: 0.0 s; must be > 0"),
    (lambda: Sinusoid([0.0], float("nan"), 1.0), r"amplitude: holds a non-finite value"),
])
def test_bad_trajectories(make, match):
    with pytest.raises(TrajectoryError, match=match):
        make()
