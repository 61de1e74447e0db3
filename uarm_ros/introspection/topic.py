"""``python -m uarm_ros.topic``: ``ros2 topic`` for a machine without the ros2 CLI.

::

    python -m uarm_ros.topic list [-t]                         # topics (with their types)
    python -m uarm_ros.topic echo /uarm/joint_states [--once] [--field position]
    python -m uarm_ros.topic hz /uarm/joint_states [--window 1000] [--duration 5]
    python -m uarm_ros.topic info /uarm/joint_states [-v]

Discovery takes a moment: ``list`` and ``info`` wait until other nodes are seen and the
topics have not changed for 0.5 s (at most ``--spin-time``, 5 s),
``echo`` and ``hz`` up to ``--wait`` (5 s) for a publisher of the topic (its type and QoS
come from it; the subscription matches it as ``record`` does: reliable unless a publisher
is best-effort, transient-local when every publisher is, so latched topics arrive at
once). Exit status: 0; 1 when the topic has no publisher (the topics there are are listed);
2 for bad arguments. Ctrl-C stops ``echo`` and ``hz``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

from uarm_ros.command_line import CommandLineParser
from uarm_ros.introspection.session import Session, ToolError, dump_yaml, field_of, session, to_plain

EXAMPLES = """examples:
  python -m uarm_ros.topic list -t
  python -m uarm_ros.topic echo /uarm/joint_states --once --field position
  python -m uarm_ros.topic hz /uarm/joint_states --duration 5
  python -m uarm_ros.topic info /uarm/markers -v"""


def build_parser() -> argparse.ArgumentParser:
    p = CommandLineParser(prog="python -m uarm_ros.topic", epilog=EXAMPLES,
                          description="List, echo, measure and describe topics of a "
                                      "ROS 2 graph (the ros2 topic verbs).")
    sub = p.add_subparsers(dest="verb", required=True)
    ls = sub.add_parser("list", help="the topics of the graph",
                        epilog="example: python -m uarm_ros.topic list -t")
    ls.add_argument("-t", "--show-types", action="store_true", help="each topic's type too")
    ls.add_argument("--spin-time", type=float, default=5.0, metavar="S",
                    help="wait at most S seconds for discovery to settle (default 5)")
    echo = sub.add_parser("echo", help="print the messages of a topic as YAML",
                          epilog="example: python -m uarm_ros.topic echo /uarm/joint_states "
                                 "--once --field position")
    echo.add_argument("topic")
    echo.add_argument("--once", action="store_true", help="print one message and exit")
    echo.add_argument("--count", type=int, metavar="N", help="print N messages and exit")
    echo.add_argument("--field", metavar="PATH",
                      help="print only this field (header.stamp, position, position[0])")
    echo.add_argument("--flow-style", action="store_true", help="lists on one line")
    echo.add_argument("--wait", type=float, default=5.0, metavar="S",
                      help="wait S seconds for a publisher (default 5)")
    hz = sub.add_parser("hz", help="the rate of a topic",
                        epilog="example: python -m uarm_ros.topic hz /uarm/joint_states "
                               "--duration 5")
    hz.add_argument("topic")
    hz.add_argument("--window", type=int, default=10000, metavar="N",
                    help="rate over the last N messages (default 10000)")
    hz.add_argument("--duration", type=float, metavar="S",
                    help="stop after S seconds (default: Ctrl-C)")
    hz.add_argument("--wait", type=float, default=5.0, metavar="S",
                    help="wait S seconds for a publisher (default 5)")
    info = sub.add_parser("info", help="type, publishers and subscribers of a topic",
                          epilog="example: python -m uarm_ros.topic info /uarm/joint_states -v")
    info.add_argument("topic")
    info.add_argument("-v", "--verbose", action="store_true",
                      help="every endpoint: node, QoS")
    info.add_argument("--spin-time", type=float, default=5.0, metavar="S",
                      help="wait at most S seconds for discovery to settle (default 5)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for flag in ("spin_time", "wait", "duration"):
        v = getattr(args, flag, None)
        if v is not None and not (math.isfinite(v) and v >= 0):
            print(f"topic: --{flag.replace('_', '-')} {v}: must be >= 0 s", file=sys.stderr)
            return 2
    if getattr(args, "count", None) is not None and args.count < 1:
        print(f"topic: --count {args.count}: must be >= 1", file=sys.stderr)
        return 2
    if getattr(args, "window", 2) < 2:
        print(f"topic: --window {args.window}: must be >= 2", file=sys.stderr)
        return 2
    try:
        with session("topic") as s:
            return {"list": _list, "echo": _echo, "hz": _hz, "info": _info}[args.verb](s, args)
    except ToolError as exc:
        print(f"topic: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:                  # | head
        sys.stderr.close()
        return 0


# ------------------------------------------------------------------ verbs
def _list(s: Session, args: argparse.Namespace) -> int:
    for name, types in s.discover(args.spin_time):
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def _publishers(s: Session, topic: str, wait: float) -> tuple[str, list[Any]]:
    """The type and publishers' QoS of ``topic``, waiting up to ``wait`` s for one."""
    found: dict[str, Any] = {}

    def ready() -> bool:
        infos = s.node.get_publishers_info_by_topic(topic)
        if infos:
            found["type"] = infos[0].topic_type
            found["qos"] = [i.qos_profile for i in infos]
        return bool(infos)

    if not s.spin_until(ready, wait):
        if s.stop:
            raise ToolError("stopped")
        known = sorted(t for t, _ in s.node.get_topic_names_and_types())
        raise ToolError(f"{topic}: no publisher within {wait:g} s; topics now: {known}")
    return found["type"], found["qos"]


def _subscribe(s: Session, topic: str, wait: float, raw: bool, callback: Any) -> str:
    from uarm_ros.recording.recorder import message_class, subscription_qos

    msgtype, qos = _publishers(s, topic, wait)
    cls = message_class(msgtype)
    if cls is None:
        raise ToolError(f"{topic}: no Python package for its type {msgtype}")
    s.node.create_subscription(cls, topic, callback, subscription_qos(qos), raw=raw)
    return msgtype


def _echo(s: Session, args: argparse.Namespace) -> int:
    limit = 1 if args.once else args.count
    printed = [0]
    failure: list[str] = []

    def on_message(msg: Any) -> None:
        if failure or (limit is not None and printed[0] >= limit):
            return
        try:
            data = to_plain(field_of(msg, args.field) if args.field else msg)
        except ToolError as exc:
            failure.append(str(exc))
            return
        print(dump_yaml(data, args.flow_style) if isinstance(data, dict | list) else data)
        print("---", flush=True)
        printed[0] += 1

    _subscribe(s, args.topic, args.wait, False, on_message)
    s.spin_until(lambda: bool(failure) or (limit is not None and printed[0] >= limit))
    if failure:
        raise ToolError(failure[0])
    return 0


def _hz(s: Session, args: argparse.Namespace) -> int:
    stamps: deque[float] = deque(maxlen=args.window)
    _subscribe(s, args.topic, args.wait, True, lambda data: stamps.append(time.monotonic()))
    start = time.monotonic()
    last_print = [start]
    printed = [0]

    def report() -> bool:
        now = time.monotonic()
        if now - last_print[0] >= 1.0:
            last_print[0] = now
            print(hz_text(list(stamps)), flush=True)
            printed[0] += 1
        return args.duration is not None and now - start >= args.duration

    s.spin_until(report)
    if not printed[0]:
        print(hz_text(list(stamps)), flush=True)
    return 0


def hz_text(stamps: Sequence[float]) -> str:
    """What ``ros2 topic hz`` prints for the arrival times ``stamps`` (s)."""
    if len(stamps) < 2:
        return "no new messages"
    d = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
    mean = sum(d) / len(d)
    std = math.sqrt(sum((x - mean) ** 2 for x in d) / len(d))
    rate = 1.0 / mean if mean > 0 else math.inf
    return (f"average rate: {rate:.3f}\n\tmin: {min(d):.3f}s max: {max(d):.3f}s std dev: "
            f"{std:.5f}s window: {len(stamps)}")


def _qos_text(q: Any) -> str:
    history = {"KEEP_LAST": f", keep last {q.depth}", "KEEP_ALL": ", keep all"}.get(
        q.history.name, "")              # a remote endpoint's history is not announced
    return f"{q.reliability.name.lower()}, {q.durability.name.lower()}{history}"


def _info(s: Session, args: argparse.Namespace) -> int:
    from uarm_msgs_py.names import topic as graph_topic

    types = dict(s.discover(args.spin_time)).get(args.topic)
    pubs = s.node.get_publishers_info_by_topic(args.topic)
    subs = [i for i in s.node.get_subscriptions_info_by_topic(args.topic)
            if i.node_name != s.node.get_name()]
    if not types and not pubs and not subs:
        known = sorted(t for t, _ in s.node.get_topic_names_and_types())
        raise ToolError(f"{args.topic}: not on the graph; topics now: {known}")
    print(f"Type: {', '.join(types or [])}")
    print(f"Publisher count: {len(pubs)}")
    print(f"Subscription count: {len(subs)}")
    if args.verbose:
        for kind, infos in (("Publisher", pubs), ("Subscription", subs)):
            for i in infos:
                ns = i.node_namespace.rstrip("/")
                print(f"  {kind}: {ns}/{i.node_name}  QoS: {_qos_text(i.qos_profile)}")
    try:
        spec = graph_topic(args.topic)
    except KeyError:
        return 0
    print(f"UARM graph: {spec.qos} topic of {spec.publisher}, read by {spec.subscribers}")
    print(f"  {spec.layout}")
    return 0
