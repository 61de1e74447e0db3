"""Running nodes: building one from the registry and a parameter file, the executor, the
clean stop on SIGINT/SIGTERM, and ``main`` of ``python -m uarm_ros.<node>``.

``python -m uarm_ros.<node> [--config FILE] [--arm FILE] [--lockstep] [--ros-args ...]``
starts one node (ros2/examples style: ``rclpy.init``, spin, then ``destroy_node`` and
``rclpy.try_shutdown``); Ctrl-C or SIGTERM stop it cleanly with exit status 0 (the node's
``on_stop`` runs first: the actuator engages the brakes), a configuration error exits 2
with a one-line message. ``--ros-args`` are rclpy's own (``-r __node:=other`` renames the
node); their ``--params-file FILE`` and ``-p [node:]name:=value`` override ``--config``,
the later winning as in rcl (:func:`ros_arg_parameters`), and are validated like any other
value. ROS arguments written before ``--ros-args`` fail with how to write them
(:func:`parse_node_args`); every node's ``--help`` shows the ROS way (:data:`ROS_ARGS_HELP`).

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

from uarm_ros.command_line import CommandLineParser
from uarm_ros.nodes.param_file import (
    DEFAULT_CONFIG,
    WILDCARD,
    ConfigError,
    declared_names,
    load_parameter_file,
    node_overrides,
)
from uarm_ros.nodes.params import ParamError, ParamSpec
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


ROS_ARGS_HELP = """\
parameters, the ROS 2 way (after --ros-args; each overrides --config, the later wins):
  -p [NODE:]NAME:=VALUE   one parameter; the value is YAML (250, [1.0, 2.0], true, text)
  --params-file FILE      a ROS 2 parameter file (sections /** and one per node)
  -r __node:=NAME         another node name
example:
  {example}
every node's parameters, units and allowed values: python -m uarm_ros.bringup --list-parameters
"""
"""The epilog of every node's ``--help`` (and bringup's), formatted with one ``example``."""

ROS_FLAGS = ("-p", "--param", "--params-file", "-r", "--remap", "--log-level", "-e", "--enclave")
"""Arguments that belong after ``--ros-args``."""


def _parser(name: str) -> argparse.ArgumentParser:
    desc = NODES[name].description if name in NODES else ""
    example = f"python -m uarm_ros.{name} --ros-args -p rate_hz:=250 --params-file my_params.yaml"
    p = CommandLineParser(prog=f"python -m uarm_ros.{name}",
                          description=f"The {name} node: {desc}. Ctrl-C stops it.",
                          epilog=ROS_ARGS_HELP.format(example=example))
    p.add_argument("--config", help=f"ROS 2 parameter file (default {DEFAULT_CONFIG})")
    p.add_argument("--arm", help="arm file for every node that has an 'arm' parameter")
    p.add_argument("--lockstep", action="store_true",
                   help="simulated time from the plant's /clock, deterministic steps")
    p.add_argument("--executor", choices=EXECUTORS, default="events")
    return p


def parse_node_args(parser: argparse.ArgumentParser, argv: Sequence[str]
                    ) -> tuple[argparse.Namespace, list[str]]:
    """(the options before ``--ros-args``, the ROS arguments from ``--ros-args`` on). ROS
    arguments written without ``--ros-args`` exit 2 saying how to write them."""
    args_in = list(argv)
    ros_args: list[str] = []
    if "--ros-args" in args_in:
        i = args_in.index("--ros-args")
        args_in, ros_args = args_in[:i], args_in[i:]
    args, extra = parser.parse_known_args(args_in)
    if extra:
        hint = ""
        first = next((i for i, a in enumerate(extra) if a in ROS_FLAGS or ":=" in a), None)
        if first is not None:
            hint = (f"; ROS 2 arguments go after --ros-args: {parser.prog} [options] --ros-args "
                    f"{' '.join(extra[first:])}")
        parser.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
    return args, ros_args


def run_node(name: str, argv: Sequence[str] | None = None) -> int:
    """``main`` of ``python -m uarm_ros.<name>``."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    args, ros_args = parse_node_args(_parser(name), sys.argv[1:] if argv is None else argv)
    try:
        cli = ros_arg_parameters(ros_args, {name: entry(name).load().PARAMS})[name]
    except (ConfigError, RegistryError) as exc:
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


def ros_arg_parameters(ros_args: Sequence[str], nodes: Mapping[str, Sequence[ParamSpec]]
                       ) -> dict[str, dict[str, Any]]:
    """The parameter values ``--ros-args`` give each of ``nodes`` (name -> its specs), in
    the order written, the later winning as in rcl: every ``--params-file FILE`` (its
    ``/**`` section and the node's, read as :func:`load_parameter_file` reads ``--config``)
    and every ``-p name:=value`` (``--param``; every node that declares ``name``) or
    ``-p node:name:=value`` (that node only). Values are YAML and validated; ConfigError
    names the argument when a file is bad, a value is refused, a name is declared by no
    node here or a ``node:`` prefix names a node that is not here."""
    import yaml

    out: dict[str, dict[str, Any]] = {n: {} for n in nodes}
    items = list(ros_args)
    for flag, arg in zip(items, items[1:], strict=False):
        if flag == "--params-file":
            sections, source = load_parameter_file(arg), arg
        elif flag in ("-p", "--param"):
            source = f"--ros-args -p {arg}"
            key, sep, text = arg.partition(":=")
            node, _, key = key.rpartition(":")
            if not sep or not key:
                raise ConfigError(f"{source}; expected name:=value or node:name:=value")
            if node and node not in nodes:
                raise ConfigError(f"{source}: no node {node!r} here; here: {', '.join(nodes)}")
            if not node and not any(key in declared_names(s) for s in nodes.values()):
                raise ConfigError(f"{source}: no node here declares {key!r}; {_declared(nodes)}")
            try:
                value = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ConfigError(f"{source}: not a YAML value ({exc})") from None
            sections = {node or WILDCARD: {key: value}}
        else:
            continue
        for name, specs in nodes.items():
            out[name].update(node_overrides(sections, name, specs, source=source))
    return out


def _declared(nodes: Mapping[str, Sequence[ParamSpec]]) -> str:
    """Where a user finds the parameters the ``nodes`` declare."""
    if len(nodes) == 1:
        [(name, specs)] = nodes.items()
        return f"{name} declares {sorted(declared_names(specs))}"
    return "python -m uarm_ros.bringup --list-parameters lists them"


def exit_code_main(name: str) -> Callable[[], None]:
    """A ``main()`` for ``python -m uarm_ros.<name>`` modules."""

    def main() -> None:
        raise SystemExit(run_node(name))

    return main
