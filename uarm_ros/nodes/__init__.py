"""The ROS 2 nodes of the graph: one thin rclpy Node per Chimera module (section 4.8.2).

- :mod:`uarm_ros.nodes.base`: :class:`UarmNode` (parameters from specs, state and event
  inputs, outputs, the cycle at ``rate_hz``, the lockstep protocol), :class:`Tick`.
- :mod:`uarm_ros.nodes.params`: :class:`ParamSpec` and validators (pure Python).
- :mod:`uarm_ros.nodes.config`: the ROS 2 parameter file loader (``config/uarm.yaml``).
- :mod:`uarm_ros.nodes.registry`: nodes by name (``register``, ``node_class``).
- :mod:`uarm_ros.nodes.run`: ``run_node`` (``python -m uarm_ros.<node>``), executors.
- :mod:`uarm_ros.nodes.bringup`: :class:`Graph` (the graph in one process) and the
  ``bringup`` command line.
- Nodes: ``plant``, ``encoder``, ``actuator``, ``trajectory`` (modules of the same names).

Importing this package imports no rclpy; its modules do.
"""

from uarm_ros.nodes.params import ParamError, ParamSpec
from uarm_ros.nodes.registry import NODES, NodeEntry, RegistryError, node_class, register

__all__ = ["NODES", "NodeEntry", "ParamError", "ParamSpec", "RegistryError", "node_class",
           "register"]
