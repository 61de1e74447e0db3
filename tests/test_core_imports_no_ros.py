"""The core knows nothing of ROS: every module of uarm_ros and uarm_msgs_py that does not
need rclpy imports none (the README's promise). The modules that do need it are listed
here, and each of them must really import ROS at module level -- a module that no longer
does belongs to the core and is then checked with it."""

from __future__ import annotations

import ast
import importlib.util
import pkgutil
import subprocess
import sys
from pathlib import Path

import uarm_msgs_py
import uarm_ros

ROS_PACKAGES = ("rclpy", "rosidl_runtime_py", "std_msgs", "sensor_msgs", "builtin_interfaces",
                "rosgraph_msgs", "trajectory_msgs", "diagnostic_msgs", "rcl_interfaces")
ROS_MODULES = {
    "uarm_msgs_py.qos", "uarm_msgs_py.convert",
    "uarm_ros.nodes.base", "uarm_ros.nodes.drivers",
    "uarm_ros.nodes.plant_node", "uarm_ros.nodes.encoder_node", "uarm_ros.nodes.actuator_node",
    "uarm_ros.nodes.trajectory_node", "uarm_ros.nodes.controller_node",
    "uarm_ros.nodes.sequencer_node", "uarm_ros.recording.recorder", "uarm_ros.record",
    "uarm_ros.nodes.markers_node", "uarm_ros.nodes.scene_msgs",
}
"""The modules that need ROS: the node classes and their base, the QoS profiles and the
message converters, the recorder (an rclpy node) and its entry point."""


def all_modules() -> list[str]:
    names = []
    for pkg in (uarm_ros, uarm_msgs_py):
        names.append(pkg.__name__)
        for info in pkgutil.walk_packages([str(Path(pkg.__file__).parent)],
                                          prefix=pkg.__name__ + "."):
            if not info.name.endswith("__main__"):
                names.append(info.name)
    return names


def imports_ros_at_module_level(name: str) -> bool:
    """A top-level import of a ROS package, or of another module that needs ROS."""
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.origin is not None
    tree = ast.parse(Path(spec.origin).read_text())
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module:
            modules = [node.module]
        elif isinstance(node, ast.Import):
            modules = [a.name for a in node.names]
        else:
            continue
        if any(m.split(".")[0] in ROS_PACKAGES or m in ROS_MODULES for m in modules):
            return True
    return False


def test_every_module_that_does_not_need_ros_imports_none():
    core = [m for m in all_modules() if m not in ROS_MODULES]
    for must in ("uarm_ros.model.arm", "uarm_ros.lockstep.member", "uarm_ros.lockstep.master",
                 "uarm_ros.nodes.params", "uarm_ros.nodes.local_bus", "uarm_msgs_py.names",
                 "uarm_msgs_py.controller_msgs", "uarm_ros.sequencing.graph_robot",
                 "uarm_ros.control.goals.messages", "uarm_ros.visualization.scene"):
        assert must in core
    code = (
        "import importlib, sys\n"
        f"ros = {ROS_PACKAGES!r}\n"
        f"for name in {core!r}:\n"
        "    importlib.import_module(name)\n"
        "    bad = sorted(m for m in sys.modules if m.split('.')[0] in ros)\n"
        "    if bad:\n"
        "        print(name, 'pulled in', ','.join(bad[:5]))\n"
        "        break\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", out.stdout.strip()


def test_the_modules_listed_as_needing_ros_do():
    assert ROS_MODULES <= set(all_modules())
    assert [m for m in sorted(ROS_MODULES) if not imports_ros_at_module_level(m)] == []
