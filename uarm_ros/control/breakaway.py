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
steady-state error and nowhere else (:class:`BreakawayVSC`). Each ``window`` (0.25 s) a
controlled coordinate farther than ``deadband`` from a reference at rest is judged: *still*
when it stayed within ``still_band`` (one count) of where the window began, *lagging* when it
is still, or when it stayed in the layer and its error shrank by less than half of what the
sliding surface s = 0 gives in a window (1 - exp(-Gamma window)): friction also slows a last
approach that never quite stops. While it lags, an integral of the layer's push on a joint at
rest grows,

    I <- I + (dt / integral_time) P sat(Gamma e / eps)       (the push P sat(s/eps) of (4.38)
                                                               with qd = 0: the speed of a
                                                               stalled joint is encoder noise)

so the torque ramps up until the dry friction breaks away, whatever its size (twice the
preset's, or more, up to the bound |I| <= P: the VSC's own authority). I is held while the
joint moves (it is the friction's measure) and cleared when the joint comes within
``deadband`` of its reference, when the error changes sign (it went past) and at every switch
of motion (``reset``). With the VSC's gains unchanged the sliding mode is the text's: on the
ideal plant a coordinate in sliding mode is never taken for still (its error decays as
exp(-Gamma t), so a window spent outside the dead band within one band is shorter than
ln(1 + still_band / deadband) / Gamma; the object refuses a window shorter than twice that)
nor for lagging (it makes all the progress the surface gives), so the object is inert there
and chapter 4's reproductions keep their numbers (tests/control/test_breakaway.py runs them
with and without it, and checks the claim on the exact double integrator).

The dead band is the accuracy the integral enforces. With encoders it must be at least half
a count (0.044 deg at 4096 counts/rev): the measured error at the count nearest the goal is
up to half a count, and a smaller dead band would make the joint hunt between two counts.
The lock criterion of a passive joint must then be at least the dead band too.

:class:`StallDetector` is the one definition of "stalled" (the object's gate, and what a
driver reports: "joint 2 stalled 1.3 counts from its set-point for 2.0 s",
:func:`describe_stall`).

Units: SI and radians inside; the gains file gives ``still_band_deg`` and ``deadband_deg``
(converted in :func:`breakaway_from_dict`).
"""

from __future__ import annotations

import dataclasses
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


MIN_PROGRESS = 0.5
"""A coordinate in sliding mode lags when, over one window, its error shrank by less than this
fraction of what the sliding surface s = 0 makes it shrink (1 - exp(-Gamma window))."""


@dataclass(frozen=True)
class Breakaway:
    """The breakaway integral's settings (module docstring); SI units, radians.

    ``integral_time`` (s): while a coordinate is stalled, the integral adds the layer's push
    on a joint at rest, P sat(Gamma e / eps), once per this time. ``window`` (s): stillness and
    progress are judged over windows of this length. ``still_band`` (rad): a coordinate that
    stays within this of where the window began is still (one count: a joint flickering between
    two counts is still). ``deadband`` (rad): no integral action this close to the reference."""

    integral_time: float = 0.2
    window: float = 0.25
    still_band: float = 2.0 * HALF_COUNT
    deadband: float = HALF_COUNT

    def __post_init__(self) -> None:
        for name in ("integral_time", "window", "still_band", "deadband"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise GainsError(f"breakaway.{name}: {v!r}; must be a finite number > 0")

    def shortest_window(self, gamma: float) -> float:
        """The shortest ``window`` (s) in which a VSC of this Gamma in sliding mode is never
        taken for still: its error decays as exp(-Gamma t), so a window spent wholly outside the
        dead band and within ``still_band`` lasts less than ln(1 + still_band / deadband) /
        Gamma; twice that."""
        return 2.0 * math.log1p(self.still_band / self.deadband) / gamma

    def within(self, lock_tol: float) -> Breakaway:
        """These settings with the dead band no wider than the lock tolerance ``lock_tol``
        (rad): the integral must act until the joint is within the tolerance it is judged
        by (a 0.02 deg criterion on the exact state, where the file's half-count dead band
        would leave a joint stalled between the two). ``still_band`` shrinks by the same
        ratio, so that :meth:`shortest_window` (and the object's inertness) is unchanged.
        Unchanged when ``lock_tol`` is at least the dead band (the encoders' half count)."""
        if not (math.isfinite(lock_tol) and lock_tol > 0) or lock_tol >= self.deadband:
            return self
        ratio = lock_tol / self.deadband
        return dataclasses.replace(self, deadband=lock_tol, still_band=self.still_band * ratio)

    def require_inert(self, gamma: float) -> None:
        """Raise unless ``window`` >= :meth:`shortest_window` for this (smallest) Gamma."""
        need = self.shortest_window(gamma)
        if self.window < need:
            raise GainsError(
                f"breakaway: window {self.window:g} s is shorter than 2 ln(1 + still_band/"
                f"deadband) / Gamma = {need:.3g} s for Gamma = {gamma:g} 1/s: a joint still "
                "converging in sliding mode would be taken for a stalled one; lengthen the "
                "window, widen the dead band or narrow still_band_deg")


_BREAKAWAY_KEYS = ("integral_time", "window", "still_band_deg", "deadband_deg")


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
    return {"integral_time": b.integral_time, "window": b.window,
            "still_band_deg": float(rad_to_deg(b.still_band)),
            "deadband_deg": float(rad_to_deg(b.deadband))}


@dataclass(frozen=True)
class Stall:
    """A coordinate that stalled: ``index`` in the motion's controlled order, ``error``
    reference - measured (rad) and ``duration`` (s) it has been still."""

    index: int
    error: float
    duration: float


class StallDetector:
    """Which coordinates are still, or lag behind their sliding mode, window by window.

    ``update(t, q, e, qd_ref, in_layer)`` takes the measured positions, the errors reference -
    measured (rad), the reference speeds (rad/s) and, optionally, whether each coordinate's
    sliding variable is inside its boundary layer. A coordinate is watched while it is
    farther than ``deadband`` from a reference at rest (speed below still_band / window);
    each ``window`` s it is judged afresh from where the window began:

    - *still* when it stayed within ``still_band`` of that position (:meth:`stalls`, with the
      time since it first was);
    - *lagging* when it is still, or when it stayed in the boundary layer and its error shrank
      by less than :data:`MIN_PROGRESS` of the sliding mode's 1 - exp(-Gamma window) (needs
      ``gamma`` and ``in_layer``): the breakaway integral acts during the next window.

    Plain Python on the few coordinates (cheap every cycle)."""

    def __init__(self, n: int, settings: Breakaway, gamma: ArrayLike | None = None) -> None:
        self.n = n
        self.settings = settings
        self._ref_rest = settings.still_band / settings.window
        self._band = settings.still_band * (1.0 + 1e-9)   # inclusive: one count is within one
        self._expect = None if gamma is None else [
            MIN_PROGRESS * -math.expm1(-g * settings.window)
            for g in np.broadcast_to(np.asarray(gamma, dtype=float), (n,)).tolist()]
        self.reset()

    def reset(self) -> None:
        n = self.n
        self._t0: list[float | None] = [None] * n   # start of the current window
        self._q0 = [0.0] * n
        self._e0 = [0.0] * n
        self._moved = [False] * n
        self._layer = [True] * n
        self._still_since: list[float | None] = [None] * n
        self.lagging = [False] * n
        self._error = [0.0] * n
        self._t = -math.inf

    def update(self, t: float, q: list[float], e: list[float], qd_ref: list[float],
               in_layer: list[bool] | None = None) -> None:
        dead, rest, band, W = self.settings.deadband, self._ref_rest, self._band, \
            self.settings.window
        for i in range(self.n):
            ei = abs(e[i])
            t0 = self._t0[i]
            if ei <= dead or abs(qd_ref[i]) >= rest:
                if t0 is not None:
                    self._t0[i] = self._still_since[i] = None
                    self.lagging[i] = False
                continue
            if t0 is None:
                self._start(i, t, q[i], ei)
                continue
            if not self._moved[i] and abs(q[i] - self._q0[i]) > band:
                self._moved[i] = True
            if in_layer is not None and not in_layer[i]:
                self._layer[i] = False
            if t - t0 >= W:
                still = not self._moved[i]
                lag = still
                if not lag and self._expect is not None and self._layer[i]:
                    lag = self._e0[i] - ei < self._expect[i] * self._e0[i]
                self.lagging[i] = lag
                if still:
                    if self._still_since[i] is None:
                        self._still_since[i] = t0
                else:
                    self._still_since[i] = None
                self._start(i, t, q[i], ei)
        self._error = e
        self._t = t

    def _start(self, i: int, t: float, q: float, e: float) -> None:
        self._t0[i] = t
        self._q0[i] = q
        self._e0[i] = e
        self._moved[i] = False
        self._layer[i] = True

    def stalls(self) -> list[Stall]:
        """The coordinates found still (at the last window's end) and how long since."""
        return [Stall(i, self._error[i], self._t - s) for i, s in enumerate(self._still_since)
                if s is not None]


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
        self.detector = StallDetector(n, b, self.gamma)
        self._rate = (self.p / b.integral_time).tolist()
        self._bound = self.p.tolist()
        self._gamma_l = self.gamma.tolist()
        self._eps_l = self.eps.tolist()
        self._integral = [0.0] * n
        self.integral = np.zeros(n)
        self._t: float | None = None

    def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array:
        u = super().update(t, q_c, qd_c, ref)
        assert self.surface is not None
        e = (ref.q - q_c).tolist()
        eps = self._eps_l
        in_layer = [abs(x) <= eps[i] for i, x in enumerate(self.surface.tolist())]
        det = self.detector
        det.update(t, q_c.tolist(), e, ref.qd.tolist(), in_layer)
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
            elif dt > 0.0 and det.lagging[i]:
                # the layer's push on a joint at rest, P sat(Gamma e / eps): the measured
                # speed of a stalled joint is mostly the encoder's noise, so it is left out
                x = self._gamma_l[i] * ei / eps[i]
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
        """The coordinates found still at the last window's end."""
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
