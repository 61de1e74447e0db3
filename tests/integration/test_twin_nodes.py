"""A second process under a node's name (a ``python -m uarm_ros.controller`` started beside
a running graph: both would follow every goal and drive the actuator in turn). The
sequencer tells the two apart by the heartbeats' ``hardware_id``: the running command
fails, motions are refused naming both, and they are accepted again once one is gone. The
twin here is a heartbeat publisher under the name ``controller`` from another "process"."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType

from tests.integration.session import Session, write_config
from uarm_msgs_py.names import DIAGNOSTICS
from uarm_msgs_py.qos import STATE_QOS
from uarm_msgs_py.status import State

TWIN = "elsewhere:4242:1"


def test_a_second_controller_fails_the_command_and_refuses_motions_until_it_is_gone(ctx,
                                                                                     tmp_path):
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg) as s:
        real = s.graph["controller"].instance
        assert real.count(":") == 2
        pub = s.node.create_publisher(DiagnosticArray, DIAGNOSTICS, STATE_QOS)
        beating = [True]

        def twin_beat() -> None:
            if beating[0]:
                pub.publish(DiagnosticArray(status=[DiagnosticStatus(
                    name="controller", hardware_id=TWIN, message="real time")]))
        s.node.create_timer(1.0, twin_beat, clock=Clock(clock_type=ClockType.STEADY_TIME))
        cid = s.send("move(1, 30, 20)")             # long: the twin appears during it
        end = s.wait(cid)
        assert end.state is State.FAILED
        assert end.message.startswith("two nodes named 'controller' are running: heartbeats "
                                      "on /uarm/diagnostics come from "), end.message
        assert TWIN in end.message and real in end.message
        assert "stop one, then send the command again" in end.message
        # the controller was told to hold: its status of the hold, after the failed follow
        assert s.graph.spin_until(lambda: any(c.kind == "hold" for c in s.controller), 30)
        _, refused = s.run("ptp(10, 0, 0)")
        assert refused.state is State.FAILED and "two nodes named 'controller'" in \
            refused.message
        beating[0] = False                          # the twin stopped
        assert s.graph.spin_until(
            lambda: s.graph["sequencer"].robot.controller_down == "", timeout=30)
        _, again = s.run("ptp(10, 0, 0)")
        assert again.state is State.SUCCEEDED, again.message
