"""A reference another module publishes (the trajectory node's), as a follow or Cartesian
goal's :class:`~uarm_ros.control.goals.follow.ReferenceSource`.

The goal follows the latest sample of the coordinates it controls (``names``, reordered when
the publisher lists them in another order) from the instant the publisher started its
trajectory goal (``trajectory_goal``; until then, and whenever the latest sample does not
name them or is older, the joints are held where they were). Between two samples the
reference is extrapolated with its velocity and acceleration (a second-order hold) for at
most :data:`MAX_EXTRAPOLATION_S`. The publisher's statuses (:meth:`on_status`: running,
finished, rejected, replaced) say when the trajectory ends or why it cannot be followed;
without a ``trajectory_goal`` the goal follows from the start and never ends by itself.
It fails ("is it running?") when the trajectory goal has not started ``wait`` s after the
goal began, or not finished ``wait`` s after its announced end (a publisher restarted).

Pure Python: the driver hands over the latest sample (anything with ``names``, ``t``, ``q``,
``qd``, ``qdd``) and the statuses.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from uarm_ros.control.trajectories import Reference

Array = NDArray[np.float64]
_NS = 1_000_000_000
MAX_EXTRAPOLATION_S = 0.05
"""The reference is extrapolated at most this long past its stamp (then held)."""


class Sample(Protocol):
    """One published sample of the reference (e.g. ``uarm_msgs_py.convert.ReferenceArrays``)."""

    @property
    def names(self) -> tuple[str, ...]: ...
    @property
    def t(self) -> float: ...
    @property
    def q(self) -> Array: ...
    @property
    def qd(self) -> Array: ...
    @property
    def qdd(self) -> Array: ...


class ExternalReference:
    """The published reference of ``names`` (module docstring); ``latest()`` returns the
    newest sample or None; ``duration`` (s) of the trajectory goal; ``wait`` (s)."""

    def __init__(self, names: tuple[str, ...], latest: Callable[[], Sample | None], *,
                 trajectory_goal: int | None, duration: float = 0.0, wait: float = 2.0) -> None:
        self.names = tuple(names)
        self.latest = latest
        self.tid = trajectory_goal
        self.duration = float(duration)
        self.wait = float(wait)
        self.t0 = 0.0
        self.follow_from_ns: int | None = None if trajectory_goal is not None else -1
        self.t_end: float | None = None
        self.finished: float | None = None
        self.problem: str | None = None
        self._order: NDArray[np.intp] | None = None
        self._order_names: tuple[str, ...] = ()

    def begin(self, t: float, q_c: Array) -> None:
        self.t0 = t

    def on_status(self, tid: int, state: str, message: str, t_end: float | None,
                  now: float) -> None:
        """A status of the publisher about its trajectory goal ``tid`` at the time ``now``."""
        if tid != self.tid or self.problem is not None:
            return
        if state == "running" and self.follow_from_ns is None:
            self.t_end = t_end if t_end is not None else now
            self.follow_from_ns = round((self.t_end - self.duration) * _NS) - 1000
        elif state == "finished" and self.finished is None:
            if self.follow_from_ns is None:
                self.follow_from_ns = -1
            self.finished = now
        elif state in ("rejected", "replaced"):
            self.problem = f"the trajectory node {state} trajectory goal {tid}: {message}"

    def sample(self, t: float) -> Reference | None:
        if self.follow_from_ns is None:
            return None
        ref = self.latest()
        if ref is None or round(ref.t * _NS) < self.follow_from_ns:
            return None
        order = None
        if ref.names != self.names:
            order = self._reorder(ref.names)
            if order is None:
                return None
        return extrapolate(ref, t, order)

    def _reorder(self, names: tuple[str, ...]) -> NDArray[np.intp] | None:
        if names != self._order_names:
            self._order_names = names
            try:
                self._order = np.array([names.index(x) for x in self.names], dtype=np.intp) \
                    if len(names) == len(self.names) else None
            except ValueError:
                self._order = None
        return self._order

    def finished_at(self) -> float | None:
        return self.finished

    def failure(self, t: float) -> str | None:
        if self.problem is not None or self.tid is None or self.finished is not None:
            return self.problem
        if self.t_end is None and t > self.t0 + self.wait:
            return (f"the trajectory node did not start trajectory goal {self.tid} within "
                    f"{self.wait:g} s: is it running?")
        if self.t_end is not None and t > self.t_end + self.wait:
            return (f"trajectory goal {self.tid} did not finish by {self.wait:g} s after its end "
                    f"at {self.t_end:.3f} s: was the trajectory node restarted?")
        return None

    def describe(self) -> str:
        return (f"trajectory goal {self.tid}" if self.tid is not None
                else "the reference of its joints")


def extrapolate(ref: Sample, t: float, order: NDArray[np.intp] | None = None) -> Reference:
    """The sample carried to ``t`` by a second-order hold (at most MAX_EXTRAPOLATION_S)."""
    q, qd, qdd = ref.q, ref.qd, ref.qdd
    if order is not None:
        q, qd, qdd = q[order], qd[order], qdd[order]
    dt = min(max(t - ref.t, 0.0), MAX_EXTRAPOLATION_S)
    if dt == 0.0:
        return Reference(q, qd, qdd)
    return Reference(q + dt * (qd + 0.5 * dt * qdd), qd + dt * qdd, qdd)
