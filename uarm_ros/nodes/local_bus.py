"""In-process delivery of state messages between the nodes of one process (rclcpp's
intra-process communication, for the graph's rclpy nodes).

Nodes built with the same :class:`LocalBus` (a :class:`~uarm_ros.nodes.bringup.Graph` in
one process makes one) hand their state messages to each other directly: a state
:class:`~uarm_ros.nodes.base.Output` queues each message for the local
:class:`~uarm_ros.nodes.base.StateInput` of its topic, and the queue is delivered when the
callback that published returns (every callback of a node ends with :meth:`LocalBus.drain`),
in the order published, each through the reader's contained ``receive`` -- so a cycle never
runs inside another node's cycle. DDS still carries every message to readers outside the
bus (a recorder, a monitor, another process): a state output publishes on DDS while a
subscription outside the bus matches it (asked of DDS every few messages:
:class:`~uarm_ros.nodes.base.Subscribers`). A reader whose topic has a local producer holds
no DDS subscription (it would receive every message twice); it subscribes again when the
last local producer of its topic goes. In lockstep a new local reader first gets the
producer's last message, as the transient-local DDS profile gives one.

What the bus saves per message is rclpy's serialisation, the DDS hand-over, the take, the
deserialisation into a new Python message and the executor's dispatch (about 40 us here).
Messages are not copied: a reader converts what it keeps when it receives it (every
StateInput does), and a producer fills its one message object again only in a later cycle,
which runs after every delivery queued before it (the queue is first in, first out, and
a cycle runs only in reaction to a delivery or in a later callback), so a queued message
is never changed before it is delivered.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from uarm_ros.nodes.base import Output, StateInput


class LocalBus:
    """The state outputs and state inputs of the nodes of one process, by topic."""

    def __init__(self) -> None:
        self._producers: dict[str, list[Output]] = {}
        self._readers: dict[str, list[StateInput[Any]]] = {}
        self._queue: deque[tuple[StateInput[Any], Any]] = deque()
        self._draining = False

    # ------------------------------------------------------------ membership
    def readers(self, topic: str) -> list[StateInput[Any]]:
        """The local readers of ``topic`` (a live list: an output keeps it)."""
        return self._readers.setdefault(topic, [])

    def add_output(self, out: Output) -> None:
        producers = self._producers.setdefault(out.topic, [])
        producers.append(out)
        if len(producers) == 1:
            for inp in self.readers(out.topic):
                inp.detach_dds()

    def remove_output(self, out: Output) -> None:
        producers = self._producers.get(out.topic, [])
        if out in producers:
            producers.remove(out)
            if not producers:
                for inp in self.readers(out.topic):
                    inp.attach_dds()

    def add_input(self, inp: StateInput[Any]) -> None:
        self.readers(inp.topic).append(inp)
        producers = self._producers.get(inp.topic, [])
        if not producers:
            inp.attach_dds()
            return
        if inp.node.lockstep:
            self._queue.extend((inp, out.last) for out in producers if out.last is not None)

    def remove_input(self, inp: StateInput[Any]) -> None:
        readers = self._readers.get(inp.topic, [])
        if inp in readers:
            readers.remove(inp)
        queue = self._queue
        for _ in range(len(queue)):              # in place: a running drain holds the deque
            item = queue.popleft()
            if item[0] is not inp:
                queue.append(item)

    # ------------------------------------------------------------ delivery
    def send(self, readers: list[StateInput[Any]], msg: Any) -> None:
        """Queue ``msg`` for every reader of its topic."""
        self._queue.extend((inp, msg) for inp in readers)

    @property
    def pending(self) -> int:
        return len(self._queue)

    def drain(self) -> None:
        """Deliver every queued message, and those their deliveries queue, in order (a call
        made while a drain runs returns at once: the running drain delivers them)."""
        if self._draining:
            return
        self._draining = True
        queue = self._queue
        try:
            while queue:
                inp, msg = queue.popleft()
                inp.deliver(msg)
        finally:
            self._draining = False
