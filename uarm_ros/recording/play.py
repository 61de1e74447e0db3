"""``bag play``: replay a bag onto the graph with its timing (the ``ros2 bag play`` role).

``python -m uarm_ros.bag play BAG [--rate X] [--topics T ...] [--clock [HZ]] [--delay S]
[--wait-for-subscribers]``

- Each message is published raw (its recorded CDR bytes, never deserialised) at its
  recorded receive time, scaled by ``--rate`` (2 = twice as fast), from the first message
  of the bag.
- Publishers are reliable with a keep-last history of 1000, so a reader that keeps up gets
  every message (a state topic's keep-last 1 would drop samples a reader has not
  acknowledged yet); latched and status topics stay transient-local (:func:`_qos`).
- ``--clock [HZ]``: publish ``/clock`` (rosgraph_msgs/Clock, default 40 Hz, as ``ros2 bag
  play --clock``) with the bag's time as it plays, for nodes with ``use_sim_time``; a
  ``/clock`` recorded in the bag is then not replayed.
- ``--wait-for-subscribers``: start only once every played topic has a matched subscriber
  (at most ``--wait-timeout`` s), e.g. a recorder that discovers topics as they appear.
- Ctrl-C (SIGINT) or SIGTERM stops it; it says how many messages it played.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from uarm_msgs_py.names import CLOCK
from uarm_ros.recording.bagfile import BagError, open_reader

DEPTH = 1000
DEFAULT_CLOCK_HZ = 40.0


def add_play_parser(sub: Any) -> None:
    play = sub.add_parser(
        "play", help="replay a bag onto the graph with its timing (ros2 bag play)",
        description="Publish a bag's messages with their recorded timing. Example: "
                    "python -m uarm_ros.bag play bags/run1 --rate 2 --topics "
                    "/uarm/joint_states --clock")
    play.add_argument("dir")
    play.add_argument("--rate", type=float, default=1.0, metavar="X",
                      help="playback speed: 2 plays twice as fast (default 1)")
    play.add_argument("--topics", nargs="+", metavar="TOPIC",
                      help="play only these topics (default: every topic)")
    play.add_argument("--clock", type=float, nargs="?", const=DEFAULT_CLOCK_HZ, default=None,
                      metavar="HZ", help=f"publish /clock at HZ (default {DEFAULT_CLOCK_HZ:g} "
                                         "when given without a value)")
    play.add_argument("--delay", type=float, default=0.0, metavar="S",
                      help="wait S seconds (wall) after creating the publishers (default 0)")
    play.add_argument("--wait-for-subscribers", action="store_true",
                      help="start once every played topic (and /clock with --clock) has a "
                           "subscriber")
    play.add_argument("--wait-timeout", type=float, default=10.0, metavar="S",
                      help="... for at most S seconds (default 10)")


def _qos(conn: Any) -> Any:
    """Reliable, keep-last 1000; transient-local for the graph's latched and status topics
    (its table, :data:`uarm_msgs_py.names.TOPICS`: a lockstep run offers its state topics
    transient-local too, which a replay must not latch), for other topics as recorded."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from uarm_msgs_py.names import topic

    try:
        latched = topic(conn.topic).qos in ("latched", "status")
    except KeyError:
        offered = list(getattr(conn.ext, "offered_qos_profiles", None) or [])
        latched = bool(offered) and all(
            int(q.durability) == int(DurabilityPolicy.TRANSIENT_LOCAL) for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def _check(args: argparse.Namespace) -> str | None:
    import math

    if not (math.isfinite(args.rate) and args.rate > 0):
        return f"--rate {args.rate}: must be > 0"
    if args.clock is not None and not (math.isfinite(args.clock) and args.clock > 0):
        return f"--clock {args.clock}: the frequency must be > 0 Hz"
    if not (math.isfinite(args.delay) and args.delay >= 0):
        return f"--delay {args.delay}: must be >= 0 s"
    if not (math.isfinite(args.wait_timeout) and args.wait_timeout > 0):
        return f"--wait-timeout {args.wait_timeout}: must be > 0 s"
    return None


def play_main(args: argparse.Namespace) -> int:
    """``bag play`` (module docstring); 0 when played (or stopped), 2 on bad input."""
    why = _check(args)
    if why:
        print(f"bag play: {why}", file=sys.stderr)
        return 2
    reader = open_reader(args.dir)
    try:
        return _play(args, reader)
    finally:
        reader.close()


def _play(args: argparse.Namespace, reader: Any) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from uarm_msgs_py.convert import clock_to_msg, stamp_from_ns
    from uarm_msgs_py.qos import CLOCK_QOS
    from uarm_ros.nodes.run import StopSignals
    from uarm_ros.recording.recorder import message_class

    in_bag = {c.topic for c in reader.connections}
    if args.topics:
        missing = sorted(set(args.topics) - in_bag)
        if missing:
            raise BagError(f"--topics: {missing} not in the bag; it has {sorted(in_bag)}")
    conns = [c for c in reader.connections
             if (not args.topics or c.topic in args.topics)
             and not (args.clock is not None and c.topic == CLOCK)]
    classes = {}
    for c in conns:
        cls = message_class(c.msgtype)
        if cls is None:
            print(f"bag play: skipping {c.topic}: no Python package for {c.msgtype}",
                  file=sys.stderr)
            continue
        classes[c.topic] = (cls, c)
    conns = [c for c in conns if c.topic in classes]
    total = sum(c.msgcount for c in conns)
    stop = StopSignals()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("uarm_bag_player", context=context)
    played: dict[str, int] = {t: 0 for t in classes}
    try:
        pubs = {t: node.create_publisher(cls, t, _qos(c)) for t, (cls, c) in classes.items()}
        clock_pub = node.create_publisher(Clock, CLOCK, CLOCK_QOS) if args.clock else None
        if args.wait_for_subscribers:
            deadline = time.monotonic() + args.wait_timeout
            waited = dict(pubs) if clock_pub is None else {**pubs, CLOCK: clock_pub}
            while not stop and any(p.get_subscription_count() == 0 for p in waited.values()):
                if time.monotonic() > deadline:
                    lonely = sorted(t for t, p in waited.items() if p.get_subscription_count() == 0)
                    print(f"bag play: no subscriber for {lonely} after {args.wait_timeout:g} s; "
                          "playing anyway", file=sys.stderr)
                    break
                time.sleep(0.02)
        end = time.monotonic() + args.delay
        while not stop and time.monotonic() < end:
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
        start_ns = reader.start_time
        wall0 = time.monotonic()
        rate = args.rate
        clock_period = 1.0 / args.clock if args.clock else None
        next_clock = wall0
        clock_msg = Clock()
        tty = sys.stderr.isatty()
        shown = wall0
        print(f"bag play: {args.dir}: {total} messages on {len(pubs)} topic(s) at rate "
              f"{rate:g}" + (f", /clock at {args.clock:g} Hz" if clock_pub else ""),
              file=sys.stderr, flush=True)

        def publish_clock(now: float) -> None:
            nonlocal next_clock
            if clock_pub is not None and now >= next_clock:
                ns = start_ns + round((now - wall0) * rate * 1e9)
                clock_pub.publish(clock_to_msg(stamp_from_ns(max(ns, 0)), clock_msg))
                assert clock_period is not None
                next_clock += clock_period * max(1, int((now - next_clock) / clock_period) + 1)

        for conn, t_ns, raw in reader.messages(connections=conns):
            due = wall0 + (t_ns - start_ns) * 1e-9 / rate
            while not stop:
                now = time.monotonic()
                publish_clock(now)
                if now >= due:
                    break
                wake = due if clock_pub is None else min(due, next_clock)
                time.sleep(min(0.05, max(0.0, wake - now)))
            if stop:
                break
            pubs[conn.topic].publish(bytes(raw))
            played[conn.topic] += 1
            if tty and time.monotonic() - shown >= 0.25:
                shown = time.monotonic()
                print(f"\r\033[Kplayed {sum(played.values())}/{total}, bag time "
                      f"{(t_ns - start_ns) * 1e-9:.2f} s", end="", file=sys.stderr, flush=True)
        if tty:
            print(file=sys.stderr)
        _linger(pubs, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop.restore()
    why = f" (stopped: {stop.received[0]})" if stop else ""
    print(f"bag play: played {sum(played.values())} of {total} messages{why}", file=sys.stderr)
    for t in sorted(played):
        print(f"  {t}: {played[t]}", file=sys.stderr)
    return 0


def _linger(pubs: dict[str, Any], stop: Any, timeout: float = 5.0) -> None:
    """Wait until every reliable subscriber acknowledged what was published (or timeout),
    so that the last messages are not lost when the process exits."""
    from rclpy.duration import Duration

    for pub in pubs.values():
        if stop:
            return
        try:
            pub.wait_for_all_acked(Duration(seconds=timeout))
        except Exception:  # noqa: BLE001 - best effort: an RMW without acknowledgements
            return
