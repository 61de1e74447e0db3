"""The one slip monitor: braked joints that move.

A passive joint's brake, once commanded on, holds from the joint's measured angle at the
cycle it was engaged. A joint that moves more than ``threshold`` from there (measured), or
that the plant flags (the simulated plant's ``PlantState.slipped``), has slipped: one SLIP
event per engagement. The runner (:class:`~uarm_ros.control.goals.GoalRunner`) drives it
from the brake commands of whatever goal runs, so every goal is watched the same way; a new
goal's engaged brakes hold from where it finds the joints (:meth:`SlipMonitor.restart`).

Joints 0-based inside, 1-based in events. Radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.goals.events import EventKind, GoalEvent

DEFAULT_SLIP_THRESHOLD = 0.003
"""rad: about two encoder counts (4096/rev), the plant's own slip threshold."""


class SlipMonitor:
    """Slips of the ``passive`` joints (0-based, in the order of the brake flags)."""

    def __init__(self, passive: Sequence[int], threshold: float = DEFAULT_SLIP_THRESHOLD) -> None:
        if not (math.isfinite(threshold) and threshold > 0):
            raise ValueError(f"slip threshold: {threshold!r} rad; must be a finite number > 0")
        self.passive = tuple(int(j) for j in passive)
        self.threshold = float(threshold)
        n = len(self.passive)
        self._armed = [False] * n         # engaged and not yet slipped
        self._engaged = [False] * n
        self._q_lock = [0.0] * n
        self._brakes: object = None       # the last brake array seen (goals keep one per change)
        self.seen: set[int] = set()       # 0-based joints that slipped during the current goal

    def restart(self) -> None:
        """A new goal: the brakes its first command engages hold from where the joints are
        then (:meth:`follow`), whatever an earlier goal did with them."""
        self.seen.clear()
        self._brakes = None
        n = len(self.passive)
        self._engaged, self._armed = [False] * n, [False] * n

    def follow(self, brakes: NDArray[np.bool_], q: ArrayLike) -> None:
        """This cycle's brake command (in passive order): a brake just engaged holds from
        the measured ``q`` of this cycle."""
        if brakes is self._brakes:
            return
        self._brakes = brakes
        ql = None
        for k, on in enumerate(brakes.tolist()):
            if on and not self._engaged[k]:
                if ql is None:
                    ql = np.asarray(q, dtype=float).tolist()
                self._engaged[k] = self._armed[k] = True
                self._q_lock[k] = ql[self.passive[k]]
            elif not on:
                self._engaged[k] = self._armed[k] = False

    def check(self, t: float, q: ArrayLike, flags: ArrayLike | None = None,
              phase: int = 0) -> list[GoalEvent]:
        """The slips of this cycle (measured ``q``; ``flags``: the plant's slip flags in
        passive order, or None)."""
        fl = None
        if flags is not None:
            fl = flags.tolist() if isinstance(flags, np.ndarray) else list(flags)  # type: ignore[arg-type]
            if len(fl) != len(self.passive):
                raise ValueError(f"slipped: expected {len(self.passive)} flag(s), one per "
                                 f"passive joint {[j + 1 for j in self.passive]}, got {fl}")
        out: list[GoalEvent] = []
        ql = None
        for k, j in enumerate(self.passive):
            if not self._armed[k]:
                continue
            if ql is None:
                ql = np.asarray(q, dtype=float).tolist()
            disp = ql[j] - self._q_lock[k]
            measured = abs(disp) > self.threshold
            if measured or (fl is not None and fl[k]):
                self._armed[k] = False
                self.seen.add(j)
                how = "measured" if measured else "reported by the plant"
                out.append(GoalEvent(
                    EventKind.SLIP, t, phase, j + 1, disp,
                    f"joint {j + 1} slipped: its brake is engaged but it moved "
                    f"{math.degrees(disp):+.4f} deg ({how}); the brake cannot hold the load"))
        return out

    @property
    def slipped(self) -> tuple[int, ...]:
        """1-based joints that slipped during the current goal."""
        return tuple(sorted(j + 1 for j in self.seen))
