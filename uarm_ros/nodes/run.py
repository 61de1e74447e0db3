"""Running nodes: building one from the registry and a parameter file, the executor, the
clean stop on SIGINT/SIGTERM, and ``main`` of ``python -m uarm_ros.<node>``.

``python -m uarm_ros.<node> [--config FILE] [--arm FILE] [--lockstep] [--ros-args ...]``
starts one node (ros2/examples style: ``rclpy.init``, spin, then ``destroy_node`` and
``rclpy.try_shutdown``); Ctrl-C or SIGTERM stop it cleanly with exit status 0 (the node's
``on_stop`` runs first: the actuator engages the brakes), a configuration error exits 2
with a one-line message. ``--ros-args`` are rclpy's own (``-r __node:=other`` renames the
node); their ``-p name:=value`` pairs override the parameter file and are validated like
any other value.

Executors: the EventsExecutor (rclpy.experimental) by default, 2-5x cheaper per callback
than the SingleThreadedExecutor. Python signal handlers only set a flag;
:func:`spin_until` checks it every ``slice_s`` (0.1 s).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from types import FrameType
from typing import Any

from uarm_ros.nodes.param_file import DEFAULT_CONFIG, ConfigError, load_parameter_file, node_overrides
from uarm_ros.nodes.params import ParamError
from uarm_ros.nodes.registry import NODES, NodeEntry, RegistryError, entry

EXECUTORS = ("events", "single")
"""Executors offered on the command line (make_executor also builds "multi", which
bench/bench_graph.py measured unusable here: its nodes reach < 10 % of their rates)."""


def make_executor(context: Any, kind: str = "events") -> Any:
    """An executor of ``kind``: events (EventsExecutor), single (SingleThreadedExecutor),
    multi (MultiThreadedExecutor, 2 threads)."""
    if kind == "events":
        import rclpy.experimental

        return rclpy.experimental.EventsExecutor(context=context)
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=2, context=context)
    raise ValueError(f"executor {kind!r}; allowed: {', '.join(EXECUTORS)}")


def spin_until(executor: Any, done: Callable[[], bool], timeout: float | None = None,
               slice_s: float = 0.1) -> bool:
    """Spin until ``done()`` or ``timeout`` s; the last ``done()``.

    ``done()`` is checked every ``slice_s`` of wall time: between slices of
    ``spin_until_future_complete`` when the executor is idle, and by a steady-clock timer on
    one of the executor's nodes while it is busy (the EventsExecutor does not return at the
    end of a slice while events keep coming; completing the future stops it)."""
    from rclpy.clock import Clock, ClockType
    from rclpy.task import Future

    stop: Future = Future()
    deadline = None if timeout is None else time.monotonic() + timeout

    def check() -> None:
        if not stop.done() and (done() or (deadline is not None
                                           and time.monotonic() >= deadline)):
            stop.set_result(True)

    nodes = list(executor.get_nodes())
    host = nodes[0] if nodes else None
    timer = None
    if host is not None:
        timer = host.create_timer(slice_s, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        while not stop.done():
            check()
            if stop.done():
                break
            executor.spin_until_future_complete(stop, timeout_sec=slice_s)
    finally:
        if timer is not None and host is not None:
            host.destroy_timer(timer)
    return done()


class StopSignals:
    """SIGINT and SIGTERM set ``received`` (the signal names) instead of raising; the
    previous handlers come back on :meth:`restore`."""

    def __init__(self) -> None:
        self.received: list[str] = []
        self._previous = {s: signal.signal(s, self._on_signal)
                          for s in (signal.SIGINT, signal.SIGTERM)}

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.received.append(signal.Signals(signum).name)

    def __bool__(self) -> bool:
        return bool(self.received)

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def node_entry(name: str, node_classes: Mapping[str, str] | None = None) -> NodeEntry:
    """The registry entry of ``name``, or the class a config's ``node_classes`` names."""
    if node_classes and name in node_classes:
        return NodeEntry(name, node_classes[name], "from the config's node_classes")
    return entry(name)


def build_node(name: str, *, context: Any, config: str | None = None, arm: str | None = None,
               lockstep: bool = False, overrides: Mapping[str, Any] | None = None,
               node_classes: Mapping[str, str] | None = None,
               sections: Mapping[str, Mapping[str, Any]] | None = None, bus: Any = None) -> Any:
    """A node of the registry with its parameters from ``config`` (default
    ``config/uarm.yaml``), ``arm`` for every node declaring one, then ``overrides``;
    ``bus``: the process's :class:`~uarm_ros.nodes.local_bus.LocalBus`, if any."""
    cls = node_entry(name, node_classes).load()
    path = str(config or DEFAULT_CONFIG)
    if sections is None:
        sections = load_parameter_file(path)
    replaced = bool(node_classes) and name in (node_classes or {})
    values = node_overrides(sections, name, cls.PARAMS, source=path, strict=not replaced)
    declared = {s.name for s in cls.PARAMS}
    if arm is not None and "arm" in declared:
        values["arm"] = arm
    values.update(overrides or {})
    return cls(context=context, overrides=values, lockstep=lockstep, bus=bus)


def _parser(name: str) -> argparse.ArgumentParser:
    desc = NODES[name].description if name in NODES else ""
    p = argparse.ArgumentParser(prog=f"python -m uarm_ros.{name}",
                                description=f"The {name} node: {desc}. Ctrl-C stops it.")
    p.add_argument("--config", help=f"ROS 2 parameter file (default {DEFAULT_CONFIG})")
    p.add_argument("--arm", help="arm file for every node that has an 'arm' parameter")
    p.add_argument("--lockstep", action="store_true",
                   help="simulated time from the plant's /clock, deterministic steps")
    p.add_argument("--executor", choices=EXECUTORS, default="events")
    return p


def run_node(name: str, argv: Sequence[str] | None = None) -> int:
    """``main`` of ``python -m uarm_ros.<name>``."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    args_in = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in args_in:
        i = args_in.index("--ros-args")
        args_in, ros_args = args_in[:i], args_in[i:]
    args = _parser(name).parse_args(args_in)
    try:
        cli = ros_arg_parameters(ros_args)
    except ConfigError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    stop = StopSignals()
    context = rclpy.Context()
    rclpy.init(args=[f"uarm_ros.{name}", *ros_args], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    try:
        try:
            node = build_node(name, context=context, config=args.config, arm=args.arm,
                              lockstep=args.lockstep, overrides=cli)
        except (ConfigError, ParamError, RegistryError) as exc:
            print(f"{name}: {exc}", file=sys.stderr)
            return 2
        except Exception as exc:  # rclpy's InvalidParameterValueException and the like
            if type(exc).__name__.startswith("InvalidParameter"):
                print(f"{name}: {exc}", file=sys.stderr)
                return 2
            raise
        executor = make_executor(context, args.executor)
        executor.add_node(node)
        spin_until(executor, lambda: bool(stop))
        node.stop()
        spin_until(executor, lambda: False, timeout=0.2)     # deliver the last messages
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown(context=context)
        stop.restore()


def ros_arg_parameters(ros_args: Sequence[str]) -> dict[str, Any]:
    """The ``-p name:=value`` (``--param``) pairs of ``--ros-args``, values read as YAML
    (they override the parameter file, as on the ROS 2 command line)."""
    import yaml

    out: dict[str, Any] = {}
    items = list(ros_args)
    for i, item in enumerate(items):
        if item in ("-p", "--param") and i + 1 < len(items):
            key, sep, text = items[i + 1].partition(":=")
            if not sep:
                raise ConfigError(f"--ros-args -p {items[i + 1]!r}; expected name:=value")
            try:
                out[key.split(".")[-1] if key.startswith("__") else key] = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ConfigError(f"--ros-args -p {items[i + 1]!r}: {exc}") from None
    return out


def exit_code_main(name: str) -> Callable[[], None]:
    """A ``main()`` for ``python -m uarm_ros.<name>`` modules."""

    def main() -> None:
        raise SystemExit(run_node(name))

    return main
