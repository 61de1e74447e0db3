"""``record``: topics of the graph into a rosbag2 bag, from rclpy (the ``ros2 bag record`` role).

:class:`TopicRecorder` attaches to any node (so bringup can record in-process); :func:`main`
is ``python -m uarm_ros.record DIR [--storage mcap|sqlite3] [topics...]``.

- Topics are matched by name or glob (``/uarm/*``, the default, matches every topic under
  ``/uarm``) and subscribed when they first have a publisher (the recorder polls the graph),
  so topics appearing later are recorded too. The graph's command topics
  (``/uarm/sequencer/command`` and the goals, :data:`uarm_msgs_py.names.TOPICS`) are
  subscribed at once with their own QoS (reliable, keep-all): their publishers (``send``)
  live for one command, too briefly for discovery by polling.
- Subscriptions take raw CDR (no deserialization) with a QoS that matches the publishers:
  reliable unless one publisher is best-effort, transient-local when every publisher is
  (latched topics arrive at once), keep-last 1000 so a burst is not lost.
- Receive times from the node's clock (``--use-sim-time``: ``/clock``), as ``ros2 bag``.
- Splits (``--max-bag-duration``, default 10 s; ``--max-bag-size``, default 256 MiB): the
  bag is written as consecutive complete files, metadata.yaml rewritten after each
  (:mod:`.bagfile`). A recorder killed with SIGKILL loses at most the split it was writing;
  ``python -m uarm_ros.bag reindex DIR`` salvages its complete chunks (mcap).
- SIGINT (Ctrl-C) and SIGTERM stop it cleanly: messages already received are drained and
  written, then the bag's index and metadata.yaml; the bag is complete and readable.
"""

from __future__ import annotations

import argparse
import fnmatch
import importlib
import signal
import sys
import time
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from uarm_msgs_py.names import TOPICS
from uarm_msgs_py.qos import COMMAND_QOS
from uarm_ros.command_line import CommandLineParser
from uarm_ros.recording.bagfile import STORAGES, BagError, BagWriter, known_type

DEFAULT_PATTERNS = ("/uarm/*",)
DEPTH = 1000
SPLIT_S = 10.0
"""Default longest split of a recording (s): what a SIGKILL may lose."""
SPLIT_BYTES = 256 * 2**20
"""Default largest split of a recording (message bytes)."""


def message_class(msgtype: str) -> type | None:
    """The Python class of ``pkg/msg/Name``, or None when the package is not installed."""
    try:
        package, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        return None


def _ns(duration: Any) -> QosTime:
    ns = int(getattr(duration, "nanoseconds", 0))
    sec, nsec = divmod(max(ns, 0), 1_000_000_000)
    return QosTime(min(sec, 2**31 - 1), nsec)


def _offered(profile: QoSProfile) -> Qos | None:
    """An rclpy QoS profile as the rosbags record of an offered profile."""
    try:
        return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
                   reliability=QosReliability(int(profile.reliability)),
                   durability=QosDurability(int(profile.durability)),
                   deadline=_ns(profile.deadline), lifespan=_ns(profile.lifespan),
                   liveliness=QosLiveliness(int(profile.liveliness)),
                   liveliness_lease_duration=_ns(profile.liveliness_lease_duration),
                   avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))
    except (ValueError, TypeError):
        return None


def subscription_qos(publisher_profiles: Sequence[QoSProfile]) -> QoSProfile:
    """A QoS that matches every publisher: see the module docstring."""
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class TopicRecorder:
    """Subscribes ``node`` to the topics matching ``patterns`` and writes them to ``writer``.

    Call :meth:`close` before closing the writer. ``on_event`` receives one line of text for
    every topic recorded or skipped.
    """

    def __init__(self, node: Node, writer: BagWriter,
                 patterns: Sequence[str] = DEFAULT_PATTERNS, *, discovery_period: float = 0.2,
                 on_event: Callable[[str], None] | None = None) -> None:
        self._node, self._writer = node, writer
        self._patterns = tuple(patterns)
        self._on_event = on_event or (lambda line: None)
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._clock = node.get_clock()
        self._timer = node.create_timer(discovery_period, self._on_timer)
        for spec in TOPICS:
            if spec.qos == "command" and self.wants(spec.name):
                self._subscribe(spec.name, [spec.msgtype], [COMMAND_QOS], COMMAND_QOS)
        self.discover()

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(self._subs)

    @property
    def total(self) -> int:
        return self._writer.total

    def wants(self, topic: str) -> bool:
        return any(fnmatch.fnmatchcase(topic, p) for p in self._patterns)

    def _on_timer(self) -> None:
        self.discover()
        self._writer.split_if_due(self._clock.now().nanoseconds)

    def discover(self) -> list[str]:
        """Subscribe to every new matching topic that has a publisher; the new topics."""
        new = []
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self.wants(topic):
                continue
            infos = self._node.get_publishers_info_by_topic(topic)
            if not infos:
                continue                      # wait for a publisher to know the QoS
            if self._subscribe(topic, types, [i.qos_profile for i in infos]):
                new.append(topic)
        return new

    def _skip(self, topic: str, why: str) -> bool:
        self._skipped.add(topic)
        self._on_event(f"skipping {topic}: {why}")
        return False

    def _subscribe(self, topic: str, types: Sequence[str], profiles: list[QoSProfile],
                   qos: QoSProfile | None = None) -> bool:
        msgtype = types[0]
        if len(types) > 1:
            self._on_event(f"{topic} has several types {list(types)}; recording {msgtype}")
        cls = message_class(msgtype)
        if cls is None:
            return self._skip(topic, f"no Python package for {msgtype}")
        if not known_type(msgtype):
            return self._skip(topic, f"{msgtype} is not in the bag's typestore")
        offered = [q for q in (_offered(p) for p in profiles[:1]) if q is not None]
        self._writer.add_topic(topic, msgtype, offered)
        writer, clock = self._writer, self._clock

        def write(data: bytes) -> None:
            writer.write(topic, clock.now().nanoseconds, data)

        self._subs[topic] = self._node.create_subscription(
            cls, topic, write, qos or subscription_qos(profiles), raw=True)
        self._on_event(f"recording {topic} [{msgtype}]")
        return True

    def close(self) -> None:
        """Stop subscribing (the writer stays open)."""
        self._node.destroy_timer(self._timer)
        for sub in self._subs.values():
            self._node.destroy_subscription(sub)
        self._subs.clear()


def _executor(context: Any) -> Any:
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)     # 2-3x cheaper per callback
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)


def drain(executor: Any, count: Callable[[], int], budget: float = 1.0) -> None:
    """Spin until a short spin brings no new message, or ``budget`` s pass."""
    deadline = time.monotonic() + budget
    while time.monotonic() < deadline:
        before = count()
        executor.spin_once(timeout_sec=0.05)
        if count() == before:
            return


def _parser() -> argparse.ArgumentParser:
    p = CommandLineParser(
        prog="python -m uarm_ros.record",
        description="Record topics of the UARM graph into a rosbag2 bag (rosbags). "
                    "Stop with Ctrl-C or SIGTERM: the bag is closed cleanly.")
    p.add_argument("dir", help="the bag directory to create (must not exist)")
    p.add_argument("topics", nargs="*", help="topic names or globs (default: /uarm/*)")
    p.add_argument("--storage", choices=sorted(STORAGES), default="mcap",
                   help="storage plugin (default: mcap)")
    p.add_argument("--use-sim-time", action="store_true",
                   help="stamp messages with /clock time instead of the system clock")
    p.add_argument("--max-bag-duration", type=float, default=SPLIT_S, metavar="S",
                   help=f"start a new split file every S seconds (default {SPLIT_S:g}; 0: "
                        "never); a SIGKILL loses at most the split being written")
    p.add_argument("--max-bag-size", type=int, default=SPLIT_BYTES, metavar="BYTES",
                   help=f"start a new split file after BYTES of messages (default "
                        f"{SPLIT_BYTES}; 0: no limit)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_intermixed_args(argv)     # DIR --storage mcap TOPIC ... too
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    try:
        writer = BagWriter(args.dir, args.storage, max_duration_s=args.max_bag_duration,
                           max_size_bytes=args.max_bag_size)
    except BagError as exc:
        print(f"record: {exc}", file=sys.stderr)
        return 2
    stop: list[str] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.append(signal.Signals(signum).name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    tty = sys.stderr.isatty()

    def say(line: str) -> None:
        print(("\r\033[K" if tty else "") + line, file=sys.stderr, flush=True)

    node = Node("uarm_recorder", context=context, parameter_overrides=[
        Parameter("use_sim_time", Parameter.Type.BOOL, bool(args.use_sim_time))])
    executor = _executor(context)
    executor.add_node(node)
    recorder = TopicRecorder(node, writer, args.topics or DEFAULT_PATTERNS, on_event=say)
    say(f"recording to {args.dir} ({args.storage}); topics {list(args.topics or DEFAULT_PATTERNS)}"
        "; Ctrl-C to stop")
    t_start = last = time.monotonic()
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if tty and now - last >= 0.25:
                last = now
                print(f"\r\033[K{writer.total} messages on {len(recorder.topics)} topic(s), "
                      f"{now - t_start:.1f} s", end="", file=sys.stderr, flush=True)
        drain(executor, lambda: writer.total)
    finally:
        recorder.close()
        writer.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for s, handler in previous.items():
            signal.signal(s, handler)
    why = f" ({stop[0]})" if stop else ""
    say(f"stopped{why}: {writer.total} messages on {len(writer.topics)} topic(s) in {args.dir}")
    for topic in writer.topics:
        print(f"  {topic}: {writer.counts[topic]}", file=sys.stderr)
    return 0
