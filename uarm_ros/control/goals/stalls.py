"""The one stall watch: controlled joints that stopped short of their set-points.

Dry friction can hold a controlled joint a count or two from its set-point against the
VSC's boundary layer (issue 9). :class:`StallWatch` watches the controlled coordinates of
whatever motion a goal runs with the one definition of "stalled",
:class:`~uarm_ros.control.breakaway.StallDetector` (still within ``still_band`` for a whole
``window``, farther than ``deadband`` from a set-point at rest); the runner
(:class:`~uarm_ros.control.goals.GoalRunner`) drives it every cycle of a running goal, and a
goal that fails says which joints stalled and for how long ("joint 2 stalled 1 count from
its set-point for 2.0 s", :func:`~uarm_ros.control.breakaway.describe_stall`): in the
simulation's result, the controller node's status and so the sequencer's.

Joints 0-based inside, 1-based in the messages. Radians.
"""

from __future__ import annotations

from collections.abc import Mapping

from numpy.typing import NDArray

from uarm_ros.control.breakaway import Breakaway, StallDetector, describe_stall
from uarm_ros.model import Motion


class StallWatch:
    """Stalls of the controlled joints of the current motion (module docstring);
    ``settings`` the detector's (the breakaway's defaults)."""

    def __init__(self, n_a: int, settings: Breakaway | None = None) -> None:
        self.detector = StallDetector(n_a, settings if settings is not None else Breakaway())
        self._motion: Motion | None = None
        self._rest = [0.0] * n_a

    def reset(self) -> None:
        self.detector.reset()
        self._motion = None

    def observe(self, t: float, motion: Motion | None, q: NDArray, targets: Mapping[int, float]
                ) -> None:
        """One cycle: the measured ``q`` (n,) rad, the goal's set-points (0-based joint ->
        rad; a controlled joint without one is not watched). A new motion starts afresh."""
        if motion is not self._motion:
            self.detector.reset()
            self._motion = motion
        if motion is None:
            return
        c = motion.controlled
        qc = [float(q[j]) for j in c]
        err = [targets[j] - x if j in targets else 0.0 for j, x in zip(c, qc, strict=True)]
        self.detector.update(t, qc, err, self._rest)

    def describe(self, resolution: float = 0.0) -> list[str]:
        """"joint 2 stalled 1 count from its set-point for 2.0 s" for each joint found still
        (in counts of ``resolution`` rad when > 0, else in degrees)."""
        m = self._motion
        if m is None:
            return []
        res = resolution if resolution > 0 else None
        return [describe_stall(m.controlled[s.index] + 1, s.error, s.duration, res)
                for s in self.detector.stalls()]
