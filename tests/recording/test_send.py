"""``python -m uarm_ros.send`` against a stand-in sequencer: a node running the real
Executor (parser, validation, queue) over a fake robot whose motions end at once."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.msgs.ros_env import ros_context, ros_env
from tests.sequencing.fake_robot import FakeRobot

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from uarm_msgs_py import names as N  # noqa: E402
from uarm_msgs_py.qos import COMMAND_QOS, STATUS_QOS  # noqa: E402
from uarm_msgs_py.status import (  # noqa: E402
    is_tagged,
    parse_status,  # noqa: E402
    tag_command,
)
from uarm_ros.model import Arm  # noqa: E402
from uarm_ros.recording.send import format_event  # noqa: E402
from uarm_ros.sequencing import ArmSpec, Executor  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ARM = ArmSpec.from_arm(Arm.from_yaml(ROOT / "config/arms/uarm3.yaml"), "3APP")


class StandInSequencer:
    def __init__(self, context, robot: FakeRobot) -> None:
        self.node = Node("stand_in_sequencer", context=context)
        self.robot = robot
        pub = self.node.create_publisher(String, N.SEQUENCER_STATUS, STATUS_QOS)
        self.executor = Executor(robot, ARM, lambda e: pub.publish(String(data=e.to_json())))
        self.received: list[str] = []
        self.node.create_subscription(String, N.SEQUENCER_COMMAND, self._on_command, COMMAND_QOS)
        self.node.create_timer(0.02, self._tick)
        self.t = 0.0

    def _on_command(self, msg) -> None:
        self.received.append(msg.data)
        self.executor.submit(msg.data)

    def _tick(self) -> None:
        self.t += 0.02
        self.executor.tick(self.t)
        for handle in self.robot.running():
            self.robot.finish(handle, "reached the set-point")


@pytest.fixture
def sequencer():
    with ros_context() as context:
        seq = StandInSequencer(context, FakeRobot())
        spinner = SingleThreadedExecutor(context=context)
        spinner.add_node(seq.node)
        seq.spinner = spinner
        try:
            yield seq
        finally:
            spinner.shutdown()
            seq.node.destroy_node()


def run_send(seq, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    proc = subprocess.Popen([sys.executable, "-m", "uarm_ros.send", *args], cwd=ROOT,
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + timeout
    while proc.poll() is None:
        if seq is not None:
            seq.spinner.spin_once(timeout_sec=0.01)
        else:
            time.sleep(0.01)
        if time.monotonic() > deadline:
            proc.kill()
            break
    out, err = proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_tagging_keeps_commands_apart():
    text = tag_command("ptp(90, 90, 90)", "abc")
    assert text == "ptp(90, 90, 90) /* send:abc */"
    from uarm_msgs_py.status import State, StatusEvent

    ev = StatusEvent(3, text, State.RUNNING, "phase 2/3", "1:1 ptp(90, 90, 90)")
    assert is_tagged(ev, "abc") and not is_tagged(ev, "abd")
    assert format_event(ev) == "[running] command 3 1:1 ptp(90, 90, 90): phase 2/3"


def test_a_successful_command_prints_its_statuses_and_exits_0(sequencer):
    sequencer.executor.submit("ptp(90, 90, 90)")     # someone else's identical command first
    out = run_send(sequencer, "ptp(90, 90, 90)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["[accepted] command 2", "[running] command 2",
                                       "[succeeded] command 2: reached the set-point"]
    starts = [c for c in sequencer.robot.calls if c[0] == "start_ptp"]
    assert len(starts) == 2                          # the comment did not change the command


def test_a_rejected_command_exits_2_with_where_and_why(sequencer):
    out = run_send(sequencer, "ptp(90, 90)")
    assert out.returncode == 2
    assert out.stdout.strip() == ("[rejected] command 1: line 1, column 11: ptp: expected 3 "
                                  "angles (one per joint, degrees), got 2; usage: "
                                  "ptp(q1, ..., q3[, sequence=[...]])")


def test_a_failed_command_exits_1_and_json_lines_follow_the_schema(sequencer):
    sequencer.robot.refuse["start_move"] = "joint 2 cannot be driven from here"
    out = run_send(sequencer, "move(2, 30, 1)", "--json")
    assert out.returncode == 1
    events = [parse_status(line) for line in out.stdout.splitlines()]
    assert [e.state.value for e in events] == ["accepted", "running", "failed"]
    assert events[-1].message == "joint 2 cannot be driven from here"
    assert all(e.command.startswith("move(2, 30, 1) /* send:") for e in events)


def test_timeout_exits_4_and_says_the_command_may_still_run(sequencer):
    out = run_send(sequencer, "wait(100)", "--timeout", "1")
    assert out.returncode == 4
    assert ("no end after 1 s (--timeout); its last status: [running] command 1; the command "
            "may still run") in out.stderr
    assert sequencer.executor.running == 1


def test_no_sequencer_exits_5():
    with ros_context():
        out = run_send(None, "wait(1)", "--connect-timeout", "0.5")
    assert out.returncode == 5
    assert ("no sequencer: waited 0.5 s for a node that publishes /uarm/sequencer/status and "
            "subscribes /uarm/sequencer/command") in out.stderr


def test_bad_options_exit_2():
    out = subprocess.run([sys.executable, "-m", "uarm_ros.send", "wait(1)", "--timeout", "0"],
                         cwd=ROOT, env=ros_env(), capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--timeout 0.0: must be > 0 seconds" in out.stderr


def test_control_characters_are_refused_before_sending():
    """Issue 13, reproduction 7: rclpy cuts a text at a NUL and the prefix runs, so ``send``
    checks the text as the sequencer would, before anything is published (exit 2). A NUL
    cannot be passed on a command line: the check is the module's, called as main(argv)."""
    from uarm_ros.recording.send import main

    assert main(["wait(0.2)\x00 garbage(((("]) == 2
    assert main(["wait(1) \x1b[2J"]) == 2
    assert main(["lock(" + "2," * 3000 + "2)"]) == 2


def test_refusals_before_sending_print_one_line(capsys):
    from uarm_ros.recording.send import main

    assert main(["wait(0.2)\x00 garbage(((("]) == 2
    err = capsys.readouterr().err
    assert err == ("send: refused before sending: line 1, column 10: character U+0000 is not "
                   "allowed: a command is plain text, and tab, line feed and carriage return "
                   "are the only control characters it may hold\n")
    assert main(["wait(1)" + " " * 4070]) == 2
    assert "the limit is 4096 with the 28-character client id send appends" in \
        capsys.readouterr().err


def test_every_send_is_answered_and_recorded_with_a_recorder_attached(sequencer, tmp_path):
    """Issue 13, reproduction 5: with a recorder attached, 20-40 % of ``send --timeout 5
    "wait(0.01)"`` got no status (``send`` published once any reader matched) and the bag
    missed commands (the recorder subscribed only after polling found a publisher). Ten
    sends in a row, a recorder in the sequencer's process (as ``bringup --record``): each
    answered (exit 0), each client id run once, and the bag holds every message the
    sequencer received: the command topic subscribed at the recorder's start with its own
    QoS (keep-all), and ``send`` waiting for every reader of the topic to match."""
    from uarm_msgs_py.status import client_id
    from uarm_ros.recording import BagWriter, read_messages
    from uarm_ros.recording.recorder import TopicRecorder

    writer = BagWriter(tmp_path / "bag")
    rec_node = Node("recorder_beside_the_sequencer", context=sequencer.node.context)
    sequencer.spinner.add_node(rec_node)
    recorder = TopicRecorder(rec_node, writer, ["/uarm/sequencer/*"])
    try:
        for k in range(10):
            out = run_send(sequencer, "wait(0.01)", "--timeout", "5")
            assert out.returncode == 0, out.stdout + out.stderr
            assert out.stdout.splitlines()[-1].startswith(f"[succeeded] command {k + 1}")
        end = time.monotonic() + 10
        while writer.counts[N.SEQUENCER_COMMAND] < len(sequencer.received):
            assert time.monotonic() < end
            sequencer.spinner.spin_once(timeout_sec=0.05)
    finally:
        recorder.close()
        writer.close()
        rec_node.destroy_node()
    clients = [client_id(t) for t in sequencer.received]
    assert len(set(clients)) == 10 and None not in clients
    assert sequencer.executor.idle and sequencer.executor._next_id == 11   # ran once each
    recorded = [m.msg.data for m in read_messages(tmp_path / "bag", [N.SEQUENCER_COMMAND])]
    assert recorded == sequencer.received
