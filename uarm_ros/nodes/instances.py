"""Two processes under one node name: :class:`Instances` tells them apart by their heartbeats.

ROS 2 does not keep node names unique: a ``python -m uarm_ros.controller`` started beside a
running ``bringup`` joins the graph as a second ``controller``; both follow every goal and
both drive the actuator, whose commands then alternate between them. Every node's heartbeat
on ``/uarm/diagnostics`` carries its instance in ``hardware_id``
(:func:`instance_id`: host, process id, and a count for nodes made again in one process),
and the sequencer takes a node name for duplicated when two instances of it are both alive:
each heard at least ``TWICE`` times since the other was first heard, within the window. A
node that died and was started again is no duplicate: the dead one sends nothing after the
new one's first heartbeat (one late delivery of its last one is not enough).

Pure Python, no ROS.
"""

from __future__ import annotations

import itertools
import os
import socket
from collections import deque
from dataclasses import dataclass, field

TWICE = 2
"""Heartbeats each instance must send after the other's first before both count as alive."""

_COUNT = itertools.count(1)


def instance_id() -> str:
    """A new node's instance: ``host:pid:k`` (k counts the nodes made in this process)."""
    return f"{socket.gethostname()}:{os.getpid()}:{next(_COUNT)}"


@dataclass
class _Seen:
    first: float
    recent: deque[float] = field(default_factory=lambda: deque(maxlen=2 * TWICE))

    @property
    def last(self) -> float:
        return self.recent[-1]

    def after(self, t: float) -> int:
        return sum(1 for x in self.recent if x > t)


class Instances:
    """The instances heard per node name (module docstring); ``window`` (s): how long an
    instance counts as alive after its last heartbeat."""

    def __init__(self, window: float) -> None:
        if not window > 0:
            raise ValueError(f"window: {window!r} s; must be > 0")
        self.window = float(window)
        self._seen: dict[str, dict[str, _Seen]] = {}

    def heard(self, name: str, instance: str, now: float) -> None:
        """A heartbeat of node ``name`` from ``instance`` at ``now`` (s, any monotonic clock);
        an empty instance (a node that does not say) is not counted."""
        if not instance:
            return
        seen = self._seen.setdefault(name, {})
        for k in [k for k, s in seen.items() if now - s.last > self.window]:
            del seen[k]                    # gone: forgotten
        s = seen.get(instance)
        if s is None:
            s = seen[instance] = _Seen(now)
        s.recent.append(now)

    def duplicates(self, name: str, now: float) -> list[str]:
        """The instances of ``name`` alive together now (sorted; [] when at most one is)."""
        alive = {k: s for k, s in self._seen.get(name, {}).items()
                 if now - s.last <= self.window}
        out = {a for a, sa in alive.items() for b, sb in alive.items()
               if a != b and sa.after(sb.first) >= TWICE and sb.after(sa.first) >= TWICE}
        return sorted(out)
