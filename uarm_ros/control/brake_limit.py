"""The controller's bound on what it asks of the engaged brakes: the active joints' torques
of one cycle scaled down so that no locked joint's brake must hold more than ``share`` of
what it holds (``capacity``; the testbed's FB-22: 5.65 N m, section 4.8).

A motion keeps some passive joints locked (section 4.2). Their rows of (3.1), with their
accelerations zero, give the torque each brake supplies::

    qdd_F = M_FF^-1 (S tau_a - b_F)          the free joints F (active and unlocked)
    h_L   = M_LF qdd_F + b_L                 the locked joints L: the brakes' torque

affine in tau_a: h_L = K tau_a + c. A brake asked for more than it holds slips and the
"locked" joint moves uncontrolled. The guard (:mod:`uarm_ros.control.guard`) refuses
a motion whose prediction asks more than 80 % of it; this is the controller's own last
bound, every cycle, for what no prediction sees: a VSC chattering on the encoder's counts
with stiff gains, a disturbance, a model error. It scales tau_a towards zero, keeping its
direction, to the largest fraction s in [0, 1] with |K s tau_a + c| <= bound for every
locked joint, where bound = ``share`` * ``capacity``, or |c| where even zero torque needs
more: the scaled torque never asks a brake for more than zero torque would.

The cost is one small solve per cycle (n_F <= n); a motion without locked joints costs
nothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

HOLD_SHARE = 0.95
"""The share of a brake's torque the controller lets a cycle ask for. It is above the guard's
:data:`~uarm_ros.control.guard.BRAKE_SHARE` (0.8), so a motion that the guard accepted is
not limited where its prediction holds."""


@dataclass
class BrakeLimit:
    """Scales the active torques so every engaged brake holds (module docstring).

    ``capacity``: the torque one engaged brake holds (N m, > 0); ``share``: the fraction of
    it a cycle may ask for, in (0, 1]. ``count`` counts the cycles it limited; since the
    last :meth:`mark` (a goal's start), ``window_count`` counts them, ``worst`` is the largest
    hold asked for (N m, before limiting) and ``worst_joint`` its 1-based joint."""

    capacity: float
    share: float = HOLD_SHARE
    count: int = 0
    window_count: int = 0
    worst: float = 0.0
    worst_joint: int = 0
    _cache: dict[tuple[tuple[int, ...], tuple[int, ...], int],
                 tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = \
        field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.capacity) and self.capacity > 0):
            raise ValueError(f"brake capacity: {self.capacity!r} N m; must be a finite number > 0")
        if not (0.0 < self.share <= 1.0):
            raise ValueError(f"brake share: {self.share!r}; must be in (0, 1]")

    @property
    def bound(self) -> float:
        """The largest hold a cycle may ask of a brake (N m)."""
        return self.share * self.capacity

    def _sets(self, n: int, active: Sequence[int], locked: Sequence[int]
              ) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
        """(free joints, locked joints, the active joints' positions among the free)."""
        key = (tuple(active), tuple(locked), n)
        hit = self._cache.get(key)
        if hit is None:
            lk = set(locked)
            free = tuple(j for j in range(n) if j not in lk)
            a_in_f = tuple(free.index(int(j)) for j in active)
            hit = self._cache[key] = (free, tuple(sorted(lk)), a_in_f)
        return hit

    def _affine(self, M: Array, b: Array, tau_a: Array, active: Sequence[int],
                locked: Sequence[int]) -> tuple[list[float], list[float], tuple[int, ...]]:
        """(k, c, locked): the holds are k + c, k the part that scales with tau_a. Plain
        floats for the one or two free joints of a 3-link arm (a few microseconds), numpy
        beyond."""
        free, lk, a_in_f = self._sets(M.shape[0], active, locked)
        m = M.tolist()
        bl = b.tolist()
        rhs = [0.0] * len(free)                           # S tau_a
        for i, t in zip(a_in_f, tau_a.tolist(), strict=True):
            rhs[i] = t
        bf = [bl[j] for j in free]
        if len(free) == 1:
            (f,) = free
            inv = 1.0 / m[f][f]
            g, w = [rhs[0] * inv], [bf[0] * inv]
        elif len(free) == 2:
            f0, f1 = free
            a, b01, b10, d = m[f0][f0], m[f0][f1], m[f1][f0], m[f1][f1]
            det = a * d - b01 * b10
            g = [(d * rhs[0] - b01 * rhs[1]) / det, (a * rhs[1] - b10 * rhs[0]) / det]
            w = [(d * bf[0] - b01 * bf[1]) / det, (a * bf[1] - b10 * bf[0]) / det]
        else:
            A = M[np.ix_(free, free)]
            gw = np.linalg.solve(A, np.column_stack([rhs, bf]))
            g, w = gw[:, 0].tolist(), gw[:, 1].tolist()
        k, c = [], []
        for j in lk:
            row = m[j]
            k.append(sum(row[f] * gi for f, gi in zip(free, g, strict=True)))
            c.append(bl[j] - sum(row[f] * wi for f, wi in zip(free, w, strict=True)))
        return k, c, lk

    def holds(self, M: Array, b: Array, tau_a: Array, active: Sequence[int],
              locked: Sequence[int]) -> Array:
        """h_L: the torque each locked joint's brake supplies (N m, in ``sorted(locked)``
        order) when the active joints (0-based ``active``) apply ``tau_a``."""
        k, c, _ = self._affine(M, b, tau_a, active, locked)
        return np.add(k, c)

    def limit(self, M: Array, b: Array, tau_a: Array, active: Sequence[int],
              locked: Sequence[int]) -> tuple[Array, bool]:
        """(tau_a scaled, whether it was): M and b of the model at this cycle's state, the
        active joints (0-based) whose torques ``tau_a`` are, the locked passive joints
        (0-based). Without locked joints tau_a is returned as it is."""
        if not len(locked):
            return tau_a, False
        k, c, lk = self._affine(M, b, tau_a, active, locked)
        bound, s, over = self.share * self.capacity, 1.0, False
        for kj, cj, j in zip(k, c, lk, strict=True):
            h = abs(kj + cj)
            if h > self.worst:
                self.worst, self.worst_joint = h, j + 1
            bj = max(bound, abs(cj))              # never more than zero torque would ask
            if h > bj:
                over = True
                s = min(s, (bj - cj) / kj if kj > 0.0 else (-bj - cj) / kj)
        if not over:
            return tau_a, False
        self.count += 1
        self.window_count += 1
        return tau_a * max(0.0, s), True

    def mark(self) -> None:
        """Start a new window (a goal's): ``window_count``, ``worst`` and ``worst_joint``
        from zero."""
        self.window_count, self.worst, self.worst_joint = 0, 0.0, 0

    def describe(self) -> str:
        """What the window's limiting did, for a goal's verdict ('' when it did nothing)."""
        if not self.window_count:
            return ""
        return (f"the controller scaled its torques in {self.window_count} cycle(s) so that "
                f"the brakes would hold (joint {self.worst_joint}'s was asked up to "
                f"{self.worst:.2f} N m; it holds {self.capacity:.3g}, the controller asks at most "
                f"{self.share:.0%} of it)")

    def reset(self) -> None:
        """Forget the counts (a new run)."""
        self.count = 0
        self.mark()
