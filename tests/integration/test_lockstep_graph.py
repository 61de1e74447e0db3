"""The real nodes on one in-process executor in lockstep (uarm_ros.lockstep): the loop
plant -> encoder -> stand-in controller -> actuator -> plant closes and reaches a joint-1
set-point; two runs give identical joint states; the watchdog engages the brakes within
two actuator cycles; a node restarted mid-run; a hold pauses the run. No fixed sleeps:
every wait spins until a condition, with a timeout."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState

from tests.nodes.standin import GoalSender, StandInController
from uarm_msgs_py.convert import msg_to_actuation, msg_to_joint_state
from uarm_msgs_py.names import ACTUATOR_ACTUATION, JOINT_STATES
from uarm_msgs_py.qos import STATE_LOG_QOS
from uarm_ros.nodes.bringup import Graph

STANDINS = {"controller": "tests.nodes.standin:StandInController",
            "sequencer": "tests.nodes.standin:GoalSender"}
COUNT = 2 * math.pi / 4096           # one encoder count, rad (section 4.8.1)
DT = 1e-3
TIMEOUT = 60.0


class Log:
    """Every message of a topic, with its stamp (a plain node: not a lockstep member)."""

    def __init__(self, graph: Graph, topic: str, convert):
        self.items: list = []
        self.node = Node(f"log_{topic.replace('/', '_').strip('_')}", context=graph.context)
        self.node.create_subscription(JointState, topic, lambda m: self.items.append(convert(m)),
                                      STATE_LOG_QOS)
        graph.executor.add_node(self.node)

    def until(self, t: float) -> list:
        return [x for x in self.items if x.t <= t + 1e-9]


def joint_states(m):
    js = msg_to_joint_state(m, 3)
    return js._replace(q=tuple(js.q), qd=tuple(js.qd), tau=tuple(js.tau))


def goal_json(deg: float, duration: float) -> str:
    return json.dumps({"id": 1, "joints": [1], "target": [math.radians(deg)],
                       "duration": duration, "profile": "quintic"})


SERVO_1KHZ = {n: {"rate_hz": 1000.0} for n in ("encoder", "controller", "actuator")}


def loop_graph(ctx, **overrides) -> Graph:
    over = {"sequencer": {"goals": [goal_json(30.0, 1.0)], "send_at_s": [0.1]}}
    for k, v in overrides.items():
        over.setdefault(k, {}).update(v)
    return Graph(["plant", "encoder", "actuator", "trajectory", "controller", "sequencer"],
                 lockstep=True, context=ctx, node_classes=STANDINS, overrides=over)


def run_to(graph: Graph, t: float) -> None:
    assert graph.spin_until(lambda: graph.plant_node.sim_time >= t - 1e-9, timeout=TIMEOUT), \
        f"lockstep stalled at t = {graph.plant_node.sim_time} s"


def test_the_loop_closes_and_reaches_the_joint_1_set_point(ctx):
    with loop_graph(ctx) as g:
        log = Log(g, JOINT_STATES, joint_states)
        assert isinstance(g["controller"], StandInController)
        run_to(g, 1.6)
        seq: GoalSender = g["sequencer"]
        assert [s.state for s in seq.statuses] == ["running", "finished"]
        # the goal sent in the sequencer's cycle at 0.100 s starts at the trajectory's next
        # tick, 0.110 s, and ends 1 s later
        assert seq.statuses[0].t_end == pytest.approx(1.11)
        q = g.plant_node.state.q
        assert abs(q[0] - math.radians(30.0)) <= COUNT            # within one encoder count
        assert np.all(np.abs(q[1:]) < g.plant_node.simulator.config.slip_threshold)   # held by brakes
        assert g.spin_until(lambda: bool(log.until(1.5)) and log.items[-1].t >= 1.5, TIMEOUT)
        last = log.until(1.5)[-1]
        assert abs(last.q[0] - math.radians(30.0)) <= COUNT
        assert g["actuator"].trips == 0
        report = g.close()
    assert report["actuator_brakes"] and report["actuator_torque_zero"] and report["plant_brakes"]


def test_two_lockstep_runs_give_identical_joint_states(ctx):
    runs = []
    for _ in range(2):
        with loop_graph(ctx) as g:
            rate = g["encoder"].p.rate_hz
            log = Log(g, JOINT_STATES, joint_states)
            run_to(g, 0.62)
            assert g.spin_until(lambda log=log: any(x.t >= 0.6 for x in log.items), TIMEOUT)
            runs.append(log.until(0.6))
    first, second = runs
    period = 1.0 / rate                                         # the encoder's (config)
    n = round(0.6 / period) + 1
    assert [x.t for x in first] == pytest.approx([k * period for k in range(n)], abs=1e-12)
    assert first == second                                      # bit for bit
    assert max(abs(x.qd[0]) for x in first) > 0.1               # the arm did move


def test_the_watchdog_engages_the_brakes_within_two_actuator_cycles(ctx):
    """The controller asks to leave the run at its cycle at 0.200 s; the plant takes it out
    at the tick boundary after the request reaches it (the run waits for the controller
    until then), from when it is silent. With a timeout of two cycles (2 ms) the actuator
    still forwards the last command one tick later and sends every brake engaged and zero
    torque from two ticks later on."""
    over = {n: dict(v) for n, v in SERVO_1KHZ.items()}
    over["controller"].update(setpoint_deg=20.0, follow_reference=False, stop_at_s=0.2)
    over["actuator"]["watchdog_cycles"] = 2                    # 2 ms at 1 kHz
    with Graph(["plant", "encoder", "actuator", "controller"], lockstep=True, context=ctx,
               node_classes=STANDINS, overrides=over) as g:
        log = Log(g, ACTUATOR_ACTUATION, lambda m: msg_to_actuation(m, 3))
        assert g.spin_until(lambda: g["controller"].leaving and "controller" not in
                            g.plant_node.lockstep_master.members, TIMEOUT)
        last = round(g["controller"].last_stamp_ns / 1e6)       # its last tick
        run_to(g, (last + 40) * DT)
        assert g.spin_until(lambda: any(x.t >= (last + 39) * DT for x in log.items), TIMEOUT)
        by_t = {round(x.t / DT): x for x in log.items}
        assert last >= 200 and "controller" not in g.plant_node.lockstep_master.members
        assert by_t[last].tau[0] != 0.0
        assert by_t[last + 1].tau.tolist() == by_t[last].tau.tolist()   # age 1 ms < 2 ms
        for k in range(last + 2, last + 40):
            assert by_t[k].tau.tolist() == [0.0, 0.0, 0.0], k
            assert by_t[k].brakes.tolist() == [False, True, True], k
        assert g["actuator"].tripped and g["actuator"].trips == 1
        assert g.plant_node.command.tau.tolist() == [0.0, 0.0, 0.0]


def test_a_node_restarted_mid_run_and_the_loop_resumes(ctx):
    with Graph(["plant", "encoder", "actuator", "controller"], lockstep=True, context=ctx,
               node_classes=STANDINS,
               overrides={"controller": {"setpoint_deg": 10.0, "follow_reference": False}}) as g:
        run_to(g, 0.3)
        period = round(g.plant_node.p.rate_hz / g["encoder"].p.rate_hz)   # plant steps per cycle
        g.remove("encoder")
        k = g.plant_node.lockstep_master.k
        g.spin_for(0.3)                      # without its encoder the run waits: at most
        assert g.plant_node.lockstep_master.k <= k + period       # until the encoder's next tick
        encoder = g.add("encoder")
        t_back = g.plant_node.sim_time
        run_to(g, t_back + 0.5)
        # every cycle of the 0.5 s since it came back (its first at the tick the run waited at)
        assert encoder.published >= round(0.5 * encoder.p.rate_hz)
        assert abs(g.plant_node.state.q[0] - math.radians(10.0)) <= 2 * COUNT
        assert g.plant_node.lockstep_master.k >= round((t_back + 0.5) / DT)


def test_a_hold_pauses_the_run_until_released(ctx):
    with Graph(["plant", "encoder", "actuator", "controller", "sequencer"], lockstep=True,
               context=ctx, node_classes=STANDINS,
               overrides={"sequencer": {"goals": ["{}"], "send_at_s": [10.0]},
                          "controller": {"follow_reference": False}}) as g:
        run_to(g, 0.1)
        seq = g["sequencer"]
        seq.lockstep_hold(True)
        assert g.spin_until(lambda: "sequencer" in g.plant_node.lockstep_master.holds, TIMEOUT)
        k = g.plant_node.lockstep_master.k
        g.spin_for(0.2)
        assert g.plant_node.lockstep_master.k == k
        seq.lockstep_hold(False)
        run_to(g, k * DT + 0.1)


def test_mixed_rates_a_1khz_controller_on_500hz_joint_states(ctx):
    """Every lockstep output is stamped with its own tick, so rates may differ: at odd ticks
    the 1 kHz controller reads the joint state of the even tick before."""
    over = {"encoder": {"rate_hz": 500.0}, "controller": {"rate_hz": 1000.0,
            "setpoint_deg": 10.0, "follow_reference": False}, "actuator": {"rate_hz": 1000.0}}
    with Graph(["plant", "encoder", "actuator", "controller"], lockstep=True, context=ctx,
               node_classes=STANDINS, overrides=over) as g:
        run_to(g, 0.8)
        sent = g["controller"].sent                  # (a tick may be under way: +-1)
        assert abs(sent - g["actuator"].stats.cycles) <= 1 and sent >= 800       # every tick
        assert g["encoder"].published == pytest.approx(sent / 2, abs=1)          # every other
        assert abs(g.plant_node.state.q[0] - math.radians(10.0)) <= 2 * COUNT
        assert not [k for n in g.nodes.values() for k in n._warned if k.startswith("stamp:")]
