"""Issue 13's reproductions through the real graph in lockstep (plant, encoder, actuator,
trajectory, controller, sequencer on one in-process executor), each with its intended
answer and the graph running a valid ``ptp`` afterwards:

- texts beyond the limits (a nesting of 400, a 1 MB list, a non-ASCII digit, durations of
  1e308 s and 1e-300 s): rejected with the limit named, nothing sent to the controller;
- a power cut (joint 1 outside +-120 deg): every motion refused with how to recover,
  ``reset(0, 0, 0)`` puts the simulated arm back, the next ``ptp`` succeeds;
- a dead controller (the node destroyed without its on_stop, as a SIGKILL leaves it; the
  processes test kills it with SIGKILL): the
  running ``ptp`` fails with the reason within the heartbeat timeout, a new motion is
  refused with it, and once the controller is started again a ``ptp`` succeeds.
"""

from __future__ import annotations

import math
import time

import numpy as np

from tests.integration.session import COUNT, Session, write_config
from uarm_msgs_py.status import State

LIMITS = [
    ("seq(" * 400 + "wait(0.05)" + ")" * 400, "nested deeper than 32 levels, the limit"),
    ("lock(" + "2," * 524288 + "2)", "characters; the limit is 4096 (it starts 'lock(2,2,"),
    ("ptp(\uff19\uff10, 90, 90)", "(U+FF19 (FULLWIDTH DIGIT NINE), a non-ASCII digit"),
    ("wait(1e308)", "is outside the limits of durations, [1 ms, 3600 s]"),
    ("move(1, 30, 1e308s)", "is outside the limits of durations, [1 ms, 3600 s]"),
    ("move(1, 30, 1e-300s)", "is outside the limits of durations, [1 ms, 3600 s]"),
    ("wait(0.2) \x1b[2J", "character U+001B is not allowed"),
]


def test_texts_beyond_the_limits_are_rejected_and_the_graph_runs_a_ptp_after(ctx, tmp_path):
    """Issue 13, reproductions 1, 2 and 7: a nesting of 400 killed the graph (RecursionError),
    a 1 MB list froze it, a non-ASCII digit and durations of 1e308 s or 1e-300 s were
    accepted. Each is rejected naming the limit, quoting an excerpt only, with nothing sent
    to the controller; then ptp(10, 0, 0) runs."""
    with Session(ctx, write_config(tmp_path / "graph.yaml")) as s:
        for text, why in LIMITS:
            before = len(s.controller)
            cid = s.send(text)
            (event,) = s.of(cid)
            assert event.state is State.REJECTED and why in event.message, event.message
            assert len(event.message) < 300             # an excerpt, never the input
            assert len(event.command) < 300 or len(text) < 4096
            assert len(s.controller) == before
        cid, end = s.run("ptp(10, 0, 0)")
        assert end.state is State.SUCCEEDED, end.message
        assert abs(s.graph.plant_node.state.q[0] - math.radians(10)) <= COUNT


def test_a_power_cut_says_how_to_recover_and_reset_recovers(ctx, tmp_path):
    """Issue 13, reproduction 9: once joint 1 has left its power range every command
    failed until the plant process restarted. The plant starts at joint 1 = -130 deg."""
    cfg = write_config(tmp_path / "graph.yaml", plant={"q0_deg": [-130.0, 0.0, 0.0]})
    with Session(ctx, cfg) as s:
        assert s.graph.spin_until(lambda: s.graph["sequencer"].joints.value is not None, 60)
        cid, end = s.run("ptp(10, 0, 0)")
        assert end.state is State.FAILED
        assert end.message.startswith("ptp: joint 1 at -129.990 deg")     # the encoder's -130
        assert ("is outside its power range [-120, 120] deg, where its motor is off: to "
                "recover, put the simulated arm back with reset(...) (e.g. reset(0, 0, 0))"
                ) in end.message
        cid, end = s.run("reset(0, 0, 0)")
        assert end.state is State.SUCCEEDED, end.message
        assert end.message == ("the simulated arm is at [0.00, 0.00, 0.00] deg, at rest, "
                               "every brake engaged; the controller holds it")
        plant = s.graph.plant_node
        assert np.all(plant.state.q == 0.0) and plant.resets == 1
        assert plant.sim_time > 0.0                    # the simulated time went on
        cid, end = s.run("ptp(10, 0, 0)")
        assert end.state is State.SUCCEEDED, end.message
        assert abs(plant.state.q[0] - math.radians(10)) <= COUNT
        # the plant refuses what its hardware cannot do, with the reason
        from std_msgs.msg import String

        from uarm_msgs_py.names import PLANT_RESET, PLANT_STATUS
        from uarm_msgs_py.plant_msgs import ResetRequest, parse_reset_status
        from uarm_msgs_py.qos import COMMAND_QOS, STATUS_QOS

        answers = []
        s.node.create_subscription(String, PLANT_STATUS,
                                   lambda m: answers.append(parse_reset_status(m.data)),
                                   STATUS_QOS)
        pub = s.node.create_publisher(String, PLANT_RESET, COMMAND_QOS)
        assert s.graph.spin_until(lambda: pub.get_subscription_count() >= 1, 30)
        pub.publish(String(data=ResetRequest(900, (0.0, 2.5, 0.0)).to_json()))
        assert s.graph.spin_until(lambda: any(a.id == 900 for a in answers), 30)
        (answer,) = [a for a in answers if a.id == 900]
        assert answer.state == "failed"
        assert answer.message == ("joint 2 at 143.239 deg is beyond its mechanical limiters "
                                  "[-120, 120] deg")


def test_a_dead_controller_fails_the_running_command_and_is_taken_back(ctx, tmp_path):
    """Issue 13, reproduction 4: after kill -9 of the controller the running command stayed
    "running" forever, and later commands queued behind it even after a restart. In
    lockstep the run stops with the controller (the plant waits for it): the sequencer's
    wall-clock heartbeat check fails the command all the same."""
    cfg = write_config(tmp_path / "graph.yaml", sequencer={"controller_timeout_s": 2.0})
    with Session(ctx, cfg) as s:
        seq = s.graph["sequencer"]
        assert s.graph.spin_until(lambda: seq._heartbeat is not None, 30)
        cid = s.send("ptp(60, 60, 60)")
        assert s.graph.spin_until(lambda: s.t >= 0.5, timeout=60)
        # as a SIGKILL leaves it: no on_stop, no last status (UarmNode.abandon)
        s.graph.remove("controller", stop=False)
        t0 = time.monotonic()
        end = s.wait(cid, timeout=30)
        lost_after = time.monotonic() - t0
        assert end.state is State.FAILED
        assert end.message.startswith("the controller stopped: no heartbeat from node "
                                      "'controller' on /uarm/diagnostics for ")
        assert end.message.endswith("(controller_timeout_s = 2 s); start it again, then send "
                                    "the command again")
        assert lost_after < 2.0 + 1.0 + 2.0             # timeout, heartbeat period, margin
        cid, end = s.run("move(1, 20, 1)")             # answered while the run waits
        assert end.state is State.FAILED and "the controller stopped" in end.message
        s.graph.add("controller")
        assert s.graph.spin_until(lambda: not seq.robot.controller_down, timeout=30)
        cid, end = s.run("ptp(0, 0, 0)")
        assert end.state is State.SUCCEEDED, end.message
        q = s.graph.plant_node.state.q
        assert np.all(np.abs(q) <= COUNT)


def test_a_controller_restarted_within_the_timeout_fails_the_running_command(ctx, tmp_path):
    """Killed and started again at once (a supervisor restarting it): its heartbeat never
    stops for the timeout, but its status publisher is a new one, and the goal it was
    running is lost with it: the command fails saying so; the next one runs."""
    with Session(ctx, write_config(tmp_path / "graph.yaml")) as s:
        seq = s.graph["sequencer"]
        assert s.graph.spin_until(lambda: bool(seq._controller_gids), timeout=60)
        cid = s.send("ptp(60, 60, 60)")
        assert s.graph.spin_until(lambda: s.t >= 0.5, timeout=60)
        s.graph.remove("controller", stop=False)       # as a SIGKILL leaves it
        s.graph.add("controller")
        end = s.wait(cid, timeout=60)
        assert end.state is State.FAILED
        assert end.message == ("the controller restarted (a new publisher of "
                               "/uarm/controller/status): the goal it was running is lost; "
                               "send the command again")
        cid, end = s.run("ptp(0, 0, 0)")
        assert end.state is State.SUCCEEDED, end.message
