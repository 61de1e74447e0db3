"""The QoS profiles behave as uarm_msgs_py.qos says, in a real rclpy graph (own domain)."""

from __future__ import annotations

import pytest

from tests.msgs.ros_env import ros_context, spin_until

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from std_msgs.msg import String  # noqa: E402

from uarm_msgs_py import qos as Q  # noqa: E402
from uarm_msgs_py.convert import joint_state_to_msg, stamp_from_seconds  # noqa: E402


def test_profiles_are_as_documented():
    assert (Q.STATE_QOS.reliability, Q.STATE_QOS.history, Q.STATE_QOS.depth,
            Q.STATE_QOS.durability) == (ReliabilityPolicy.RELIABLE, HistoryPolicy.KEEP_LAST, 1,
                                        DurabilityPolicy.VOLATILE)
    assert (Q.COMMAND_QOS.reliability, Q.COMMAND_QOS.history, Q.COMMAND_QOS.durability) == (
        ReliabilityPolicy.RELIABLE, HistoryPolicy.KEEP_ALL, DurabilityPolicy.VOLATILE)
    assert (Q.STATUS_QOS.reliability, Q.STATUS_QOS.depth, Q.STATUS_QOS.durability) == (
        ReliabilityPolicy.RELIABLE, 1000, DurabilityPolicy.TRANSIENT_LOCAL)
    assert Q.qos_for("/uarm/joint_states") is Q.STATE_QOS
    assert Q.qos_for("/uarm/controller/mode") is Q.LATCHED_QOS


@pytest.fixture
def graph():
    with ros_context() as context:
        node = Node("qos_test", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield node, executor
        finally:
            executor.shutdown()
            node.destroy_node()


def test_a_default_and_a_best_effort_subscriber_both_receive_joint_states(graph):
    from sensor_msgs.msg import JointState

    node, executor = graph
    pub = node.create_publisher(JointState, "/uarm/joint_states", Q.STATE_QOS)
    got_default, got_best = [], []
    node.create_subscription(JointState, "/uarm/joint_states", got_default.append, 10)
    best = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(JointState, "/uarm/joint_states", got_best.append, best)
    assert spin_until(executor, lambda: pub.get_subscription_count() == 2)
    msg = joint_state_to_msg([0.1, 0.2], [0.0, 0.0], [0.0, 0.0], stamp_from_seconds(1.0))

    def both() -> bool:
        if not (got_default and got_best):
            pub.publish(msg)          # best-effort may miss the first sample after matching
        return bool(got_default and got_best)

    assert spin_until(executor, both)
    assert list(got_default[0].position) == [0.1, 0.2]


def test_a_late_status_monitor_sees_earlier_events_and_a_late_sequencer_no_old_command(graph):
    node, executor = graph
    status_pub = node.create_publisher(String, "/uarm/sequencer/status", Q.STATUS_QOS)
    command_pub = node.create_publisher(String, "/uarm/sequencer/command", Q.COMMAND_QOS)
    for k in range(3):
        status_pub.publish(String(data=f"status {k}"))
        command_pub.publish(String(data=f"old command {k}"))
    statuses, commands = [], []
    node.create_subscription(String, "/uarm/sequencer/status", statuses.append, Q.STATUS_QOS)
    node.create_subscription(String, "/uarm/sequencer/command", commands.append, Q.COMMAND_QOS)
    assert spin_until(executor, lambda: len(statuses) == 3)
    assert [m.data for m in statuses] == ["status 0", "status 1", "status 2"]
    assert spin_until(executor, lambda: command_pub.get_subscription_count() == 1)
    command_pub.publish(String(data="new command"))
    assert spin_until(executor, lambda: len(commands) >= 1)
    assert [m.data for m in commands] == ["new command"]
