"""Nodes as separate processes: ``python -m uarm_ros.bringup --processes --lockstep`` (one
process per node, the stand-in controller plugged in by the config's node_classes) and
``python -m uarm_ros.<node>`` entry points; each is stopped with SIGINT and exits 0."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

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


def test_kill_9_of_the_controller_fails_the_running_command_and_a_restart_serves_again(tmp_path):
    """Issue 13, reproduction 4, as it was found: one process per node in real time, the
    controller killed with SIGKILL during a ptp. The command fails with the reason within
    the heartbeat timeout (3 s) and a heartbeat period; a motion sent while it is down is
    refused with the reason; the controller started again, a ptp succeeds."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import String

    from tests.integration.session import write_config
    from uarm_msgs_py.controller_msgs import parse_controller_status
    from uarm_msgs_py.names import CONTROLLER_STATUS, DIAGNOSTICS, SEQUENCER_COMMAND, SEQUENCER_STATUS
    from uarm_msgs_py.qos import COMMAND_QOS, STATUS_QOS
    from uarm_msgs_py.status import State, is_tagged, parse_status, tag_command

    # one process per node: a process joining (the restarted controller) can stall a node's
    # loop ~333 ms (README, "A process joining or leaving"), above the default 25 ms limit
    cfg = write_config(tmp_path / "graph.yaml", controller={"stale_cycles": 500})
    names = ("plant", "encoder", "actuator", "trajectory", "controller", "sequencer")
    procs = {n: start([f"uarm_ros.{n}", "--config", str(cfg)]) for n in names}
    events: list = []
    seq_says: dict[str, str] = {}

    def on_diag(msg) -> None:
        for st in msg.status:
            if st.name == "sequencer":
                seq_says.update({kv.key: kv.value for kv in st.values})

    try:
        with ros_context() as ctx:
            node = Node("kill_9_user", context=ctx)
            node.create_subscription(String, SEQUENCER_STATUS,
                                     lambda m: events.append(parse_status(m.data)), STATUS_QOS)
            node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, STATE_LOG_QOS)
            controller: list = []
            node.create_subscription(String, CONTROLLER_STATUS,
                                     lambda m: controller.append(parse_controller_status(m.data)),
                                     STATUS_QOS)
            pub = node.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
            ex = make_executor(ctx)
            ex.add_node(node)

            def end(c: str):
                return next((e for e in events if is_tagged(e, c) and e.terminal), None)

            def run(text: str, c: str, timeout: float = 180):
                pub.publish(String(data=tag_command(text, c)))
                assert spin_until(ex, lambda: end(c) is not None, timeout), \
                    [e.to_json() for e in events if is_tagged(e, c)]
                return end(c)

            assert spin_until(ex, lambda: seq_says.get("controller") == "alive"
                              and seq_says.get("joint_state") == "yes"
                              and pub.get_subscription_count() > 0, timeout=120), seq_says
            pub.publish(String(data=tag_command("ptp(60, 60, 60)", "long")))
            assert spin_until(ex, lambda: any(is_tagged(e, "long") and e.task
                                              for e in events), timeout=60), \
                ([e.to_json() for e in events if is_tagged(e, "long")], seq_says)
            # the guard predicts the motion first (in the planning worker): the controller is
            # killed once it runs the ptp goal, not before the goal is sent
            assert spin_until(ex, lambda: any(c.kind == "ptp" and not c.terminal
                                              for c in controller), timeout=60), \
                ([e.to_json() for e in events if is_tagged(e, "long")], seq_says)
            procs["controller"].kill()                  # SIGKILL
            killed_at = time.monotonic()
            assert spin_until(ex, lambda: end("long") is not None, timeout=30)
            lost_after = time.monotonic() - killed_at
            first = end("long")
            assert first.state is State.FAILED
            # the heartbeat's timeout names the dead node; on a starved machine (two CPU hogs
            # on the 2 cores) the goal's answer can reach the sequencer later than its 1 s
            # ack timeout, which then fails the command first, as rightly
            assert first.message.startswith((
                "the controller stopped: no heartbeat from node 'controller' on "
                "/uarm/diagnostics for ", "the controller did not answer goal ")), first.message
            assert lost_after < 3.0 + 1.0 + 3.0, lost_after   # timeout, period, margin
            # taken for dead (the ack timeout can end the command before the heartbeat's)
            assert spin_until(ex, lambda: seq_says.get("controller") == "down", timeout=30)
            refused = run("move(1, 10, 1)", "while_down")
            assert refused.state is State.FAILED and "the controller stopped" in refused.message
            assert run("wait(0.2)", "wait").state is State.SUCCEEDED   # needs no controller
            assert spin_until(ex, lambda: seq_says.get("controller") == "down", timeout=30)
            procs["controller"] = start(["uarm_ros.controller", "--config", str(cfg)])
            assert spin_until(ex, lambda: seq_says.get("controller") == "alive", timeout=120)
            again = run("ptp(0, 0, 0)", "again")
            assert again.state is State.SUCCEEDED, again.message
            ex.shutdown()
            node.destroy_node()
    finally:
        codes = {n: stop(p) for n, p in procs.items()}
    print(f"\nkill -9 of the controller: the running ptp failed {lost_after:.2f} s later: "
          f"{first.message}")
    assert all(rc == 0 for rc, _ in codes.values()), {n: c for n, (c, _) in codes.items()}
