"""``send``: deliver one command to the sequencer, exactly once, and follow its statuses.

``python -m uarm_ros.send "ptp(90, 90, 90)" [--timeout S] [--connect-timeout S] [--json]``

1. The text is checked here first for what cannot travel (a control character: rclpy would
   cut the text at a NUL and the prefix would run) and for the length limit, with the
   checks of the sequencer itself (:func:`uarm_ros.sequencing.limits.check_text`).
2. ``send`` waits for the sequencer itself: a node that publishes
   ``/uarm/sequencer/status`` and subscribes ``/uarm/sequencer/command``, whose status
   publisher this process has matched; then for every subscription of the command topic
   (a recorder's too) to match its publisher, the readers unchanged for
   :data:`STABLE_S` (endpoints of other processes are discovered one by one); after
   :data:`MATCH_GRACE_S` without that, e.g. a stale endpoint of a killed process, it goes on.
3. It publishes the text tagged with a client id (``/* send:<id> */``, the command language
   ignores comments; :func:`uarm_msgs_py.status.tag_command`) and republishes the same text
   until the sequencer acknowledges it with a first status (a command published before a
   subscription matched is lost on a volatile topic); the sequencer runs a client id once
   (a duplicate gets the first one's latest status again).
4. The statuses whose ``command`` carries the tag are this command's; they print as they
   come, one per line (``--json``: the raw JSON), each whole-command state once. The first
   event without ``task`` in a terminal state ends it.

Exit status: 0 succeeded; 1 failed; 2 rejected (by the sequencer, or here before sending);
3 aborted; 4 timed out (the command may still run: send ``abort()`` to stop it); 5 no
sequencer, or no acknowledgement, or the sequencer stopped while the command ran (no
heartbeat on ``/uarm/diagnostics`` for :data:`SEQUENCER_TIMEOUT_S`); 130 interrupted
(Ctrl-C; the command keeps running).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import uuid
from collections.abc import Sequence
from types import FrameType
from typing import Any

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.names import SEQUENCER_COMMAND, SEQUENCER_STATUS
from uarm_msgs_py.status import State, StatusEvent, is_tagged, parse_status, tag_command
from uarm_ros.command_line import CommandLineParser
from uarm_ros.sequencing.errors import CommandError
from uarm_ros.sequencing.limits import MAX_CHARS, check_text

EXIT = {State.SUCCEEDED: 0, State.FAILED: 1, State.REJECTED: 2, State.ABORTED: 3}
EXIT_TIMEOUT, EXIT_NO_SEQUENCER, EXIT_INTERRUPTED = 4, 5, 130
DEFAULT_TIMEOUT_S = 300.0
"""How long ``send`` follows a command by default (``--timeout``)."""
MATCH_GRACE_S = 2.0
"""After the sequencer matched, how long ``send`` waits for the other command readers."""
STABLE_S = 0.5
"""... which must all be matched and unchanged for this long."""
SEQUENCER_TIMEOUT_S = 3.0
"""While following: no heartbeat (``/uarm/diagnostics``, 1 Hz) of the sequencer for this
long ends ``send`` (exit 5): the sequencer stopped and can no longer report the command."""
RETRY_S = (0.25, 0.5, 1.0, 2.0)
"""Waits before each republication of an unacknowledged command (the last one repeats)."""


def format_event(event: StatusEvent) -> str:
    where = f" {event.task}" if event.task else ""
    text = f"[{event.state.value}] command {event.id}{where}"
    return f"{text}: {event.message}" if event.message else text


def sequencer_nodes(node: Any) -> list[str]:
    """The nodes that publish the sequencer's statuses and read its commands (the sequencer
    itself, not a recorder)."""
    def names(infos: Any) -> set[str]:
        return {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos}

    return sorted(names(node.get_publishers_info_by_topic(SEQUENCER_STATUS))
                  & names(node.get_subscriptions_info_by_topic(SEQUENCER_COMMAND)))


def _lost(watched: Sequence[str], beats: dict[str, float], now: float
          ) -> tuple[str, float] | None:
    """The watched node whose heartbeat stopped for SEQUENCER_TIMEOUT_S, and how long ago it
    came (None: every one alive)."""
    for name in watched:
        last = beats.get(name)
        if last is not None and now - last > SEQUENCER_TIMEOUT_S:
            return name, now - last
    return None


def _parser() -> argparse.ArgumentParser:
    p = CommandLineParser(
        prog="python -m uarm_ros.send",
        description="Send one command to the UARM sequencer (delivered exactly once) and "
                    "print its statuses.")
    p.add_argument("command", help='the command text, e.g. "ptp(90, 90, 90)"')
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, metavar="S",
                   help="give up following the command after S seconds (default "
                        f"{DEFAULT_TIMEOUT_S:g} s; it may still run then)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="how long to wait for the sequencer, and then for its "
                        "acknowledgement of the command (default: 10 s each)")
    p.add_argument("--json", action="store_true", help="print the raw status JSON lines")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    for name in ("timeout", "connect_timeout"):
        value = getattr(args, name)
        if not value > 0:
            print(f"send: --{name.replace('_', '-')} {value}: must be > 0 seconds",
                  file=sys.stderr)
            return 2
    client = uuid.uuid4().hex[:16]
    text = tag_command(args.command, client)
    try:
        check_text(args.command)
        if len(text) > MAX_CHARS:
            raise CommandError(f"the command has {len(args.command)} characters; the limit is "
                               f"{MAX_CHARS} with the {len(text) - len(args.command)}-character "
                               "client id send appends", 1, 1)
    except CommandError as exc:
        print(f"send: refused before sending: {exc}", file=sys.stderr)
        return EXIT[State.REJECTED]
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from uarm_msgs_py.names import DIAGNOSTICS
    from uarm_msgs_py.qos import COMMAND_QOS, STATE_LOG_QOS, STATUS_QOS

    stop: list[int] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node(f"uarm_send_{client[:8]}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    events: list[StatusEvent] = []

    def on_status(msg: String) -> None:
        try:
            event = parse_status(msg.data)
        except MessageError:
            return
        if is_tagged(event, client):
            events.append(event)

    beats: dict[str, float] = {}            # node name -> monotonic time of its heartbeat

    def on_diagnostics(msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for st in msg.status:
            beats[st.name] = now

    sub = node.create_subscription(String, SEQUENCER_STATUS, on_status, STATUS_QOS)
    node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diagnostics, STATE_LOG_QOS)
    watched: list[str] = []                 # the sequencer's node name(s)
    pub = node.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
    try:
        # -- 1. the sequencer itself, and every reader of the command topic, matched
        deadline = time.monotonic() + args.connect_timeout
        seen_at: float | None = None
        readers, stable_from = -1, 0.0
        while True:
            if stop:
                return EXIT_INTERRUPTED
            now = time.monotonic()
            if sequencer_nodes(node) and sub.get_publisher_count():
                seen_at = now if seen_at is None else seen_at
                count = len(node.get_subscriptions_info_by_topic(SEQUENCER_COMMAND))
                if count != readers or pub.get_subscription_count() < count:
                    readers, stable_from = count, now
                if now - stable_from >= STABLE_S or now - seen_at > MATCH_GRACE_S:
                    watched = [n.rsplit("/", 1)[-1] for n in sequencer_nodes(node)]
                    break
            elif now > deadline:
                domain = os.environ.get("ROS_DOMAIN_ID") or "0, unset"
                print(f"send: no sequencer: waited {args.connect_timeout:g} s for a node that "
                      f"publishes {SEQUENCER_STATUS} and subscribes {SEQUENCER_COMMAND}; is "
                      f"the graph up, on this ROS_DOMAIN_ID ({domain})?", file=sys.stderr)
                return EXIT_NO_SEQUENCER
            executor.spin_once(timeout_sec=0.02)
        # -- 2. publish until acknowledged, then follow
        msg = String(data=text)
        first = time.monotonic()
        for name in watched:                # a heartbeat not seen yet is owed from now on
            beats.setdefault(name, first)
        end = first + args.timeout
        ack_deadline = first + args.connect_timeout
        published, next_retry = 0, first
        printed: set[State] = set()
        shown = 0
        while True:
            now = time.monotonic()
            if not events and now >= next_retry:
                if now > ack_deadline:
                    print(f"send: the sequencer did not acknowledge the command: published it "
                          f"{published} time(s) over {now - first:.1f} s (client id {client}) "
                          "and saw no status of it", file=sys.stderr)
                    return EXIT_NO_SEQUENCER
                pub.publish(msg)
                next_retry = now + RETRY_S[min(published, len(RETRY_S) - 1)]
                published += 1
            executor.spin_once(timeout_sec=0.02)
            for event in events[shown:]:
                shown += 1
                if event.task is None:
                    if event.state in printed:
                        continue           # the repeat a republished duplicate brought
                    printed.add(event.state)
                print(event.to_json() if args.json else format_event(event), flush=True)
                if event.terminal:
                    return EXIT[event.state]
            if stop:
                print("send: interrupted; the command keeps running (send abort() to stop it)",
                      file=sys.stderr)
                return EXIT_INTERRUPTED
            lost = _lost(watched, beats, time.monotonic())
            if lost:
                print(f"send: the sequencer stopped: no heartbeat from node '{lost[0]}' on "
                      f"{DIAGNOSTICS} for {lost[1]:.1f} s while command (client id {client}) "
                      "ran; a motion it had started is finished or held by the controller; "
                      "start the sequencer again, then send the command again",
                      file=sys.stderr)
                return EXIT_NO_SEQUENCER
            if time.monotonic() > end:
                last = next((e for e in reversed(events) if e.task is None), None)
                state = f"; its last status: {format_event(last)}" if last else ""
                print(f"send: no end after {args.timeout:g} s (--timeout){state}; the command "
                      "may still run (send abort() to stop it)", file=sys.stderr)
                return EXIT_TIMEOUT
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for s, handler in previous.items():
            signal.signal(s, handler)
