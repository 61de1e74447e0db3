"""``python -m uarm_ros.bringup``: the whole graph, in one process or one process per node.

::

    python -m uarm_ros.bringup [--config FILE] [--arm FILE] [--lockstep] [--processes]
                               [--nodes plant,encoder,...] [--record DIR [--storage mcap]]
                               [--duration S] [--executor events|single]
                               [--list-parameters] [--ros-args -p [node:]name:=value ...]

- The nodes are the config's ``bringup.nodes`` (default: every registered node), in that
  order. ``node_classes`` (``["controller=my_pkg.mod:MyController"]``) in the same section
  replaces a class; a class that cannot be loaded is an error (exit 2, naming it).
- One process (default): every node on one executor (:class:`Graph`); the EventsExecutor
  unless ``--executor`` says otherwise.
- ``--processes``: one child per node, ``python -m uarm_ros.bringup --only NAME`` with the
  same options, each in its own process group; what a child would refuse at its start (its
  parameters from the config, its arm file) is checked once before any starts (exit 2, one
  line); SIGINT/SIGTERM stop every child (SIGTERM: one still starting up stops at once),
  which stops cleanly; a child that has not exited within 10 s first prints every thread's
  stack (SIGUSR1, :mod:`faulthandler`: where it hangs), then is killed; a child exiting
  ends the graph (exit 2 if it refused its configuration, else 1).
- ``--lockstep``: the plant owns ``/clock`` and waits, before tick 0, for every other node
  started (its ``lockstep_expect``); :mod:`uarm_ros.lockstep` is the protocol.
- ``--record DIR``: record ``/uarm/*`` into a bag (in process, or as a child running
  ``uarm_ros.record``); the bag is closed on the way out.
- ``--duration S``: stop by itself after S seconds (lockstep in one process: simulated
  seconds of the plant; otherwise wall seconds).
- ``--ros-args``: ``--params-file FILE`` and ``-p name:=value`` (every node that declares
  it) or ``-p node:name:=value`` override the config, the later winning
  (:func:`~uarm_ros.nodes.run.ros_arg_parameters`); ``--processes`` passes them to each child.
- Ctrl-C (SIGINT) or SIGTERM: the nodes stop (the actuator sends every brake engaged and
  zero torque, the plant powers off with its brakes engaged), the bag is closed, exit 0.
"""

from __future__ import annotations

import argparse
import faulthandler
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from uarm_ros.command_line import CommandLineParser
from uarm_ros.nodes.param_file import DEFAULT_CONFIG, ConfigError, load_parameter_file, node_overrides
from uarm_ros.nodes.params import ParamError, spec_table_markdown
from uarm_ros.nodes.registry import NODES, RegistryError
from uarm_ros.nodes.run import (
    EXECUTORS,
    ROS_ARGS_HELP,
    StopSignals,
    build_node,
    make_executor,
    node_entry,
    parse_node_args,
    ros_arg_parameters,
)
from uarm_ros.nodes.run import spin_until as _spin_until

BRINGUP_KEYS = ("nodes", "node_classes")
CHILD_STOP_TIMEOUT_S = 10.0
STACK_DUMP_S = 1.0
"""How long a child that did not stop has to print its stacks before SIGKILL."""


def bringup_section(sections: Mapping[str, Mapping[str, Any]], source: str
                    ) -> tuple[list[str], dict[str, str]]:
    """(node names, node_classes) from a config's ``bringup`` section."""
    sec = dict(sections.get("bringup", {}))
    unknown = sorted(set(sec) - set(BRINGUP_KEYS))
    if unknown:
        raise ConfigError(f"{source}: bringup: unknown key(s) {unknown}; allowed: {list(BRINGUP_KEYS)}")
    names = sec.get("nodes", list(NODES))
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"{source}: bringup.nodes: expected a list of node names")
    classes: dict[str, str] = {}
    for item in sec.get("node_classes", []) or []:
        name, sep, target = str(item).partition("=")
        if not sep or ":" not in target:
            raise ConfigError(f"{source}: bringup.node_classes: {item!r}; expected "
                              "'name=module:Class'")
        classes[name.strip()] = target.strip()
    return names, classes


def lockstep_members(names: Sequence[str], node_classes: Mapping[str, str] | None = None
                     ) -> list[str]:
    """The nodes of ``names`` the plant waits for in lockstep: all but the plant and the
    nodes that never take part (a class with ``LOCKSTEP_MEMBER = False``: ``markers``)."""
    out = []
    for name in names:
        if name == "plant":
            continue
        try:
            member = getattr(node_entry(name, node_classes).load(), "LOCKSTEP_MEMBER", True)
        except RegistryError:
            member = True                  # build_node reports the missing class
        if member:
            out.append(name)
    return out


class Graph:
    """Nodes of the graph on one executor in this process (bringup's default, and tests').

    ``names``: the nodes to start (default: the config's ``bringup.nodes``);
    ``overrides``: per node parameter values on top of the config;
    ``node_classes``: name -> ``"module:Class"`` replacing the registry's class;
    ``expect``: in lockstep, the nodes the plant waits for (default: the others started);
    ``local_delivery``: the nodes hand their state messages to each other in process
    (:mod:`uarm_ros.nodes.local_bus`; DDS still carries them to every other reader).
    """

    def __init__(self, names: Sequence[str] | None = None, *, config: str | None = None,
                 arm: str | None = None, lockstep: bool = False, executor: str = "events",
                 overrides: Mapping[str, Mapping[str, Any]] | None = None,
                 node_classes: Mapping[str, str] | None = None, context: Any = None,
                 expect: Sequence[str] | None = None, record: str | None = None,
                 storage: str = "mcap", log: Callable[[str], None] | None = None,
                 local_delivery: bool = True) -> None:
        import rclpy

        from uarm_ros.nodes.local_bus import LocalBus

        self.config = str(config or DEFAULT_CONFIG)
        self.sections = load_parameter_file(self.config)
        cfg_names, cfg_classes = bringup_section(self.sections, self.config)
        self.node_classes = {**cfg_classes, **(node_classes or {})}
        self.log = log or (lambda line: None)
        self.arm, self.lockstep = arm, lockstep
        self.overrides = {k: dict(v) for k, v in (overrides or {}).items()}
        self.names = list(cfg_names if names is None else names)
        self.expect = list(expect) if expect is not None else \
            lockstep_members(self.names, self.node_classes)
        self._own_context = context is None
        if context is None:
            context = rclpy.Context()
            rclpy.init(context=context)
        self.context = context
        self.executor = make_executor(context, executor)
        self.bus = LocalBus() if local_delivery else None
        self.nodes: dict[str, Any] = {}
        self.recorder: Any = None
        self.writer: Any = None
        self._rec_node: Any = None
        self.report: dict[str, Any] = {}
        try:
            for name in self.names:
                self.add(name)
            if record:
                self._start_recorder(record, storage)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ nodes
    def add(self, name: str, **overrides: Any) -> Any:
        """Start node ``name`` (again, after :meth:`remove`)."""
        if name in self.nodes:
            raise ValueError(f"{name} is running already")
        values = dict(self.overrides.get(name, {}))
        values.update(overrides)
        if name == "plant" and self.lockstep and "lockstep_expect" not in values:
            values["lockstep_expect"] = ",".join(n for n in self.expect if n != "plant")
        node = build_node(name, context=self.context, config=self.config, arm=self.arm,
                          lockstep=self.lockstep, overrides=values,
                          node_classes=self.node_classes, sections=self.sections, bus=self.bus)
        self.nodes[name] = node
        self.executor.add_node(node)
        return node

    def remove(self, name: str, stop: bool = True) -> None:
        """Destroy node ``name``: stopped first (its on_stop: the actuator's safe command),
        or with ``stop=False`` as a SIGKILL leaves it (:meth:`UarmNode.abandon`: no on_stop)."""
        node = self.nodes.pop(name)
        if stop:
            node.stop()
        elif hasattr(node, "abandon"):
            node.abandon()
        self.executor.remove_node(node)
        node.destroy_node()

    def __getitem__(self, name: str) -> Any:
        return self.nodes[name]

    @property
    def plant_node(self) -> Any:
        """The plant node (``.simulator`` is its simulated arm, ``.sim_time`` its time)."""
        return self.nodes["plant"]

    def _start_recorder(self, directory: str, storage: str) -> None:
        from rclpy.node import Node
        from rclpy.parameter import Parameter

        from uarm_ros.recording.bagfile import BagWriter
        from uarm_ros.recording.recorder import DEFAULT_PATTERNS, SPLIT_BYTES, SPLIT_S, TopicRecorder

        self.writer = BagWriter(directory, storage, max_duration_s=SPLIT_S,
                                max_size_bytes=SPLIT_BYTES)
        self._rec_node = Node("uarm_bringup_recorder", context=self.context,
                              parameter_overrides=[Parameter("use_sim_time", value=self.lockstep)])
        self.executor.add_node(self._rec_node)
        self.recorder = TopicRecorder(self._rec_node, self.writer, DEFAULT_PATTERNS,
                                      on_event=self.log)

    # ------------------------------------------------------------ spinning
    def spin_until(self, done: Callable[[], bool], timeout: float | None = None) -> bool:
        """Spin until ``done()`` (checked every 20 ms of wall time) or ``timeout`` s."""
        return _spin_until(self.executor, done, timeout, slice_s=0.02)

    def spin_for(self, seconds: float) -> None:
        _spin_until(self.executor, lambda: False, timeout=seconds, slice_s=0.02)

    # ------------------------------------------------------------ stopping
    def close(self) -> dict[str, Any]:
        """Stop every node (the plant last, once it has the actuator's safe command), close
        the bag, destroy the nodes; a report of the final command (idempotent)."""
        if self.report or not hasattr(self, "nodes"):
            return self.report
        plant = self.nodes.get("plant")
        actuator = self.nodes.get("actuator")
        for name in reversed(list(self.nodes)):
            if name != "plant":
                self.nodes[name].stop()
        report: dict[str, Any] = {}
        if actuator is not None:
            report["actuator_brakes"] = bool(actuator.last_brakes[actuator.passive].all())
            report["actuator_torque_zero"] = bool((actuator.last_tau == 0).all())
        if plant is not None:
            if not self.lockstep and actuator is not None:
                def safe() -> bool:
                    cmd = plant.actuation.latest
                    return cmd is not None and bool(cmd.brakes[plant.passive].all()) and \
                        bool((cmd.tau == 0).all())
                _spin_until(self.executor, safe, timeout=1.0, slice_s=0.02)
            else:
                _spin_until(self.executor, lambda: False, timeout=0.05, slice_s=0.02)
            plant.stop()
            report["plant_brakes"] = bool(plant.command.brakes[plant.passive].all())
            report["plant_torque_zero"] = bool((plant.command.tau == 0).all())
            report["sim_time_s"] = plant.sim_time
        if self.recorder is not None:
            from uarm_ros.recording.recorder import drain

            drain(self.executor, lambda: self.writer.total, budget=1.0)
            self.recorder.close()
            self.writer.close()
            report["bag_messages"] = self.writer.total
        for name in list(self.nodes):
            self.remove(name, stop=False)
        if self._rec_node is not None:
            self._rec_node.destroy_node()
        self.executor.shutdown()
        if self._own_context:
            import rclpy

            rclpy.try_shutdown(context=self.context)
        self.report = report or {"stopped": True}
        return self.report

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------- command line
def _parser() -> argparse.ArgumentParser:
    example = ("python -m uarm_ros.bringup --lockstep --ros-args -p controller:rate_hz:=250 "
               "--params-file my_params.yaml")
    p = CommandLineParser(prog="python -m uarm_ros.bringup",
                          description="Start the UARM graph (Chimera's modules as ROS 2 "
                                      "nodes). Ctrl-C stops it cleanly.",
                          epilog=ROS_ARGS_HELP.format(example=example))
    p.add_argument("--config", help=f"ROS 2 parameter file (default {DEFAULT_CONFIG})")
    p.add_argument("--arm", help="arm file for every node that has an 'arm' parameter")
    p.add_argument("--lockstep", action="store_true",
                   help="simulated time from the plant's /clock, deterministic and faster "
                        "than real time")
    p.add_argument("--processes", action="store_true", help="one process per node")
    p.add_argument("--nodes", help="comma-separated nodes to start (default: the config's)")
    p.add_argument("--record", metavar="DIR", help="record /uarm/* into a bag at DIR")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--duration", type=float, metavar="S",
                   help="stop after S seconds (simulated in lockstep in one process)")
    p.add_argument("--executor", choices=EXECUTORS, default="events")
    p.add_argument("--list-parameters", action="store_true",
                   help="print every node's parameters as a Markdown table and exit")
    p.add_argument("--only", help=argparse.SUPPRESS)
    p.add_argument("--expect", help=argparse.SUPPRESS)
    return p


def preflight(config: str, sections: Mapping[str, Mapping[str, Any]], names: Sequence[str],
              classes: Mapping[str, str], arm: str | None) -> None:
    """What each node would refuse at its start, checked here once: its parameters from the
    config (types, ranges) and its arm file. ConfigError with the reason."""
    from uarm_ros.nodes.common import load_arm

    for name in names:
        cls = node_entry(name, classes).load()
        values = node_overrides(sections, name, cls.PARAMS, source=config,
                                strict=name not in classes)
        specs = {spec.name: spec for spec in cls.PARAMS}
        if "arm" in specs:
            load_arm(str(arm or values.get("arm", specs["arm"].default)))


def parameter_table(names: Sequence[str] | None = None) -> str:
    """Every registered node's parameters (Markdown; for the README)."""
    rows: list[tuple[str, Any]] = []
    for name in names or list(NODES):
        rows.extend((name, spec) for spec in NODES[name].load().PARAMS)
    return spec_table_markdown(rows)


def main(argv: Sequence[str] | None = None) -> int:
    args, ros_args = parse_node_args(_parser(), sys.argv[1:] if argv is None else argv)
    if args.list_parameters:
        print(parameter_table())
        return 0
    if args.duration is not None and not args.duration > 0:
        print(f"bringup: --duration {args.duration}: must be > 0 s", file=sys.stderr)
        return 2
    try:
        config = str(args.config or DEFAULT_CONFIG)
        sections = load_parameter_file(config)
        cfg_names, classes = bringup_section(sections, config)
        names = [n.strip() for n in args.nodes.split(",")] if args.nodes else cfg_names
        for n in names:
            if n not in NODES and n not in classes:
                raise ConfigError(f"--nodes: no node {n!r}; registered: {list(NODES)}")
            node_entry(n, classes).load()           # RegistryError: which, and why
        only = [args.only] if args.only else names
        # checked against the whole graph here; with --processes each child applies its own
        overrides = ros_arg_parameters(ros_args, {n: node_entry(n, classes).load().PARAMS
                                                  for n in names}) if ros_args else {}
        if args.processes and not args.only:
            preflight(config, sections, names, classes, args.arm)
    except (ConfigError, RegistryError) as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        return 2
    if args.processes and not args.only:
        return _run_processes(args, names, ros_args, classes)
    if args.only:                     # a child: SIGUSR1 prints its threads' stacks
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    expect = ([n for n in args.expect.split(",") if n] if args.expect is not None
              else lockstep_members(names, classes))
    return _run_in_process(args, only, expect, overrides)


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _run_in_process(args: argparse.Namespace, names: list[str], expect: list[str],
                    overrides: Mapping[str, Mapping[str, Any]]) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = StopSignals()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    graph = None
    try:
        try:
            graph = Graph(names, config=args.config, arm=args.arm, lockstep=args.lockstep,
                          executor=args.executor, context=context, expect=expect,
                          overrides=overrides,
                          record=None if args.only else args.record, storage=args.storage,
                          log=_say)
        except (ConfigError, ParamError, RegistryError) as exc:
            print(f"bringup: {exc}", file=sys.stderr)
            return 2
        except Exception as exc:
            if type(exc).__name__.startswith("InvalidParameter") or \
                    type(exc).__name__ == "BagError":
                print(f"bringup: {exc}", file=sys.stderr)
                return 2
            raise
        mode = "lockstep" if args.lockstep else "real time"
        _say(f"bringup: {', '.join(graph.nodes)} running ({mode}, one process); Ctrl-C to stop")
        start = time.monotonic()
        if args.duration is not None and args.lockstep and "plant" in graph.nodes:
            plant = graph.plant_node

            def done() -> bool:
                return bool(stop) or plant.sim_time >= args.duration
        elif args.duration is not None:
            def done() -> bool:
                return bool(stop) or time.monotonic() - start >= args.duration
        else:
            def done() -> bool:
                return bool(stop)
        graph.spin_until(done)
        report = graph.close()
        why = stop.received[0] if stop.received else "duration"
        _say(f"bringup: stopped ({why}): " + ", ".join(f"{k}={v}" for k, v in report.items()))
        return 0
    finally:
        if graph is not None:
            graph.close()
        rclpy.try_shutdown(context=context)
        stop.restore()


def _run_processes(args: argparse.Namespace, names: list[str], ros_args: list[str],
                   classes: Mapping[str, str] | None = None) -> int:
    stop = StopSignals()
    base = [sys.executable, "-m", "uarm_ros.bringup"]
    common: list[str] = []
    for flag in ("config", "arm", "executor"):
        value = getattr(args, flag)
        if value is not None:
            common += [f"--{flag}", str(value)]
    if args.lockstep:
        common.append("--lockstep")
    common += ["--nodes", ",".join(names), "--expect", ",".join(lockstep_members(names, classes))]
    children: dict[str, subprocess.Popen[bytes]] = {}
    try:
        for name in names:
            children[name] = subprocess.Popen([*base, *common, "--only", name, *ros_args],
                                              start_new_session=True)
        if args.record:
            rec = [sys.executable, "-m", "uarm_ros.record", args.record, "--storage", args.storage]
            if args.lockstep:
                rec.append("--use-sim-time")
            children["record"] = subprocess.Popen(rec, start_new_session=True)
        _say(f"bringup: {', '.join(f'{n} (pid {p.pid})' for n, p in children.items())} running "
             f"({'lockstep' if args.lockstep else 'real time'}, one process each); Ctrl-C to stop")
        start = time.monotonic()
        failed = ""
        refused = False
        while not stop:
            if args.duration is not None and time.monotonic() - start >= args.duration:
                break
            dead = [(n, p.returncode) for n, p in children.items() if p.poll() is not None]
            if dead:
                failed = ", ".join(f"{n} exited with {rc}" for n, rc in dead)
                refused = any(rc == 2 for _, rc in dead)
                _say(f"bringup: {failed}; stopping the others")
                break
            time.sleep(0.1)   # the supervisor's poll period (no ROS here)
        codes = _stop_children(children)
        why = stop.received[0] if stop.received else ("a child failed" if failed else "duration")
        _say(f"bringup: stopped ({why}): " + ", ".join(f"{n}={c}" for n, c in codes.items()))
        if failed:
            return 2 if refused else 1
        return 0 if all(c == 0 for c in codes.values()) else 1
    finally:
        _stop_children(children)
        stop.restore()


def _stop_children(children: Mapping[str, subprocess.Popen[bytes]]) -> dict[str, int]:
    for p in children.values():
        if p.poll() is None:
            try:     # SIGTERM: a child still starting up stops at once, without a traceback
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + CHILD_STOP_TIMEOUT_S
    codes: dict[str, int] = {}
    for name, p in children.items():
        try:
            codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _say(f"bringup: {name} (pid {p.pid}) did not stop within {CHILD_STOP_TIMEOUT_S:g} s "
                 "of SIGTERM: its threads' stacks follow on its stderr; killing it")
            try:
                os.kill(p.pid, signal.SIGUSR1)
                p.wait(timeout=STACK_DUMP_S)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            codes[name] = p.wait()
    return codes
