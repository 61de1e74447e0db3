"""Trajectories of the controlled coordinates: ``sample(t) -> Reference(q, qd, qdd)``.

The testbed's trajectory-generator objects (section 4.8.2): a set-point, a linear
interpolator and a cubic spline follower; plus the fifth-order polynomial of
chapter 5 and a sinusoid (Example 4.5). Each holds its coordinates' desired
values for any t: before its start and after its end it holds its first and
last point with zero velocity and acceleration. Coordinates are whatever the
controller controls (joint angles in rad, or Cartesian positions in m); times
in seconds. ``sample`` returns arrays of shape ``(dim,)`` always, which the
caller must not modify (some are shared between calls).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline as _ScipyCubicSpline

from uarm_ros.control.errors import TrajectoryError

Array = NDArray[np.float64]


class Reference(NamedTuple):
    """Desired position, velocity and acceleration of the controlled coordinates (q_c^d)."""

    q: Array
    qd: Array
    qdd: Array


@runtime_checkable
class Trajectory(Protocol):
    """What a controller samples every cycle."""

    dim: int
    t_start: float
    t_end: float

    def sample(self, t: float) -> Reference: ...


def _frozen(x: Array) -> Array:
    x.setflags(write=False)
    return x


def _vector(x: ArrayLike, name: str) -> Array:
    v = np.array(x, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise TrajectoryError(f"{name}: expected a 1-D vector of coordinates, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise TrajectoryError(f"{name}: {v.tolist()} holds a non-finite value")
    return v


def _time(t: float, name: str) -> float:
    if isinstance(t, bool) or not isinstance(t, int | float | np.floating | np.integer):
        raise TrajectoryError(f"{name}: {t!r} is not a number of seconds")
    if not math.isfinite(float(t)):
        raise TrajectoryError(f"{name}: {t} is not finite")
    return float(t)


def _knots(times: ArrayLike, points: ArrayLike) -> tuple[Array, Array]:
    t = np.array(times, dtype=float)
    p = np.array(points, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise TrajectoryError(f"times: expected at least 2 times in a 1-D list, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise TrajectoryError(f"times: {t.tolist()} holds a non-finite value")
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise TrajectoryError(
            f"times must increase strictly: times[{k}] = {t[k]} s, times[{k + 1}] = {t[k + 1]} s"
        )
    if p.ndim != 2 or p.shape[0] != t.size or p.shape[1] == 0:
        raise TrajectoryError(
            f"points: expected shape ({t.size}, dim), one row of coordinates per time, "
            f"got shape {p.shape}"
        )
    if not np.all(np.isfinite(p)):
        raise TrajectoryError("points: holds a non-finite value")
    return t, p


class SetPoint:
    """A constant q^d with zero velocity and acceleration (the set-point generator)."""

    def __init__(self, q: ArrayLike, t_start: float = 0.0) -> None:
        self.q = _frozen(_vector(q, "q"))
        self.dim = self.q.size
        self.t_start = self.t_end = _time(t_start, "t_start")
        self._ref = Reference(self.q, _frozen(np.zeros(self.dim)), _frozen(np.zeros(self.dim)))

    def sample(self, t: float) -> Reference:
        return self._ref


class LinearInterpolation:
    """Straight segments between via points (the linear interpolator): qdd = 0, and qd is
    each segment's slope (right-continuous at the knots); held after the last time."""

    def __init__(self, times: ArrayLike, points: ArrayLike) -> None:
        t, p = _knots(times, points)
        self.times = _frozen(t)
        self.points = _frozen(p)
        self.dim = p.shape[1]
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self._t = t.tolist()
        self._slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
        zero = _frozen(np.zeros(self.dim))
        self._first = Reference(self.points[0], zero, zero)
        self._last = Reference(self.points[-1], zero, zero)
        self._zero = zero

    def sample(self, t: float) -> Reference:
        if t < self.t_start:
            return self._first
        if t >= self.t_end:
            return self._last
        i = bisect_right(self._t, t) - 1
        slope = self._slopes[i]
        return Reference(self.points[i] + slope * (t - self._t[i]), slope, self._zero)


class CubicSplineTrajectory:
    """A cubic spline through via points with zero velocity at both ends (the cubic spline
    follower; scipy's ``CubicSpline(bc_type="clamped")``), evaluated by Horner per cycle."""

    def __init__(self, times: ArrayLike, points: ArrayLike) -> None:
        t, p = _knots(times, points)
        spline = _ScipyCubicSpline(t, p, axis=0, bc_type="clamped")
        self.times = _frozen(t)
        self.points = _frozen(p)
        self.dim = p.shape[1]
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self._t = t.tolist()
        self._c = spline.c      # (4, N - 1, dim): c[0] dt^3 + c[1] dt^2 + c[2] dt + c[3]
        zero = _frozen(np.zeros(self.dim))
        self._first = Reference(self.points[0], zero, zero)
        self._last = Reference(self.points[-1], zero, zero)

    def sample(self, t: float) -> Reference:
        if t < self.t_start:
            return self._first
        if t >= self.t_end:
            return self._last
        i = bisect_right(self._t, t) - 1
        h = t - self._t[i]
        c0, c1, c2, c3 = self._c[:, i]
        return Reference(((c0 * h + c1) * h + c2) * h + c3,
                         (3.0 * c0 * h + 2.0 * c1) * h + c2,
                         6.0 * c0 * h + 2.0 * c1)

    def extremes(self) -> tuple[Array, Array]:
        """The least and greatest value of every coordinate over [t_start, t_end]: a spline
        overshoots its via points between them, and this is how far (the knots and the
        zeros of each segment's derivative, exact to rounding)."""
        lo = self.points.min(axis=0).copy()
        hi = self.points.max(axis=0).copy()
        dt = np.diff(self.times)
        for i in range(dt.size):
            for d in range(self.dim):
                c0, c1, c2, c3 = self._c[:, i, d]
                for h in np.roots([3.0 * c0, 2.0 * c1, c2]):   # q'(h) = 0
                    if abs(h.imag) > 1e-12 or not 0.0 < h.real < dt[i]:
                        continue
                    x = h.real
                    value = ((c0 * x + c1) * x + c2) * x + c3
                    lo[d], hi[d] = min(lo[d], value), max(hi[d], value)
        return lo, hi


def quintic_profile(s: ArrayLike) -> tuple[Array, Array, Array]:
    """The rest-to-rest fifth-order profile p(s) = 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] and
    its first two derivatives with respect to s (scalars or arrays): zero velocity and
    acceleration at both ends, as chapter 5's motions use."""
    t = np.asarray(s, dtype=float)
    p = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    dp = t * t * (30.0 + t * (-60.0 + 30.0 * t))
    ddp = t * (60.0 + t * (-180.0 + 120.0 * t))
    return p, dp, ddp


class QuinticTrajectory:
    """The fifth-order polynomial from q0 at t0 to qf at tf with zero velocity and
    acceleration at both ends: q = q0 + (qf - q0)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t0)/T."""

    def __init__(self, q0: ArrayLike, qf: ArrayLike, t0: float, tf: float) -> None:
        a = _vector(q0, "q0")
        b = _vector(qf, "qf")
        if a.shape != b.shape:
            raise TrajectoryError(f"q0 has {a.size} coordinates, qf {b.size}; give the same number")
        t0_, tf_ = _time(t0, "t0"), _time(tf, "tf")
        if not tf_ > t0_:
            raise TrajectoryError(f"tf = {tf_} s must be later than t0 = {t0_} s")
        self.q0, self.qf = _frozen(a), _frozen(b)
        self.dim = a.size
        self.t_start, self.t_end = t0_, tf_
        self._T = tf_ - t0_
        self._dq = b - a
        zero = _frozen(np.zeros(self.dim))
        self._first = Reference(self.q0, zero, zero)
        self._last = Reference(self.qf, zero, zero)

    def sample(self, t: float) -> Reference:
        if t <= self.t_start:
            return self._first
        if t >= self.t_end:
            return self._last
        T = self._T
        p, dp, ddp = quintic_profile((t - self.t_start) / T)
        dq = self._dq
        return Reference(self.q0 + dq * p, dq * (dp / T), dq * (ddp / (T * T)))


class Sinusoid:
    """q = center + amplitude sin(2 pi (t - t_start) / period + phase), for t >= t_start
    (Example 4.5: amplitude 0.26 m, period 1 s); before t_start it holds its value there."""

    def __init__(self, center: ArrayLike, amplitude: ArrayLike, period: float,
                 phase: float = 0.0, t_start: float = 0.0) -> None:
        c = _vector(center, "center")
        a = np.broadcast_to(np.asarray(amplitude, dtype=float), c.shape).copy()
        if not np.all(np.isfinite(a)):
            raise TrajectoryError("amplitude: holds a non-finite value")
        T = _time(period, "period")
        if not T > 0:
            raise TrajectoryError(f"period: {T} s; must be > 0")
        self.center, self.amplitude = _frozen(c), _frozen(a)
        self.period, self.phase = T, _time(phase, "phase")
        self.dim = c.size
        self.t_start = _time(t_start, "t_start")
        self.t_end = math.inf
        self._w = 2.0 * math.pi / T

    def sample(self, t: float) -> Reference:
        w = self._w
        if t < self.t_start:
            x = self.center + self.amplitude * math.sin(self.phase)
            zero = np.zeros(self.dim)
            return Reference(x, zero, zero)
        arg = w * (t - self.t_start) + self.phase
        s, c = math.sin(arg), math.cos(arg)
        a = self.amplitude
        return Reference(self.center + a * s, a * (w * c), a * (-w * w * s))
