"""The node registry: every node of the graph by name, found by bringup and the entry points.

An entry names its class as ``"module:Class"`` and is imported only when used (listing the
nodes imports no rclpy). A node plugs in by adding its entry here (or at run time with
:func:`register`, or from a config file's ``bringup`` section,
``node_classes: ["controller=my_pkg.my_module:MyController"]``). The name is the node's
ROS name, its section in ``config/uarm.yaml`` and ``python -m uarm_ros.<name>``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uarm_ros.nodes.base import UarmNode


class RegistryError(LookupError):
    """An unknown node name or a class that cannot be loaded; the message says which."""


@dataclass(frozen=True)
class NodeEntry:
    """One node: ``name`` (registry and ROS name), ``target`` ``"module:Class"``."""

    name: str
    target: str
    description: str

    def load(self) -> type[UarmNode]:
        module, _, cls = self.target.partition(":")
        if not cls:
            raise RegistryError(f"{self.name}: target {self.target!r}; expected 'module:Class'")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            raise RegistryError(f"{self.name}: module {module} not found ({exc.name})") from None
        try:
            return getattr(mod, cls)
        except AttributeError:
            raise RegistryError(f"{self.name}: {module} has no class {cls}") from None


NODES: dict[str, NodeEntry] = {}
"""Registered nodes, in start order (the plant first)."""


def register(name: str, target: str, description: str = "") -> NodeEntry:
    """Add or replace the entry of ``name``."""
    if not name.isidentifier():
        raise RegistryError(f"node name {name!r}; must be a Python identifier (it is a module "
                            "name and a ROS node name)")
    entry = NodeEntry(name, target, description)
    NODES[name] = entry
    return entry


def entry(name: str) -> NodeEntry:
    try:
        return NODES[name]
    except KeyError:
        raise RegistryError(f"no node {name!r}; registered: {list(NODES)}") from None


def node_class(name: str) -> type[UarmNode]:
    return entry(name).load()


register("plant", "uarm_ros.nodes.plant_node:PlantNode",
         "the simulated UARM (MuJoCo): actuation in, encoder counts out; /clock in lockstep")
register("encoder", "uarm_ros.nodes.encoder_node:EncoderNode",
         "counts -> joint angles, differentiated and low-pass filtered velocities")
register("actuator", "uarm_ros.nodes.actuator_node:ActuatorNode",
         "controller torques and brakes -> hardware, through the torque limiter and a watchdog")
register("trajectory", "uarm_ros.nodes.trajectory_node:TrajectoryNode",
         "trajectory objects (set-point, linear, cubic, quintic) -> the reference")
register("controller", "uarm_ros.nodes.controller_node:ControllerNode",
         "VSC/PID control objects, strategies A/P/AP, ptp/follow/Cartesian goals -> "
         "torques, brakes and the coupling index")
register("sequencer", "uarm_ros.nodes.sequencer_node:SequencerNode",
         "the command language: parser, task tree, executor at a fixed rate; plan(...)")
register("markers", "uarm_ros.nodes.markers_node:MarkersNode",
         "the arm for RViz2/Foxglove: /uarm/markers (MarkerArray) and /uarm/tip_pose, off the "
         "servo path (not a lockstep member)")
