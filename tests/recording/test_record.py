"""Recording a live graph: in-process with TopicRecorder, and ``python -m uarm_ros.record`` in
a subprocess stopped by SIGTERM or SIGINT, each bag read back with rosbags. Own ROS domain,
localhost only; every wait is on a condition with a timeout."""

from __future__ import annotations

import itertools
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.msgs.ros_env import ros_context, ros_env, spin_until

rclpy = pytest.importorskip("rclpy")

from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from uarm_msgs_py import names as N  # noqa: E402
from uarm_msgs_py.convert import joint_state_to_msg, stamp_from_seconds  # noqa: E402
from uarm_msgs_py.qos import LATCHED_QOS, STATE_QOS  # noqa: E402
from uarm_ros.recording import BagWriter, read_messages  # noqa: E402
from uarm_ros.recording.recorder import TopicRecorder, drain, subscription_qos  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def states(n: int) -> list[JointState]:
    return [joint_state_to_msg([0.001 * k, -0.002 * k], [0.1, 0.2], [k * 0.5, 0.0],
                               stamp_from_seconds(k * 0.001)) for k in range(n)]


def test_subscription_qos_matches_the_publishers():
    reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    best = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    assert subscription_qos([reliable]).reliability == ReliabilityPolicy.RELIABLE
    assert subscription_qos([reliable, best]).reliability == ReliabilityPolicy.BEST_EFFORT
    assert subscription_qos([latched]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert subscription_qos([latched, reliable]).durability == DurabilityPolicy.VOLATILE
    assert subscription_qos([reliable]).depth == 1000


def test_topic_recorder_discovers_topics_that_appear_later(tmp_path):
    with ros_context() as context:
        rec_node = Node("rec", context=context)
        pub_node = Node("pubs", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(rec_node)
        writer = BagWriter(tmp_path / "bag")
        lines: list[str] = []
        recorder = TopicRecorder(rec_node, writer, ["/uarm/*"], discovery_period=0.05,
                                 on_event=lines.append)
        try:
            commands = {t.name for t in N.TOPICS if t.qos == "command" and t.name.startswith(
                "/uarm/")}
            assert set(recorder.topics) == commands      # subscribed at once (keep-all)
            # the description is latched and published before anyone records it
            desc = pub_node.create_publisher(String, N.ROBOT_DESCRIPTION, LATCHED_QOS)
            desc.publish(String(data="<robot name='uarm3'/>"))
            js = pub_node.create_publisher(JointState, N.JOINT_STATES, STATE_QOS)
            other = pub_node.create_publisher(String, "/elsewhere", 10)
            assert spin_until(executor, lambda: set(recorder.topics) == {
                N.ROBOT_DESCRIPTION, N.JOINT_STATES} | commands
                and js.get_subscription_count() == 1)
            sent = states(300)
            for msg in sent:
                js.publish(msg)
                other.publish(String(data="not recorded"))
            assert js.wait_for_all_acked(Duration(seconds=10))
            assert spin_until(executor, lambda: writer.counts[N.JOINT_STATES] == 300
                              and writer.counts[N.ROBOT_DESCRIPTION] == 1)
        finally:
            recorder.close()
            writer.close()
            executor.shutdown()
            rec_node.destroy_node()
            pub_node.destroy_node()
    assert f"recording {N.JOINT_STATES} [sensor_msgs/msg/JointState]" in lines
    got = list(read_messages(tmp_path / "bag"))
    assert {m.topic for m in got} == {N.JOINT_STATES, N.ROBOT_DESCRIPTION}
    received = [m.msg for m in got if m.topic == N.JOINT_STATES]
    assert len(received) == 300
    for a, b in zip(sent, received, strict=True):       # in order, exactly
        assert list(b.position) == list(a.position) and list(b.effort) == list(a.effort)
        assert (b.header.stamp.sec, b.header.stamp.nanosec) == (a.header.stamp.sec,
                                                                a.header.stamp.nanosec)
    times = [m.t_ns for m in got if m.topic == N.JOINT_STATES]
    assert times == sorted(times) and abs(times[0] * 1e-9 - time.time()) < 600


class _Lines:
    """A subprocess's stderr lines, read by a thread, waited for with a timeout."""

    def __init__(self, stream) -> None:
        self.seen: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            self._q.put(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.seen):
            try:
                self.seen.append(self._q.get(timeout=max(0.0, deadline - time.monotonic())))
            except queue.Empty:
                return False
        return True


@pytest.mark.parametrize(("storage", "sig"), [("mcap", signal.SIGTERM),
                                              ("sqlite3", signal.SIGINT)])
def test_record_cli_leaves_a_complete_bag_when_stopped(tmp_path, storage, sig):
    bag = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "uarm_ros.record", str(bag), "--storage", storage,
         N.JOINT_STATES, "/uarm/plant/*"],
        cwd=ROOT, env=ros_env(), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    err = _Lines(proc.stderr)
    try:
        assert err.wait_for("recording to"), err.seen
        with ros_context() as context:
            node = Node("tiny_publisher", context=context)
            js = node.create_publisher(JointState, N.JOINT_STATES, STATE_QOS)
            true = node.create_publisher(JointState, N.TRUE_STATE, STATE_QOS)
            ignored = node.create_publisher(JointState, N.COUPLING, STATE_QOS)
            assert err.wait_for(f"recording {N.JOINT_STATES}"), err.seen
            assert err.wait_for(f"recording {N.TRUE_STATE}"), err.seen
            deadline = time.monotonic() + 10
            while not (js.get_subscription_count() and true.get_subscription_count()):
                assert time.monotonic() < deadline, "the recorder never subscribed"
                time.sleep(0.01)
            sent = states(200)
            for msg in sent:
                js.publish(msg)
                true.publish(msg)
                ignored.publish(msg)
            assert js.wait_for_all_acked(Duration(seconds=10))
            assert true.wait_for_all_acked(Duration(seconds=10))
            proc.send_signal(sig)
            assert proc.wait(timeout=20) == 0, err.seen
            node.destroy_node()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # three topics: the two published, and /uarm/plant/reset (a command topic under
    # /uarm/plant/*, subscribed at once; no message)
    assert err.wait_for(f"stopped ({sig.name}): 400 messages on 3 topic(s)"), err.seen
    got = list(read_messages(bag))
    assert sorted({m.topic for m in got}) == [N.JOINT_STATES, N.TRUE_STATE]
    for topic in (N.JOINT_STATES, N.TRUE_STATE):
        positions = [list(m.msg.position) for m in got if m.topic == topic]
        assert positions == [list(m.position) for m in sent]


def test_record_cli_refuses_an_existing_directory(tmp_path):
    out = subprocess.run([sys.executable, "-m", "uarm_ros.record", str(tmp_path)], cwd=ROOT,
                         env=ros_env(), capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "exists; a bag is always written to a new directory" in out.stderr


def test_drain_stops_when_nothing_more_comes():
    class Idle:
        calls = 0

        def spin_once(self, timeout_sec: float) -> None:
            self.calls += 1

    ex = Idle()
    drain(ex, lambda: 0)
    assert ex.calls == 1
    counter = itertools.count()
    ex2 = Idle()
    drain(ex2, lambda: next(counter), budget=0.2)     # a flood: bounded by the budget
    assert ex2.calls > 1


@pytest.mark.slow
def test_a_recorder_killed_with_sigkill_after_30_s_leaves_a_bag_reindex_recovers(tmp_path):
    """Issue 13, reproduction 6: a SIGKILLed recorder left an mcap without summary ("File
    end magic is invalid") or an empty sqlite3 file. Now: 10 s splits (the default), a
    counter published at 200 Hz for 30 s, SIGKILL; the bag reads at once (its complete
    splits), and after ``bag reindex`` it holds exactly the first messages in order, all but
    those of the split being written (at most its 10 s and the recorder's lag: 2200)."""
    from uarm_ros.recording.reindex import reindex

    bag = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "uarm_ros.record", str(bag),
                             N.JOINT_STATES], cwd=ROOT, env=ros_env(),
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    err = _Lines(proc.stderr)
    sent = 0
    try:
        with ros_context() as context:
            node = Node("counter", context=context)
            pub = node.create_publisher(JointState, N.JOINT_STATES, STATE_QOS)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            assert err.wait_for(f"recording {N.JOINT_STATES}", timeout=60), err.seen
            assert spin_until(executor, lambda: pub.get_subscription_count() == 1, 30)

            def tick() -> None:
                nonlocal sent
                pub.publish(joint_state_to_msg([float(sent)], [0.0], [0.0],
                                               stamp_from_seconds(sent * 0.005)))
                sent += 1

            node.create_timer(0.005, tick)
            start = time.monotonic()
            spin_until(executor, lambda: time.monotonic() - start >= 30.0, timeout=40)
            proc.kill()                                    # SIGKILL: nothing to clean up
            assert proc.wait(timeout=20) == -signal.SIGKILL
            executor.shutdown()
            node.destroy_node()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    names = sorted(p.name for p in bag.iterdir())
    assert names[:3] == ["killed_0.mcap", "killed_1.mcap", "killed_2.open"], names
    before = [int(m.msg.position[0]) for m in read_messages(bag)]    # readable as it is
    result = reindex(bag)
    got = [int(m.msg.position[0]) for m in read_messages(bag)]
    assert got == list(range(len(got))), "not the first messages in order"
    assert len(got) >= len(before) and len(got) == result.messages
    print(f"\nSIGKILL after 30 s: {sent} published, {len(before)} readable at once, "
          f"{len(got)} after reindex; {result.notes}")
    assert sent > 5000                                              # ~6000 at 200 Hz
    assert sent - len(got) <= 2200, (sent, len(got), result.notes)
