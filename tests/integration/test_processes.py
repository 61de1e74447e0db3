"""Nodes as separate processes: ``python -m uarm_ros.bringup --processes --lockstep`` (one
process per node, the stand-in controller plugged in by the config's node_classes) and
``python -m uarm_ros.<node>`` entry points; each is stopped with SIGINT and exits 0."""

from __future__ import annotations

import signal
import subprocess
import sys

from rclpy.node import Node
from sensor_msgs.msg import JointState

from tests.msgs.ros_env import ros_context, ros_env, spin_until
from uarm_msgs_py.names import JOINT_STATES
from uarm_msgs_py.qos import STATE_LOG_QOS
from uarm_ros.nodes.param_file import DEFAULT_CONFIG, ROOT
from uarm_ros.nodes.run import make_executor

CONFIG = DEFAULT_CONFIG.read_text().split("bringup:")[0] + """bringup:
  ros__parameters:
    nodes: [plant, encoder, actuator, controller]
    node_classes: ["controller=tests.nodes.standin:StandInController"]
"""


def start(args, **kw):
    return subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, env=ros_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, **kw)


def joint_states_seen(count: int, timeout: float) -> list[JointState]:
    seen: list[JointState] = []
    with ros_context() as ctx:
        node = Node("watch_joint_states", context=ctx)
        node.create_subscription(JointState, JOINT_STATES, seen.append, STATE_LOG_QOS)
        ex = make_executor(ctx)
        ex.add_node(node)
        spin_until(ex, lambda: len(seen) >= count, timeout)
        ex.shutdown()
        node.destroy_node()
    return seen


def stop(proc) -> tuple[int, str]:
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return proc.returncode, err.decode()


def test_bringup_one_process_per_node_in_lockstep_stops_cleanly(tmp_path):
    cfg = tmp_path / "graph.yaml"
    cfg.write_text(CONFIG)
    proc = start(["uarm_ros.bringup", "--processes", "--lockstep", "--config", str(cfg)])
    try:
        seen = joint_states_seen(200, timeout=90)
    finally:
        rc, err = stop(proc)
    assert len(seen) >= 200, err
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in seen]
    assert all(abs(t * 1000 - round(t * 1000)) < 1e-6 for t in stamps)   # ticks of 1 ms
    assert rc == 0, err
    assert "plant=0, encoder=0, actuator=0, controller=0" in err
    assert "actuator_brakes=True, actuator_torque_zero=True" in err
    assert "plant_brakes=True, plant_torque_zero=True" in err


def test_node_entry_points_run_in_real_time_and_exit_0_on_sigint():
    plant = start(["uarm_ros.plant"])
    encoder = start(["uarm_ros.encoder"])
    try:
        seen = joint_states_seen(50, timeout=60)
    finally:
        codes = [stop(p) for p in (encoder, plant)]
    assert len(seen) >= 50, codes
    assert [c for c, _ in codes] == [0, 0], codes
