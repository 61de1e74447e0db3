"""Control objects chosen at run time (section 4.8.2): the outer-loop laws that give the
auxiliary input u of (4.7), and the torque limiter applied to tau_a.

A :class:`ControlLaw` maps the controlled coordinates' state and reference to u, an
acceleration (rad/s^2 for joints, m/s^2 for Cartesian coordinates). Its state (the
PID's integrator) is its own: one object per controller, ``reset()`` at every switch.

- :class:`VariableStructureController`, (4.37)-(4.41) as read in docs/errata.md (#eq-4-38, #eq-4-41)::

      s = Gamma (q_d - q) + (qd_d - qd)                       (4.39)
      u = qdd_d + Gamma (qd_d - qd) + P sat(s / eps)          (4.38), (4.41)

  with sat(x) = sign(x) for |x| > 1, x otherwise, i.e. the boundary layer |s| <= eps.
  Units: s and eps in rad/s (the tables' "rd s^-1"), Gamma in 1/s; P sat is an
  acceleration, so P is in rad/s^2 (the tables print "s^-1" for it). With the exact
  model qdd_c = u and then sdot = -P sat(s/eps): s_i sdot_i = -P_i |s_i| < 0 outside
  the layer (4.40) and -P_i s_i^2 / eps_i inside it.
- :class:`PIDController`, the Arai-Tachi baseline (4.9)::

      u = qdd_d + Kd (qd_d - qd) + Kp (q_d - q) + Ki integral(q_d - q) dt

  the integral by the rectangle rule over the times passed to ``update``.
- :class:`TorqueLimiter`: |tau_a,i| <= limit_i, applied after (4.7) whatever the law;
  it reports every cycle it limits (and can raise instead of limiting).

What follows the law is a :class:`TorqueStage` (the limiter, or the controller's chain of
:class:`ChainElement` objects, :class:`uarm_ros.control.library.Chain`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.errors import ControlError, TorqueLimitError
from uarm_ros.control.trajectories import Reference

Array = NDArray[np.float64]


@runtime_checkable
class ControlLaw(Protocol):
    """The outer loop: ``update(t, q_c, qd_c, ref) -> u`` (n values), ``reset()``."""

    n: int
    surface: Array | None   # the last sliding variable s (4.39), None for laws without one

    def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array: ...

    def reset(self) -> None: ...


@runtime_checkable
class ChainElement(Protocol):
    """A limiter or filter after the law: ``update(t, tau_a) -> tau_a`` (n_a torques, N m;
    return a new array, never modify the one given), ``reset()`` (at every switch)."""

    def update(self, t: float, tau_a: Array) -> Array: ...

    def reset(self) -> None: ...


class TorqueStage(Protocol):
    """What a joint or Cartesian controller applies after (4.7): ``limit(tau_a, joints, t)
    -> (tau_a, the 1-based joints limited)``; ``check(n_a)`` raises unless it fits n_a
    active joints; ``count`` the cycles it limited."""

    count: int

    def check(self, n_a: int) -> None: ...

    def limit(self, tau_a: Array, joints: Sequence[int], t: float = ...
              ) -> tuple[Array, tuple[int, ...]]: ...

    def reset(self) -> None: ...


def _gains(value: float | Sequence[float] | ArrayLike, n: int, name: str,
           positive: bool = True) -> Array:
    g = np.asarray(value, dtype=float)
    if g.ndim == 0:
        g = np.full(n, float(g))
    if g.shape != (n,):
        raise ValueError(f"{name}: expected one value or {n} (one per controlled coordinate), "
                         f"got {g.size}")
    ok = g > 0 if positive else g >= 0
    if not (np.all(np.isfinite(g)) and np.all(ok)):
        raise ValueError(f"{name}: {g.tolist()}; every value must be {'> 0' if positive else '>= 0'}")
    g.setflags(write=False)
    return g


def sat(x: Array) -> Array:
    """The saturation of (4.41) applied to x = s/eps: sign(x) where |x| > 1, else x."""
    return np.minimum(np.maximum(x, -1.0), 1.0)


class VariableStructureController:
    """The VSC of (4.38)-(4.41) with its boundary layer; gains per coordinate (scalars broadcast)."""

    def __init__(self, gamma: float | ArrayLike, p: float | ArrayLike, eps: float | ArrayLike,
                 n: int = 1) -> None:
        if n < 1:
            raise ValueError(f"n: {n}; a law controls at least one coordinate")
        self.n = n
        self.gamma = _gains(gamma, n, "gamma")
        self.p = _gains(p, n, "p")
        self.eps = _gains(eps, n, "eps")
        self._inv_eps = 1.0 / self.eps
        self.surface: Array | None = None

    def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array:
        ed = ref.qd - qd_c
        s = self.gamma * (ref.q - q_c) + ed                   # (4.39)
        self.surface = s
        return ref.qdd + self.gamma * ed + self.p * sat(s * self._inv_eps)   # (4.38)

    def reset(self) -> None:
        self.surface = None

    def __repr__(self) -> str:
        return (f"VariableStructureController(gamma={self.gamma.tolist()}, p={self.p.tolist()}, "
                f"eps={self.eps.tolist()})")


class PIDController:
    """The PID-like outer loop of (4.9) with its integrator; ``reset()`` empties it."""

    def __init__(self, kp: float | ArrayLike, kd: float | ArrayLike, ki: float | ArrayLike = 0.0,
                 n: int = 1) -> None:
        if n < 1:
            raise ValueError(f"n: {n}; a law controls at least one coordinate")
        self.n = n
        self.kp = _gains(kp, n, "kp", positive=False)
        self.kd = _gains(kd, n, "kd", positive=False)
        self.ki = _gains(ki, n, "ki", positive=False)
        self.surface: Array | None = None
        self.integral = np.zeros(n)
        self._t: float | None = None

    def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array:
        e = ref.q - q_c
        if self._t is not None:
            dt = t - self._t
            if dt < 0:
                raise ControlError(f"PID: time went back from {self._t} s to {t} s; reset() the "
                                   "controller before reusing it")
            self.integral = self.integral + e * dt
        self._t = t
        return ref.qdd + self.kd * (ref.qd - qd_c) + self.kp * e + self.ki * self.integral

    def reset(self) -> None:
        self.integral = np.zeros(self.n)
        self._t = None

    def __repr__(self) -> str:
        return (f"PIDController(kp={self.kp.tolist()}, kd={self.kd.tolist()}, "
                f"ki={self.ki.tolist()})")


class TorqueLimiter:
    """Limits |tau_a,i| to ``limits[i]`` (N m, per active joint, or one for all).

    ``mode="clip"`` clips and reports: :meth:`apply` returns the mask of the joints it
    limited, and ``count`` counts the cycles in which it limited. ``mode="raise"``
    raises :class:`TorqueLimitError` instead of limiting. It never limits silently.
    """

    def __init__(self, limits: float | ArrayLike, mode: Literal["clip", "raise"] = "clip") -> None:
        lim = np.asarray(limits, dtype=float)
        if lim.ndim > 1 or lim.size == 0:
            raise ValueError("limits: expected one torque (N m) or one per active joint")
        if not (np.all(np.isfinite(lim)) and np.all(lim > 0)):
            raise ValueError(f"limits: {np.atleast_1d(lim).tolist()} N m; every limit must be > 0")
        if mode not in ("clip", "raise"):
            raise ValueError(f"mode: {mode!r}; allowed: 'clip' or 'raise'")
        self.limits = lim
        self.mode = mode
        self.count = 0

    def check(self, n_a: int) -> None:
        """Raise unless the limits fit n_a active joints."""
        if self.limits.ndim == 1 and self.limits.size != n_a:
            raise ValueError(f"limits: {self.limits.size} given for {n_a} active joints; "
                             "give one per active joint or one for all")

    def apply(self, tau_a: Array, joints: Sequence[int] | None = None
              ) -> tuple[Array, NDArray[np.bool_] | None]:
        """(limited tau_a, boolean mask of the limited joints or None); ``joints`` (1-based)
        name them in messages."""
        over = np.abs(tau_a) > self.limits
        if not over.any():
            return tau_a, None
        if self.mode == "raise":
            names = joints if joints is not None else range(1, tau_a.size + 1)
            lim = np.broadcast_to(self.limits, tau_a.shape)
            bad = [f"joint {j}: {tau_a[i]:.4g} N m (limit {lim[i]:.4g})"
                   for i, j in enumerate(names) if over[i]]
            raise TorqueLimitError("torque above its limit at " + ", ".join(bad))
        self.count += 1
        return np.clip(tau_a, -self.limits, self.limits), over

    def limit(self, tau_a: Array, joints: Sequence[int], t: float = math.nan
              ) -> tuple[Array, tuple[int, ...]]:
        """(limited tau_a, the 1-based ``joints`` it limited): :meth:`apply` for controllers
        (``t`` unused: a limiter has no state in time)."""
        applied, mask = self.apply(tau_a, joints)
        if mask is None:
            return applied, ()
        return applied, tuple(j for j, m in zip(joints, mask, strict=True) if m)

    def reset(self) -> None:
        self.count = 0

    def __repr__(self) -> str:
        return f"TorqueLimiter(limits={np.atleast_1d(self.limits).tolist()}, mode={self.mode!r})"

