"""The markers node: the scene of the latest joint state, brakes, mode and reference as a
MarkerArray and the tip's pose; stale and bad inputs shown as such; never a lockstep
member. Real publishers on this process's domain; the node's cycle driven by ``run_cycle``
until what it took shows (waiting on conditions)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker

from uarm_msgs_py import qos as Q
from uarm_msgs_py.convert import actuation_to_msg, joint_state_to_msg, reference_to_msg, stamp_from_seconds
from uarm_msgs_py.mode import Mode
from uarm_msgs_py.names import ACTUATOR_ACTUATION, JOINT_STATES, MODE, REFERENCE
from uarm_ros.model import Arm
from uarm_ros.nodes.bringup import Graph, lockstep_members
from uarm_ros.nodes.markers_node import MarkersNode
from uarm_ros.visualization import COLOURS, LOOK_COLOURS, JointLook

ROOT = Path(__file__).resolve().parents[2]
ARM = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")
Q_DEG = [30.0, -45.0, 60.0]
TIMEOUT = 10.0


class Capture:
    def __init__(self) -> None:
        self.msgs: list = []

    def publish(self, msg) -> None:
        self.msgs.append(msg)


@pytest.fixture
def rig(ctx):
    markers = MarkersNode(context=ctx, overrides={"stale_s": 0.3,
                                                  "obstacles": "config/obstacles/bins.yaml"})
    markers.markers.pub = Capture()
    markers.tip_pose.pub = Capture()
    user = Node("markers_test_user", context=ctx)
    pubs = {t: user.create_publisher(cls, t, qos) for t, cls, qos in (
        (JOINT_STATES, JointState, Q.STATE_QOS), (ACTUATOR_ACTUATION, JointState, Q.STATE_QOS),
        (REFERENCE, JointTrajectory, Q.STATE_QOS), (MODE, String, Q.LATCHED_QOS))}
    deadline = time.monotonic() + TIMEOUT
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        assert time.monotonic() < deadline, "the markers node's inputs do not match"
        time.sleep(0.01)
    yield markers, pubs
    user.destroy_node()
    markers.destroy_node()


def cycle_until(node: MarkersNode, done, what: str):
    deadline = time.monotonic() + TIMEOUT
    while True:
        node.run_cycle(time.monotonic())
        if done():
            return
        assert time.monotonic() < deadline, f"never: {what}"
        time.sleep(0.005)


def by_ns(msg) -> dict[str, Marker]:
    return {m.ns + (f"/{m.id}" if m.ns == "links" else ""): m for m in msg.markers}


def rotate_z_axis(q) -> np.ndarray:
    """The marker's z axis after the rotation of quaternion q (a CYLINDER's axis)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def test_the_scene_is_the_recorded_state(rig):
    node, pubs = rig
    q = np.radians(Q_DEG)
    stamp = stamp_from_seconds(12.5)
    pubs[MODE].publish(String(data=Mode(strategy="P", controlled=(2,), locked=(1,)).to_json()))
    pubs[ACTUATOR_ACTUATION].publish(actuation_to_msg([0.0, 0.0, 0.0], [False, True, False], stamp))
    pubs[REFERENCE].publish(reference_to_msg(["joint3"], [math.pi / 2], [0.0], [0.0], stamp))
    pubs[JOINT_STATES].publish(joint_state_to_msg(q, np.zeros(3), np.zeros(3), stamp))
    cycle_until(node, lambda: node.reference.value is not None and node.mode.strategy == "P"
                and node.actuation.value is not None and node.joint_state.value is not None,
                "every input taken")
    node.run_cycle(time.monotonic())               # a last cycle with all of them
    scene = by_ns(node.markers.pub.msgs[-1])
    pts = ARM.forward_kinematics(q)
    for i in range(3):
        link = scene[f"links/{i}"]
        assert link.type == Marker.CYLINDER and link.header.frame_id == "base_link"
        assert (link.header.stamp.sec, link.header.stamp.nanosec) == (12, 500_000_000)
        mid = (pts[i] + pts[i + 1]) / 2
        assert link.pose.position.x == pytest.approx(mid[0]) and \
            link.pose.position.y == pytest.approx(mid[1])
        d = pts[i + 1] - pts[i]
        assert link.scale.z == pytest.approx(np.linalg.norm(d))
        np.testing.assert_allclose(rotate_z_axis(link.pose.orientation)[:2], d / np.linalg.norm(d),
                                   atol=1e-12)
    joints = scene["joints"]
    np.testing.assert_allclose([(p.x, p.y) for p in joints.points], pts[:-1], atol=1e-12)
    assert [(c.r, c.g, c.b, c.a) for c in joints.colors] == [
        LOOK_COLOURS[JointLook.ACTIVE], LOOK_COLOURS[JointLook.PASSIVE_LOCKED],
        LOOK_COLOURS[JointLook.PASSIVE_FREE]]
    ghost = ARM.forward_kinematics(np.radians([30.0, -45.0, 90.0]))   # joint 3 at its reference
    np.testing.assert_allclose([(p.x, p.y) for p in scene["ghost"].points], ghost, atol=1e-12)
    assert scene["ghost"].action == Marker.ADD
    assert scene["obstacles"].type == Marker.LINE_LIST and len(scene["obstacles"].points) == 16
    assert scene["caption"].text.startswith("P motion: controlled [3], locked [2]   t = 12.50 s")
    pose = node.tip_pose.pub.msgs[-1]
    assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx(tuple(pts[-1]))
    assert pose.pose.orientation.z == pytest.approx(math.sin(math.radians(45.0) / 2))


def test_a_silent_encoder_is_shown_stale_and_a_bad_message_is_refused(rig):
    node, pubs = rig
    stamp = stamp_from_seconds(1.0)
    pubs[JOINT_STATES].publish(joint_state_to_msg(np.zeros(3), np.zeros(3), np.zeros(3), stamp))
    cycle_until(node, lambda: node.joint_state.value is not None, "a joint state")
    bad = JointState(name=["a", "b", "c"], position=[1.0, 2.0, 3.0])
    pubs[JOINT_STATES].publish(bad)
    cycle_until(node, lambda: node.joint_state.refused == 1, "the bad message refused")
    assert "joint names ['a', 'b', 'c']" in node.joint_state.error
    np.testing.assert_array_equal(node.joint_state.value.q, np.zeros(3))   # the last good one
    cycle_until(node, lambda: "no joint state for" in node.markers.pub.msgs[-1].markers[-1].text,
                "the stale caption")
    last = by_ns(node.markers.pub.msgs[-1])
    c = last["links/0"].color
    assert (c.r, c.g, c.b, c.a) == COLOURS["link_stale"]


def test_before_any_joint_state_no_arm_is_drawn(rig):
    node, _ = rig
    node.run_cycle(time.monotonic())
    scene = by_ns(node.markers.pub.msgs[-1])
    assert scene["caption"].text == "waiting for /uarm/joint_states"
    assert scene["joints"].action == Marker.DELETE and scene["links/0"].action == Marker.DELETE
    assert not node.tip_pose.pub.msgs


def test_an_arm_at_rest_is_not_drawn_anew(rig):
    node, pubs = rig
    msg = joint_state_to_msg(np.zeros(3), np.zeros(3), np.zeros(3), stamp_from_seconds(2.0))
    pubs[JOINT_STATES].publish(msg)
    cycle_until(node, lambda: node.joint_state.value is not None, "a joint state")
    before = node.published
    pubs[JOINT_STATES].publish(msg)                       # the same state again
    cycle_until(node, lambda: node.joint_state.received >= 2, "the second joint state")
    assert node.published == before


def test_the_markers_node_never_holds_the_lockstep(ctx):
    assert lockstep_members(["plant", "encoder", "actuator", "markers"]) == ["encoder", "actuator"]
    with Graph(["plant", "encoder", "actuator", "markers"], lockstep=True, context=ctx) as g:
        assert not g["markers"].lockstep
        assert g.spin_until(lambda: g.plant_node.sim_time >= 0.2, timeout=60), \
            "the plant did not step: it waits for a node that never joins"
        assert g.spin_until(lambda: g["markers"].published > 0, timeout=10)
