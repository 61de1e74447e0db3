"""``bag play``: a bag recorded from the demo, played onto the graph and recorded again, gives
the same messages back; ``--clock`` publishes the bag's time; an independent reader (the
``mcap`` libraries, not rosbags) decodes the recorded joint states."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tests.introspection.conftest import run_tool
from tests.msgs.ros_env import ros_context, ros_env
from tests.recording.bags import T0_NS, write_run
from uarm_msgs_py import names as N
from uarm_ros import demo
from uarm_ros.nodes.run import make_executor, spin_until
from uarm_ros.recording import read_messages
from uarm_ros.recording.bagfile import typestore

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    """The demo: its graph (lockstep, recording /uarm/*) running Example 4.3."""
    import os

    os.environ.update(ros_env({}))
    bag = tmp_path_factory.mktemp("demo") / "run"
    end, _ = demo.run_graph(demo.COMMAND, bag, None, timeout=180.0)
    assert end is not None and end.state.value == "succeeded", end
    return bag


def messages_by_topic(bag: Path) -> dict[str, list[bytes]]:
    """Each topic's messages in order, deserialised and serialised again by rosbags: the
    messages' content in a canonical form (DDS may pad a sample's CDR differently when it
    carries it again: the trailing alignment bytes are not part of the message)."""
    store = typestore()
    out: dict[str, list[bytes]] = {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append(bytes(store.serialize_cdr(msg, conn.msgtype)))
    return out


def test_an_independent_reader_decodes_the_recorded_joint_states(demo_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = demo_bag.glob("*.mcap")
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = [(msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                    list(msg.position))
                   for _, _, _, msg in reader.iter_decoded_messages(topics=[N.JOINT_STATES])]
    ours = [m.msg for m in read_messages(demo_bag, [N.JOINT_STATES])]
    assert len(decoded) == len(ours) > 100
    for (sec, nsec, names, pos), m in zip(decoded, ours, strict=True):
        assert (sec, nsec) == (m.header.stamp.sec, m.header.stamp.nanosec)
        assert names == ["joint1", "joint2", "joint3"]
        assert pos == m.position.tolist()                  # exact: the same CDR bytes
    assert np.degrees(decoded[-1][3]) == pytest.approx([90, 90, 90], abs=0.1)


def test_the_demo_bag_played_into_record_gives_the_same_messages(demo_bag, tmp_path):
    """``record`` and ``bag play`` as a user runs them, each in its own process."""
    again = tmp_path / "again"
    recorder = subprocess.Popen([sys.executable, "-m", "uarm_ros.record", str(again)],
                                env=ros_env(), cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        rc, _, err = run_tool(None, "uarm_ros.bag", "play", str(demo_bag),
                              "--wait-for-subscribers", timeout=180)
        assert rc == 0, err
    finally:
        recorder.send_signal(signal.SIGINT)
        _, rec_err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, rec_err
    first, second = messages_by_topic(demo_bag), messages_by_topic(again)
    assert set(second) == set(first)
    for topic, messages in first.items():
        assert second[topic] == messages, (topic, len(messages), len(second[topic]))
    assert len(first[N.JOINT_STATES]) > 1000


def test_play_publishes_the_bags_clock(tmp_path):
    write_run(tmp_path / "run", n=21, dt=0.05, topics=(N.JOINT_STATES,))   # 1 s from T0
    with ros_context() as ctx:
        node = Node("clock_listener", context=ctx)
        clocks: list[int] = []
        node.create_subscription(Clock, N.CLOCK, lambda m: clocks.append(
            m.clock.sec * 1_000_000_000 + m.clock.nanosec), 100)
        node.create_subscription(JointState, N.JOINT_STATES, lambda m: None, 100)
        executor = make_executor(ctx, "single")
        executor.add_node(node)

        class Spinner:
            @staticmethod
            def spin_until(done, timeout):
                return spin_until(executor, done, timeout, slice_s=0.02)

        try:
            rc, _, err = run_tool(Spinner, "uarm_ros.bag", "play", str(tmp_path / "run"),
                                  "--clock", "50", "--wait-for-subscribers")
        finally:
            executor.shutdown()
            node.destroy_node()
    assert rc == 0 and "played 21 of 21 messages" in err, err
    assert len(clocks) >= 20                                      # 50 Hz over 1 s of play
    assert clocks == sorted(clocks)
    assert T0_NS <= clocks[0] and clocks[-1] <= T0_NS + 1_200_000_000


def test_play_refuses_what_it_cannot_play(tmp_path):
    write_run(tmp_path / "run", n=3, topics=(N.JOINT_STATES,))
    rc, _, err = run_tool(None, "uarm_ros.bag", "play", str(tmp_path / "run"), "--rate", "0")
    assert rc == 2 and "--rate 0.0: must be > 0" in err
    rc, _, err = run_tool(None, "uarm_ros.bag", "play", str(tmp_path / "run"), "--topics", "/x")
    assert rc == 2 and "--topics: ['/x'] not in the bag; it has ['/uarm/joint_states']" in err
