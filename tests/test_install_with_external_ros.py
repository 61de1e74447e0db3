"""The project installs without its ``ros`` extra and runs on an rclpy it finds elsewhere, as
on a machine with ROS 2 Jazzy installed from the distribution's packages and sourced.

A sourced ``/opt/ros/jazzy/setup.bash`` puts the distribution's Python packages on
PYTHONPATH and its libraries on LD_LIBRARY_PATH. This test makes the same set-up: a fresh
virtual environment gets the project with ``pip install -e .`` (its own dependencies, no
ROS wheel), and the ROS 2 Jazzy packages of the test's own environment stand for the
distribution, offered the way a setup file offers them (PYTHONPATH and LD_LIBRARY_PATH,
never through the wheels' ``.pth`` start-up hook). The graph then comes up in that environment and answers a
command sent with ``python -m uarm_ros.send``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

from tests.msgs.ros_env import ros_env
from uarm_ros.nodes.param_file import ROOT

pytestmark = pytest.mark.slow


def _distribution_env(site: Path) -> dict[str, str]:
    """What a sourced setup file exports: the distribution's site-packages on PYTHONPATH and
    its libraries (here: the wheels' ``ros_*.libs`` and ``lib``) on LD_LIBRARY_PATH."""
    env = ros_env()
    for var in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH", "PYTHONPATH", "VIRTUAL_ENV"):
        env.pop(var, None)
    libs = [str(p) for p in sorted(site.glob("ros_*.libs"))] + [str(Path(sys.prefix) / "lib")]
    env["LD_LIBRARY_PATH"] = os.pathsep.join(libs)
    env["PYTHONPATH"] = str(site)
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    return env


def test_the_graph_runs_on_an_rclpy_from_outside_its_environment(tmp_path):
    site = Path(sysconfig.get_paths()["purelib"])
    if not (site / "rclpy").is_dir():
        pytest.skip("rclpy is not installed in this environment's site-packages")
    target = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(target)
    py = target / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "-e", str(ROOT)], check=True,
                   timeout=600, capture_output=True)
    listed = subprocess.run([str(py), "-m", "pip", "list", "--format=freeze"], check=True,
                            capture_output=True, text=True).stdout
    assert "uarm_ros" in listed.lower().replace("-", "_")
    assert "rclpy" not in listed, "the project's own environment must hold no ROS wheel"

    env = _distribution_env(site)
    where = subprocess.run([str(py), "-c", "import rclpy, uarm_ros.nodes; print(rclpy.__file__)"],
                           env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(site)

    graph = subprocess.Popen([str(py), "-m", "uarm_ros.bringup", "--lockstep"], cwd=ROOT, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             start_new_session=True)
    try:
        sent = subprocess.run([str(py), "-m", "uarm_ros.send", "wait(0.1)",
                               "--connect-timeout", "90", "--timeout", "120"], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=240)
    finally:
        graph.send_signal(signal.SIGINT)
        try:
            _, err = graph.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            graph.kill()
            _, err = graph.communicate()
    assert sent.returncode == 0, sent.stdout + sent.stderr + err.decode(errors="replace")
    assert sent.stdout.splitlines()[-1].startswith("[succeeded] command 1")
    assert graph.returncode == 0, err.decode(errors="replace")
