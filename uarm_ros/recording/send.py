"""``send``: publish one command to the sequencer and follow its statuses.

``python -m uarm_ros.send "ptp(90, 90, 90)" [--timeout S] [--connect-timeout S] [--json]``

The text is published on ``/uarm/sequencer/command`` with a comment appended that makes it
unique, ``/* send:<tag> */`` (the command language ignores comments); the statuses whose
``command`` carries the tag are this command's, so concurrent senders and the status history
of a transient-local topic never mix. Events print as they come, one per line (``--json``:
the raw JSON). The first event without ``task`` in a terminal state ends it.

Exit status: 0 succeeded; 1 failed; 2 rejected; 3 aborted; 4 timed out (the command may
still run: send ``abort()`` to stop it); 5 no sequencer listening; 130 interrupted (Ctrl-C;
the command keeps running).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
import uuid
from collections.abc import Sequence
from types import FrameType

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.names import SEQUENCER_COMMAND, SEQUENCER_STATUS
from uarm_msgs_py.status import State, StatusEvent, parse_status
from uarm_ros.command_line import CommandLineParser

EXIT = {State.SUCCEEDED: 0, State.FAILED: 1, State.REJECTED: 2, State.ABORTED: 3}
EXIT_TIMEOUT, EXIT_NO_SEQUENCER, EXIT_INTERRUPTED = 4, 5, 130


def tag_command(text: str, tag: str) -> str:
    """The text as published: the command and a comment carrying ``tag``."""
    return f"{text} /* send:{tag} */"


def is_ours(event: StatusEvent, tag: str) -> bool:
    return f"/* send:{tag} */" in event.command


def format_event(event: StatusEvent) -> str:
    where = f" {event.task}" if event.task else ""
    text = f"[{event.state.value}] command {event.id}{where}"
    return f"{text}: {event.message}" if event.message else text


def _parser() -> argparse.ArgumentParser:
    p = CommandLineParser(
        prog="python -m uarm_ros.send",
        description="Send one command to the UARM sequencer and print its statuses.")
    p.add_argument("command", help='the command text, e.g. "ptp(90, 90, 90)"')
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="give up after S seconds (default: wait for the end)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="how long to wait for the sequencer (default: 10 s)")
    p.add_argument("--json", action="store_true", help="print the raw status JSON lines")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    for name in ("timeout", "connect_timeout"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            print(f"send: --{name.replace('_', '-')} {value}: must be > 0 seconds",
                  file=sys.stderr)
            return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from uarm_msgs_py.qos import COMMAND_QOS, STATUS_QOS

    stop: list[int] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    tag = uuid.uuid4().hex[:16]
    node = Node(f"uarm_send_{tag[:8]}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    events: list[StatusEvent] = []

    def on_status(msg: String) -> None:
        try:
            event = parse_status(msg.data)
        except MessageError:
            return
        if is_ours(event, tag):
            events.append(event)

    sub = node.create_subscription(String, SEQUENCER_STATUS, on_status, STATUS_QOS)
    pub = node.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
    try:
        deadline = time.monotonic() + args.connect_timeout
        while not (pub.get_subscription_count() and sub.get_publisher_count()):
            if stop:
                return EXIT_INTERRUPTED
            if time.monotonic() > deadline:
                print(f"send: no sequencer on {SEQUENCER_COMMAND} / {SEQUENCER_STATUS} "
                      f"(waited {args.connect_timeout:g} s); is the graph up, on this "
                      "ROS_DOMAIN_ID?", file=sys.stderr)
                return EXIT_NO_SEQUENCER
            executor.spin_once(timeout_sec=0.05)
        pub.publish(String(data=tag_command(args.command, tag)))
        end = None if args.timeout is None else time.monotonic() + args.timeout
        printed = 0
        while True:
            executor.spin_once(timeout_sec=0.05)
            for event in events[printed:]:
                print(event.to_json() if args.json else format_event(event), flush=True)
                printed += 1
                if event.terminal:
                    return EXIT[event.state]
            if stop:
                print("send: interrupted; the command keeps running (send abort() to stop it)",
                      file=sys.stderr)
                return EXIT_INTERRUPTED
            if end is not None and time.monotonic() > end:
                print(f"send: no end after {args.timeout:g} s; the command may still run "
                      "(send abort() to stop it)", file=sys.stderr)
                return EXIT_TIMEOUT
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for s, handler in previous.items():
            signal.signal(s, handler)
