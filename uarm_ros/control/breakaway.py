"""Dry friction against the VSC's boundary layer: stall detection and the breakaway integral.

Why point-to-point motions stall on the testbed (issue 9). Inside its boundary layer
(|s| <= eps) the VSC of (4.38)-(4.41) is a linear law. A joint at rest has qd = 0, so
s = Gamma e and u = P Gamma e / eps; the torque feedback linearisation (4.7) makes of it is
Mbar u (+ bbar, which is 0 at rest). A dry friction F_c at the active joint absorbs every
torque below it, and the model the controller linearises has no friction. So the arm stops
wherever

    |Mbar| P Gamma |e| / eps <= F_c,   i.e.   |e| <= e_stall = F_c eps / (|Mbar| P Gamma).

For the UARM's P motion of joint 2 (Mbar = -0.050 kg m^2 at q2 = 30 deg), Table 4.11's gains
(Gamma 10 1/s, P 10 rad/s^2, eps 0.2 rad/s) and the "uarm" plant's motor friction (0.05 N m)
this is 0.115 deg, 1.3 encoder counts: the run of the issue stops with joint 2 measured at
29.883 deg, 0.117 deg short, and joint 1 commanded 0.0510 N m (0.001 N m over its friction:
it creeps away for ever while joint 2's bearing drag keeps joint 2 where it is). A motions
have |Mbar| = M_11 = 0.14-0.31 kg m^2: e_stall = 0.02-0.04 deg, under half a count, but
0.04-0.08 deg with twice the friction. The ideal plant has no friction and never stalls.

The remedy is the integral action a boundary layer lacks, applied where the layer leaves a
steady-state error and nowhere else (:class:`BreakawayVSC`): while a controlled coordinate is
*still* (measured speed below ``still_speed`` for ``still_time``, its reference at rest too),
farther than ``deadband`` from its reference, an integral of the layer's own push grows,

    I <- I + (dt / integral_time) P sat(s / eps)          (the push P sat(s/eps) of (4.38))

so the torque ramps up until the dry friction breaks away, whatever its size (twice the
preset's, or more, up to the bound |I| <= P: the VSC's own authority). I is held while the
joint moves (it is the friction's measure) and cleared when the joint comes within
``deadband`` of its reference, when the error changes sign (it went past) and at every switch
of motion (``reset``). With the VSC's gains unchanged the sliding mode is the text's: on the
ideal plant a controlled joint is never still outside the dead band (it approaches at
Gamma |e| >= Gamma deadband > ``still_speed``, which the object checks), so the object is
inert there and chapter 4's reproductions keep their numbers (tests/control/test_breakaway.py
runs them with and without it).

The dead band is the accuracy the integral enforces. With encoders it must be at least half
a count (0.044 deg at 4096 counts/rev): the measured error at the count nearest the goal is
up to half a count, and a smaller dead band would make the joint hunt between two counts.
The lock criterion of a passive joint must then be at least the dead band too.

:class:`StallDetector` is the one definition of "stalled" (the object's gate, and what a
driver reports: "joint 2 stalled 1.3 counts from its set-point for 2.0 s",
:func:`describe_stall`).

Units: SI and radians inside; the gains file gives ``still_speed_deg_s`` and
``deadband_deg`` (converted in :func:`breakaway_from_dict`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.errors import GainsError
from uarm_ros.control.laws import VariableStructureController
from uarm_ros.control.trajectories import Reference
from uarm_ros.units import deg_to_rad, rad_to_deg

Array = NDArray[np.float64]

HALF_COUNT = math.pi / 4096
"""rad: half a count of the UARM's 4096-count encoders (section 4.8.1), 0.0439 deg."""


@dataclass(frozen=True)
class Breakaway:
    """The breakaway integral's settings (module docstring); SI units, radians.

    ``integral_time`` (s): the integral adds the layer's push P sat(s/eps) once per this time
    while the joint is stalled. ``still_band`` (rad) and ``still_time`` (s): a coordinate whose
    reference is at rest and that stays within ``still_band`` of where it was for
    ``still_time`` is still (one count: a joint flickering between two counts is still).
    ``deadband`` (rad): no integral action this close to the reference."""

    integral_time: float = 0.2
    still_band: float = 2.0 * HALF_COUNT
    still_time: float = 0.25
    deadband: float = HALF_COUNT

    def __post_init__(self) -> None:
        for name in ("integral_time", "still_band", "still_time", "deadband"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise GainsError(f"breakaway.{name}: {v!r}; must be a finite number > 0")

    def shortest_still_time(self, gamma: float) -> float:
        """The least ``still_time`` (s) at which a VSC of this Gamma in sliding mode is never
        taken for still: outside the dead band its error decays as exp(-Gamma t) and spends
        less than ln(1 + still_band / deadband) / Gamma there within one band; twice that."""
        return 2.0 * math.log1p(self.still_band / self.deadband) / gamma

    def require_inert(self, gamma: float) -> None:
        """Raise unless :meth:`shortest_still_time` for this (smallest) Gamma <= still_time."""
        need = self.shortest_still_time(gamma)
        if self.still_time < need:
            raise GainsError(
                f"breakaway: still_time {self.still_time:g} s is shorter than "
                f"2 ln(1 + still_band/deadband) / Gamma = {need:.3g} s for Gamma = {gamma:g} "
                "1/s: a joint still converging in sliding mode would be taken for a stalled "
                "one; raise still_time, or the dead band, or narrow still_band_deg")


_BREAKAWAY_KEYS = ("integral_time", "still_band_deg", "still_time", "deadband_deg")


def breakaway_from_dict(raw: Any, where: str) -> Breakaway:
    """The gains file's ``breakaway`` mapping (degrees at the edge) as :class:`Breakaway`;
    missing keys take the defaults."""
    if not isinstance(raw, Mapping):
        raise GainsError(f"{where}: expected a mapping with keys {list(_BREAKAWAY_KEYS)}")
    unknown = sorted(set(raw) - set(_BREAKAWAY_KEYS))
    if unknown:
        raise GainsError(f"{where}: unknown key(s) {unknown}; allowed: {list(_BREAKAWAY_KEYS)}")
    kw: dict[str, float] = {}
    for key, value in raw.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise GainsError(f"{where}.{key}: {value!r} is not a number")
        if key.endswith("_deg"):
            kw[key.removesuffix("_deg")] = float(deg_to_rad(value))
        else:
            kw[key] = float(value)
    try:
        return Breakaway(**kw)
    except GainsError as exc:
        raise GainsError(f"{where}: {exc}") from None


def breakaway_to_dict(b: Breakaway) -> dict[str, float]:
    """The inverse of :func:`breakaway_from_dict` (the gains file's units)."""
    return {"integral_time": b.integral_time, "still_band_deg": float(rad_to_deg(b.still_band)),
            "still_time": b.still_time, "deadband_deg": float(rad_to_deg(b.deadband))}


@dataclass(frozen=True)
class Stall:
    """A coordinate that stalled: ``index`` in the motion's controlled order, ``error``
    reference - measured (rad) and ``duration`` (s) it has been still."""

    index: int
    error: float
    duration: float


class StallDetector:
    """Which coordinates are still, and stalled, cycle by cycle (plain Python on the few
    coordinates: cheap every cycle).

    ``update(t, q, e, qd_ref)`` takes the measured positions, the errors reference - measured
    (rad) and the reference speeds (rad/s) of the n coordinates. A coordinate is still since
    the cycle it last moved more than ``still_band`` from where it then was, provided it
    stayed farther than ``deadband`` from a reference at rest (speed below still_band /
    still_time) meanwhile; stalled when it has been still for ``still_time``."""

    def __init__(self, n: int, settings: Breakaway) -> None:
        self.n = n
        self.settings = settings
        self._ref_rest = settings.still_band / settings.still_time
        self._band = settings.still_band * (1.0 + 1e-9)   # inclusive: one count is within one count
        self._anchor: list[float] = [0.0] * n
        self._since: list[float | None] = [None] * n    # t it has been still from
        self._error = [0.0] * n
        self._t = -math.inf

    def reset(self) -> None:
        self._since = [None] * self.n
        self._t = -math.inf

    def update(self, t: float, q: list[float], e: list[float], qd_ref: list[float]) -> None:
        b = self.settings
        band, dead, rest = self._band, b.deadband, self._ref_rest
        since, anchor = self._since, self._anchor
        for i in range(self.n):
            if abs(e[i]) <= dead or abs(qd_ref[i]) >= rest:
                since[i] = None
            elif since[i] is None or abs(q[i] - anchor[i]) > band:
                since[i] = t
                anchor[i] = q[i]
        self._error = e
        self._t = t

    def stalled(self, i: int) -> bool:
        s = self._since[i]
        return s is not None and self._t - s >= self.settings.still_time

    def stalls(self) -> list[Stall]:
        """The coordinates stalled after the last :meth:`update`."""
        T = self.settings.still_time
        return [Stall(i, self._error[i], self._t - s) for i, s in enumerate(self._since)
                if s is not None and self._t - s >= T]


class BreakawayVSC(VariableStructureController):
    """The VSC of (4.38)-(4.41) plus the breakaway integral of the module docstring.

    Same gains as the VSC and a :class:`Breakaway`; ``integral`` (n,) rad/s^2 is the term
    added to u, ``detector`` the stall state (:meth:`stalls`). Refuses settings under which
    its sliding mode could be taken for a stall (:meth:`Breakaway.require_inert`)."""

    def __init__(self, gamma: float | ArrayLike, p: float | ArrayLike, eps: float | ArrayLike,
                 n: int = 1, breakaway: Breakaway | None = None) -> None:
        super().__init__(gamma, p, eps, n)
        self.breakaway = b = breakaway if breakaway is not None else Breakaway()
        b.require_inert(float(np.min(self.gamma)))
        self.detector = StallDetector(n, b)
        self._rate = (self.p / b.integral_time).tolist()
        self._gamma_l = self.gamma.tolist()
        self._inv_eps_l = self._inv_eps.tolist()
        self._bound = self.p.tolist()
        self._integral = [0.0] * n
        self.integral = np.zeros(n)
        self._t: float | None = None

    def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array:
        u = super().update(t, q_c, qd_c, ref)
        e = (ref.q - q_c).tolist()
        det = self.detector
        det.update(t, q_c.tolist(), e, ref.qd.tolist())
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        acc = self._integral
        changed = False
        band = self.breakaway.deadband
        for i in range(self.n):
            a = acc[i]
            ei = e[i]
            if a != 0.0 and (abs(ei) <= band or a * ei < 0.0):
                acc[i] = 0.0                      # arrived, or went past: the push is spent
                changed = True
            elif dt > 0.0 and det.stalled(i):
                # the layer's push on a joint at rest, P sat(Gamma e / eps): the measured
                # speed of a still joint is only the encoder's noise, so it is left out
                x = self._gamma_l[i] * ei * self._inv_eps_l[i]
                push = 1.0 if x > 1.0 else -1.0 if x < -1.0 else x
                bound = self._bound[i]
                acc[i] = min(bound, max(-bound, a + dt * self._rate[i] * push))
                changed = True
        if changed:
            self.integral = np.array(acc)
        if not any(acc):
            return u
        return u + self.integral

    def stalls(self) -> list[Stall]:
        """The coordinates stalled now (after the last :meth:`update`)."""
        return self.detector.stalls()

    def reset(self) -> None:
        super().reset()
        self.detector.reset()
        self._integral = [0.0] * self.n
        self.integral = np.zeros(self.n)
        self._t = None

    def __repr__(self) -> str:
        return (f"BreakawayVSC(gamma={self.gamma.tolist()}, p={self.p.tolist()}, "
                f"eps={self.eps.tolist()}, breakaway={self.breakaway})")


def describe_stall(joint: int, error: float, duration: float,
                   resolution: float | None = None) -> str:
    """"joint 2 stalled 1.3 counts from its set-point for 2.0 s" (``joint`` 1-based, ``error``
    rad, reference - measured, ``duration`` s; in counts when an encoder ``resolution`` (rad
    per count) is given, else in degrees)."""
    if resolution is not None and resolution > 0:
        counts = abs(error) / resolution
        size = f"{counts:.0f} count{'s' if round(counts) != 1 else ''}" \
            if abs(counts - round(counts)) < 0.05 else f"{counts:.1f} counts"
    else:
        size = f"{math.degrees(abs(error)):.3f} deg"
    return f"joint {joint} stalled {size} from its set-point for {duration:.1f} s"
