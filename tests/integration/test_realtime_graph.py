"""The graph in real time: in one process the stand-in controller brings joint 1 to a
set-point; ``python -m uarm_ros.bringup --duration --record`` leaves a complete bag."""

from __future__ import annotations

import math
import subprocess
import sys

from tests.msgs.ros_env import ros_env
from uarm_msgs_py.names import DIAGNOSTICS, ENCODER_COUNTS, JOINT_STATES, ROBOT_DESCRIPTION
from uarm_ros.nodes.bringup import Graph
from uarm_ros.nodes.param_file import ROOT
from uarm_ros.recording.bagfile import read_messages

STANDIN = {"controller": "tests.nodes.standin:StandInController"}


def test_real_time_loop_reaches_a_set_point_and_stops_on_the_brakes(ctx):
    target = math.radians(10.0)
    with Graph(["plant", "encoder", "actuator", "controller"], context=ctx,
               node_classes=STANDIN,
               overrides={"controller": {"setpoint_deg": 10.0, "follow_reference": False}}) as g:
        reached = g.spin_until(lambda: abs(g.plant_node.state.q[0] - target) < math.radians(0.2)
                               and abs(g.plant_node.state.qd[0]) < 0.01, timeout=30)
        assert reached, f"q1 = {math.degrees(g.plant_node.state.q[0]):.3f} deg"
        assert g.plant_node.commands_received > 100 and len(g.plant_node.latency_ns) > 100
        report = g.close()
    assert report == {**report, "actuator_brakes": True, "actuator_torque_zero": True,
                      "plant_brakes": True, "plant_torque_zero": True}


def test_bringup_with_a_duration_records_a_complete_bag(tmp_path):
    bag = tmp_path / "bag"
    out = subprocess.run([sys.executable, "-m", "uarm_ros.bringup", "--nodes",
                          "plant,encoder,actuator,trajectory", "--duration", "1.5",
                          "--record", str(bag)], cwd=ROOT, env=ros_env(),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "bringup: stopped (duration)" in out.stderr
    counts: dict[str, int] = {}
    for m in read_messages(bag):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts.get(JOINT_STATES, 0) > 300 and counts.get(ENCODER_COUNTS, 0) > 300
    assert counts.get(ROBOT_DESCRIPTION) == 1 and counts.get(DIAGNOSTICS, 0) >= 4
