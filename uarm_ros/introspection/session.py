"""What every introspection tool needs: a hidden node on its own context, spinning until a
condition or a Ctrl-C, and messages as plain data (dicts, lists, numbers) for YAML."""

from __future__ import annotations

import array
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from uarm_ros.nodes.run import StopSignals, make_executor, spin_until


class ToolError(RuntimeError):
    """What a tool cannot do; the message is the line the user sees (exit status 1)."""


@dataclass
class Session:
    """A hidden node (its name starts with ``_``) and its executor; ``stop`` is set by
    Ctrl-C or SIGTERM."""

    node: Any
    executor: Any
    stop: StopSignals

    def spin_until(self, done: Callable[[], bool], timeout: float | None = None) -> bool:
        """Spin until ``done()``, a stop signal or ``timeout`` s; ``done()`` at the end."""
        spin_until(self.executor, lambda: bool(self.stop) or done(), timeout, slice_s=0.05)
        return done()

    def discover(self, most: float, settle: float = 0.5) -> list[tuple[str, list[str]]]:
        """The graph's topics and types once discovery has settled: other nodes seen and
        the topics unchanged for ``settle`` s, or ``most`` s (an empty graph)."""
        import time

        seen: dict[str, Any] = {"topics": None, "since": time.monotonic()}

        def settled() -> bool:
            topics = sorted((t, list(ty)) for t, ty in self.node.get_topic_names_and_types())
            now = time.monotonic()
            if topics != seen["topics"]:
                seen["topics"], seen["since"] = topics, now
            others = [n for n in self.node.get_node_names() if n != self.node.get_name()]
            return bool(others) and now - seen["since"] >= settle

        self.spin_until(settled, most)
        return sorted((t, list(ty)) for t, ty in self.node.get_topic_names_and_types())


@contextmanager
def session(tool: str) -> Iterator[Session]:
    """An rclpy context, a hidden node ``_uarm_<tool>_<pid>`` and a single-threaded executor,
    shut down on the way out."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = StopSignals()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"_uarm_{tool}_{os.getpid()}", context=context)
    executor = make_executor(context, "single")
    executor.add_node(node)
    try:
        yield Session(node, executor, stop)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop.restore()


def to_plain(value: Any) -> Any:
    """A ROS message (or any field of one) as dicts, lists and scalars, fields in order."""
    if hasattr(value, "get_fields_and_field_types"):
        return {f: to_plain(getattr(value, f)) for f in value.get_fields_and_field_types()}
    if isinstance(value, list | tuple):
        return [to_plain(v) for v in value]
    if isinstance(value, array.array | np.ndarray):
        return value.tolist()
    if isinstance(value, bytes):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def field_of(msg: Any, path: str) -> Any:
    """The field ``path`` of ``msg``: names joined by ``.``, list items as ``[i]``
    (``header.stamp``, ``position``, ``position[0]``, ``points[0].positions``)."""
    value = msg
    for part in path.split("."):
        name, _, rest = part.partition("[")
        if name:
            if not hasattr(value, "get_fields_and_field_types") or \
                    name not in value.get_fields_and_field_types():
                fields = list(value.get_fields_and_field_types()) \
                    if hasattr(value, "get_fields_and_field_types") else []
                raise ToolError(f"--field {path}: no field {name!r}; the message has {fields}")
            value = getattr(value, name)
        while rest:
            index, _, rest = rest.partition("]")
            rest = rest.lstrip("[")
            try:
                value = value[int(index)]
            except (ValueError, IndexError, TypeError):
                raise ToolError(f"--field {path}: no item [{index}]") from None
    return value


def dump_yaml(data: Any, flow: bool = False) -> str:
    import yaml

    return yaml.safe_dump(data, sort_keys=False, default_flow_style=flow, width=100).rstrip("\n")
