"""The core knows nothing of ROS: importing every core module loads no rclpy."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import uarm_ros

# Everything outside these imports no rclpy (ARCHITECTURE.md).
ROS_SIDE = {"nodes", "bringup", "send", "record", "bag", "plant_node", "encoder", "actuator",
            "trajectory", "controller", "sequencer", "recording", "demo", "markers", "topic",
            "param", "introspection"}


def core_modules() -> list[str]:
    root = Path(uarm_ros.__file__).parent
    names = []
    for info in pkgutil.walk_packages([str(root)], prefix="uarm_ros."):
        top = info.name.split(".")[1]
        if top in ROS_SIDE or info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return names


def test_core_modules_import_without_rclpy():
    modules = core_modules()
    assert "uarm_ros.model.arm" in modules and "uarm_ros.control.goals.messages" in modules
    code = (
        "import importlib, sys\n"
        f"for name in {modules!r}:\n"
        "    importlib.import_module(name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', "
        "'std_msgs', 'sensor_msgs'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core modules pulled in ROS: {out.stdout.strip()}"
