"""Each node's message conversion and parameter validation, cycle by cycle (``run_cycle``
drives a node without spinning); the base's parameter handling through rclpy."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from uarm_msgs_py.convert import (
    actuation_to_msg,
    counts_to_msg,
    joint_state_to_msg,
    msg_to_actuation,
    msg_to_counts,
    msg_to_joint_state,
    msg_to_reference,
    stamp_from_seconds,
)
from uarm_msgs_py.trajectory_goal import parse_goal_status
from uarm_ros.model import Arm
from uarm_ros.nodes.actuator_node import ActuatorNode
from uarm_ros.nodes.base import Tick
from uarm_ros.nodes.encoder_node import EncoderNode
from uarm_ros.nodes.params import ParamError
from uarm_ros.nodes.plant_node import PlantNode
from uarm_ros.nodes.trajectory_node import TrajectoryNode
from uarm_ros.sensing import VelocityEstimator

RES = 2 * math.pi / 4096          # one encoder count (section 4.8.1)


# ------------------------------------------------------------------ base: parameters
def test_a_bad_value_is_refused_with_its_reason_and_changes_nothing(make):
    enc = make(EncoderNode, rate_hz=400.0)
    [result] = enc.set_parameters([Parameter("rate_hz", value=-1.0)])
    assert not result.successful and result.reason == "rate_hz: -1.0 Hz; must be > 0"
    assert enc.p.rate_hz == 400.0 and enc.get_parameter("rate_hz").value == 400.0
    [result] = enc.set_parameters([Parameter("cutoff_hz", value=5.0)])
    assert not result.successful and "read-only parameter: cutoff_hz" in result.reason


def test_a_good_rate_changes_the_cycle_period(make):
    enc = make(EncoderNode)
    [result] = enc.set_parameters([Parameter("rate_hz", value=500.0)])
    assert result.successful and enc.p.rate_hz == 500.0
    assert enc.driver.kind == "timer" and enc.driver.timer.timer_period_ns == 2_000_000


def test_cross_parameter_rules_refuse_with_a_reason(make):
    act = make(ActuatorNode)
    [result] = act.set_parameters([Parameter("torque_limit", value=[10.0, 5.0])])
    assert not result.successful
    assert result.reason == ("torque_limit: 2 values; give one for every active joint or one "
                             "per active joint [1]")
    [result] = act.set_parameters([Parameter("torque_limit", value=[10.0])])
    assert result.successful and act.limiter.limits.tolist() == 10.0


def test_descriptors_document_unit_and_constraints(make):
    act = make(ActuatorNode)
    [d] = act.describe_parameters(["torque_limit"])
    assert "[N m]" in d.description and d.additional_constraints == "> 0"
    [d] = act.describe_parameters(["watchdog_cycles"])
    assert d.additional_constraints == ">= 2"
    [d] = act.describe_parameters(["arm"])
    assert d.read_only


def test_overrides_are_validated_at_construction(ctx):
    with pytest.raises(ParamError, match=r"cutoff_hz: 0.0 Hz; must be > 0"):
        EncoderNode(context=ctx, overrides={"cutoff_hz": 0})
    with pytest.raises(ParamError, match=r"encoder: unknown parameter\(s\) \['cutof_hz'\]"):
        EncoderNode(context=ctx, overrides={"cutof_hz": 10.0})
    with pytest.raises(ParamError, match=r"use_sim_time: a lockstep node's clock is set by"):
        EncoderNode(context=ctx, overrides={"use_sim_time": True}, lockstep=True)


# ------------------------------------------------------------------ encoder
def counts_msg(counts, t, tau=None):
    return counts_to_msg(np.array(counts, dtype=np.int64), stamp_from_seconds(t), tau=tau)


def test_encoder_turns_counts_into_angles_and_filtered_velocities(make):
    """Section 4.8.1: 4096 counts/rev; velocity by backward difference and a first-order
    low-pass filter (20 Hz); checked against uarm_ros.sensing's estimator on the same
    samples, and the first step against its closed form."""
    enc = make(EncoderNode)
    ref = VelocityEstimator(3, 20.0)
    samples = [([0, 0, 0], 1.0), ([4, -2, 0], 1.001), ([10, -2, 1], 1.002), ([10, -2, 1], 1.003)]
    for k, (c, t) in enumerate(samples):
        enc.counts.receive(counts_msg(c, t, tau=[2.5, 0.0, 0.0]))
        enc.run_cycle(t)
        js = msg_to_joint_state(enc.joint_states.last, 3)
        q = np.array(c) * RES
        assert js.t == pytest.approx(t, abs=1e-9)
        np.testing.assert_array_equal(js.q, q)                            # exact
        np.testing.assert_allclose(js.qd, ref.update(q, t - 1.0), rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(js.tau, [2.5, 0.0, 0.0])            # applied torque
        if k == 1:
            alpha = -math.expm1(-1e-3 * 2 * math.pi * 20.0)
            assert js.qd[0] == pytest.approx(alpha * 4 * RES / 1e-3, rel=1e-6)
    assert enc.published == 4


def test_encoder_publishes_nothing_without_a_new_sample_and_refuses_bad_counts(make):
    enc = make(EncoderNode)
    enc.counts.receive(counts_msg([1, 2, 3], 0.5))
    enc.run_cycle(0.5)
    enc.run_cycle(0.501)                       # no new counts: the state keeps its value
    assert enc.published == 1
    bad = JointState(name=["joint1", "joint2", "joint3"], position=[1.0, 2.5, 0.0])
    enc.counts.receive(bad)
    assert enc.counts.refused == 1 and "are not whole counts" in enc.counts.error
    enc.counts.receive(counts_msg([1, 2], 0.502))
    assert enc.counts.refused == 2 and "expected 3 joints" in enc.counts.error


# ------------------------------------------------------------------ actuator
def command(tau, brakes, t):
    return actuation_to_msg(np.array(tau, float), np.array(brakes, bool), stamp_from_seconds(t))


def test_actuator_limits_torque_and_reports_it(make):
    act = make(ActuatorNode, torque_limit=[15.0])
    statuses = []
    act.status.publish = lambda m: statuses.append(json.loads(m.data))   # capture
    act.command.receive(command([20.0, 0, 0], [False, True, False], 2.0))
    act.run_cycle(Tick(0, act.command.time_ns, act.command.time_ns * 1e-9))
    out = msg_to_actuation(act.actuation.last, 3)
    assert out.tau.tolist() == [15.0, 0.0, 0.0]                  # |tau| <= 15 N m
    assert out.brakes.tolist() == [False, True, False]
    assert out.t == pytest.approx(2.0)                           # the joint state's stamp
    assert statuses[-1]["limited"] == [1] and statuses[-1]["watchdog"] == "ok"
    assert act.limiter.count == 1


def test_actuator_drops_what_the_hardware_cannot_do(make):
    act = make(ActuatorNode)
    act.command.receive(command([1.0, 3.0, 0], [True, True, False], 2.0))
    act.run_cycle(Tick(0, act.command.time_ns, 0.0))
    out = msg_to_actuation(act.actuation.last, 3)
    assert out.tau.tolist() == [1.0, 0.0, 0.0]                   # no motor at joint 2
    assert out.brakes.tolist() == [False, True, False]           # no brake at joint 1
    assert act.ignored_cycles == 1


def test_actuator_watchdog_trips_at_the_timeout_and_recovers(make):
    act = make(ActuatorNode, rate_hz=1000.0, watchdog_cycles=2)    # 2 ms
    act.run_cycle(Tick(0, 0, 0.0))                                # no command ever: safe
    out = msg_to_actuation(act.actuation.last, 3)
    assert out.tau.tolist() == [0.0] * 3 and out.brakes.tolist() == [False, True, True]
    act.command.receive(command([2.0, 0, 0], [False, False, False], 1.0))
    act.run_cycle(Tick(1, act.now_ns(), 0.0))                 # takes it: forwarded
    t0 = act.command.time_ns                                      # its arrival (node clock)
    assert msg_to_actuation(act.actuation.last, 3).tau[0] == 2.0 and not act.tripped
    act.run_cycle(Tick(1, t0 + 1_999_999, 0.0))                   # younger than the timeout
    assert msg_to_actuation(act.actuation.last, 3).tau[0] == 2.0 and not act.tripped
    act.run_cycle(Tick(2, t0 + 2_000_000, 0.0))                   # reached it: safe
    out = msg_to_actuation(act.actuation.last, 3)
    assert act.tripped and out.tau.tolist() == [0.0] * 3
    assert out.brakes.tolist() == [False, True, True]
    act.command.receive(command([1.0, 0, 0], [False, False, False], 1.1))
    act.run_cycle(Tick(3, act.command.time_ns, 0.0))
    assert not act.tripped and msg_to_actuation(act.actuation.last, 3).tau[0] == 1.0


def test_actuator_watchdog_lets_queued_commands_in_after_its_own_stall(make):
    """Issue 13: the watchdog tripped under ordinary load. A cycle that comes more than
    half the timeout after the node's previous one (the process was stalled: the queued
    command has not been handed over yet) publishes nothing and does not trip; the next
    cycle judges: the command that arrives meanwhile keeps the arm going, and without one
    it trips. One deferral in a row."""
    act = make(ActuatorNode, rate_hz=1000.0, watchdog_cycles=20)   # 20 ms
    act.command.receive(command([2.0, 0, 0], [False, False, False], 1.0))
    act.run_cycle(Tick(0, act.now_ns(), 0.0))
    t0 = act.command.time_ns                                      # its arrival (node clock)
    act.run_cycle(Tick(0, t0 + 1_000_000, 0.0))
    first = act.actuation.last
    act.run_cycle(Tick(1, t0 + 60_000_000, 0.0))                 # 59 ms after its last cycle
    assert not act.tripped and act.actuation.last is first       # nothing published
    act.run_cycle(Tick(2, t0 + 61_000_000, 0.0))                 # no command came: trips
    assert act.tripped and msg_to_actuation(act.actuation.last, 3).tau.tolist() == [0.0] * 3
    act.command.receive(command([1.0, 0, 0], [False, False, False], 1.1))
    act.run_cycle(Tick(3, act.now_ns(), 0.0))
    t1 = act.command.time_ns
    assert not act.tripped
    act.run_cycle(Tick(4, t1 + 50_000_000, 0.0))                 # stalled, 50 ms: deferred
    assert not act.tripped and act.trips == 1
    act.command.receive(command([1.5, 0, 0], [False, False, False], 1.2))   # queued one
    act.run_cycle(Tick(5, act.now_ns(), 0.0))
    assert not act.tripped and act.trips == 1
    assert msg_to_actuation(act.actuation.last, 3).tau[0] == 1.5


def test_actuator_watchdog_timeout_derives_from_the_rate(make):
    act = make(ActuatorNode, rate_hz=500.0, watchdog_cycles=25)
    assert act.watchdog_timeout_s == pytest.approx(0.05)
    act.set_parameters([Parameter("rate_hz", value=1000.0)])
    assert act.watchdog_timeout_s == pytest.approx(0.025)


def test_actuator_cycle_that_raises_sends_the_safe_command(make):
    act = make(ActuatorNode)
    act.command.receive(command([2.0, 0, 0], [False, False, False], 1.0))
    act.run_cycle(Tick(0, act.command.time_ns, 0.0))
    assert msg_to_actuation(act.actuation.last, 3).tau[0] == 2.0

    def broken(*_):
        raise FloatingPointError("limiter broke")

    act.limiter.limit = broken
    act.command.receive(command([3.0, 0, 0], [False, False, False], 1.001))
    act.run_cycle(Tick(1, act.command.time_ns, 0.0))             # contained
    out = msg_to_actuation(act.actuation.last, 3)
    assert out.tau.tolist() == [0.0] * 3 and out.brakes.tolist() == [False, True, True]
    assert act.faults == {"cycle": 1} and act.tripped


def test_actuator_stop_sends_brakes_engaged_and_zero_torque(make):
    act = make(ActuatorNode)
    act.command.receive(command([2.0, 0, 0], [False, False, False], 1.0))
    act.run_cycle(Tick(0, act.command.time_ns, 0.0))
    act.stop()
    out = msg_to_actuation(act.actuation.last, 3)
    assert out.tau.tolist() == [0.0] * 3 and out.brakes.tolist() == [False, True, True]


# ------------------------------------------------------------------ plant
def test_plant_steps_with_the_held_command_and_reports_counts_and_torque(make):
    plant = make(PlantNode, q0_deg=[10.0, 0.0, 0.0])
    assert plant.state.brakes.tolist() == [True, True]            # safe until commanded
    plant.run_cycle(1.0)                                          # first cycle: origin
    plant.actuation.receive(command([1.0, 0, 0], [False, True, True], 1.0))
    plant.run_cycle(1.003)                                        # 3 ms later: 3 steps
    assert plant.sim_time == pytest.approx(0.003)
    c = msg_to_counts(plant.counts_out.last, 3)
    assert c.tau.tolist() == [1.0, 0.0, 0.0]                      # applied at joint 1
    # 10 deg = 113.78 counts; 1 N m for 3 ms moves joint 1 by ~1e-5 rad, far below a count
    assert c.counts.tolist() == [114, 0, 0]
    plant.run_cycle(1.053)                                        # 50 ms late: catch up 10
    assert plant.sim_time == pytest.approx(0.013) and plant.overrun_steps == 40


def test_plant_cuts_the_drive_when_actuation_stops_and_follows_it_again(make, monkeypatch):
    """Issue 13: a dead actuator left the plant holding its last command (torque on,
    brake released). No fresh actuation for actuation_timeout_cycles steps (10 ms here):
    zero torque, every brake engaged, reported; commands again: followed. A cycle that
    comes more than half the timeout after the previous one keeps the held command once.
    The node's clock is the test's (arrivals and cycles at stated times): on the wall clock
    the second command's arrival moved with the machine's speed (an idle machine ran the
    cycles before it in under 2 ms, and its age at the cycle 'at 12 ms' was over 10 ms)."""
    plant = make(PlantNode, actuation_timeout_cycles=10)          # 10 ms at 1 kHz
    assert plant.actuation_timeout_s == pytest.approx(0.010)
    t0 = plant.now_ns()
    clock = [t0]
    monkeypatch.setattr(plant, "now_ns", lambda: clock[0])

    def at(k: int, ns: int) -> Tick:
        clock[0] = ns
        return Tick(k, ns, 0.0)

    plant.actuation.receive(command([1.0, 0, 0], [False, False, True], 1.0))
    plant.run_cycle(at(0, t0))                                    # takes it (the origin)
    assert plant.actuation.time_ns == t0                          # its arrival (node clock)
    for ms in range(1, 10):                                       # every 1 ms: followed
        plant.run_cycle(at(ms, t0 + ms * 1_000_000))
    assert not plant.actuation_timed_out
    assert msg_to_counts(plant.counts_out.last, 3).tau.tolist() == [1.0, 0.0, 0.0]
    assert plant.state.brakes.tolist() == [False, True]
    plant.run_cycle(at(10, t0 + 10_000_000))                      # reached it: cut
    assert plant.actuation_timed_out and plant.actuation_timeouts == 1
    assert plant.actuation_timeout_at_ns == t0 + 10_000_000
    assert msg_to_counts(plant.counts_out.last, 3).tau.tolist() == [0.0, 0.0, 0.0]
    assert plant.state.brakes.tolist() == [True, True]
    d = plant.diagnostics()
    assert d["actuation"] == "timeout" and d["actuation_timeouts"] == 1
    assert d["brakes_engaged"] is True and d["torque_zero"] is True
    plant.run_cycle(at(11, t0 + 11_000_000))                      # stays cut, counted once
    assert plant.actuation_timeouts == 1
    t1 = t0 + 11_500_000
    clock[0] = t1
    plant.actuation.receive(command([0.5, 0, 0], [False, True, False], 1.1))
    plant.run_cycle(at(12, t0 + 12_000_000))                      # commands again
    assert plant.actuation.time_ns == t1
    assert not plant.actuation_timed_out
    assert msg_to_counts(plant.counts_out.last, 3).tau.tolist() == [0.5, 0.0, 0.0]
    assert plant.state.brakes.tolist() == [True, False]
    assert plant.diagnostics()["actuation"] == "ok"
    plant.run_cycle(at(13, t1 + 30_000_000))                      # the plant stalled 30 ms
    assert not plant.actuation_timed_out                          # held once, not judged
    assert plant.actuation_timeouts == 1
    plant.run_cycle(at(14, t1 + 31_000_000))                      # none came: cut
    assert plant.actuation_timed_out and plant.actuation_timeouts == 2


def test_plant_ignores_torque_of_joints_without_a_motor(make):
    plant = make(PlantNode)
    plant.run_cycle(1.0)
    plant.actuation.receive(command([0.5, 4.0, 0], [False, True, True], 1.0))
    plant.run_cycle(1.001)
    assert msg_to_counts(plant.counts_out.last, 3).tau.tolist() == [0.5, 0.0, 0.0]
    assert "tau_passive" in plant._warned


def test_plant_publishes_the_urdf_of_its_arm(make):
    plant = make(PlantNode)
    assert plant.description_out.last.data == Arm.from_yaml("config/arms/uarm3.yaml").to_urdf()


# ------------------------------------------------------------------ trajectory
def joints(q, t):
    return joint_state_to_msg(np.array(q, float), np.zeros(3), np.zeros(3), stamp_from_seconds(t))


def goal(**kw):
    return String(data=json.dumps(kw))


def quintic(q0, qf, t0, tf, t):
    """q0 + (qf - q0)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t0)/(tf - t0) (chapter 5)."""
    s = min(max((t - t0) / (tf - t0), 0.0), 1.0)
    return q0 + (qf - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)


@pytest.fixture
def traj(make):
    node = make(TrajectoryNode)
    statuses = []
    node.status.publish = lambda m: statuses.append(parse_goal_status(m.data))
    node.statuses = statuses
    return node


def test_trajectory_holds_the_controlled_joints_where_they_are(traj):
    traj.run_cycle(1.0)
    assert traj.reference.last is None                            # no joint state yet
    traj.joints.receive(joints([0.3, 0.1, 0.0], 1.0))
    traj.run_cycle(1.01)
    ref = msg_to_reference(traj.reference.last)
    assert ref.names == ("joint1",) and ref.q.tolist() == [0.3] and ref.qd.tolist() == [0.0]
    assert ref.t == pytest.approx(1.01)


def test_trajectory_follows_a_quintic_goal_and_reports_its_end(traj):
    traj.joints.receive(joints([0.2, 0.0, 0.0], 1.0))
    traj.run_cycle(1.0)
    traj.goal_in.receive(goal(id=5, joints=[1], target=[1.2], duration=2.0))   # default quintic
    traj.run_cycle(1.5)
    assert traj.statuses[-1].state == "running" and traj.statuses[-1].t_end == pytest.approx(3.5)
    for t in (1.5, 2.0, 2.5, 3.49):
        traj.run_cycle(t)
        ref = msg_to_reference(traj.reference.last)
        assert ref.q[0] == pytest.approx(quintic(0.2, 1.2, 1.5, 3.5, t), abs=1e-12)
    assert traj.statuses[-1].state == "running"
    traj.run_cycle(3.5)
    assert traj.statuses[-1].state == "finished" and traj.statuses[-1].id == 5
    assert msg_to_reference(traj.reference.last).q[0] == pytest.approx(1.2, abs=1e-15)


def test_trajectory_profile_chosen_at_run_time_by_the_mode(traj):
    traj.joints.receive(joints([0.0, 0.0, 0.0], 1.0))
    traj.mode_in.receive(String(data='{"trajectory": "cubic"}'))
    traj.goal_in.receive(goal(id=1, joints=[1], target=[1.0], duration=1.0))
    traj.run_cycle(0.0)
    traj.run_cycle(0.25)
    # a clamped cubic through two points: q0 + (qf - q0)(3 s^2 - 2 s^3)
    assert msg_to_reference(traj.reference.last).q[0] == pytest.approx(3 * 0.0625 - 2 * 0.015625)
    traj.goal_in.receive(goal(id=2, joints=[1], target=[0.0], duration=1.0, profile="linear"))
    traj.run_cycle(0.5)
    assert [s.state for s in traj.statuses[-2:]] == ["replaced", "running"]
    start = 3 * 0.25 - 2 * 0.125                                  # continues from the reference
    traj.run_cycle(0.75)
    ref = msg_to_reference(traj.reference.last)
    assert ref.q[0] == pytest.approx(start * 0.75) and ref.qd[0] == pytest.approx(-start)


def test_trajectory_holds_new_controlled_joints_from_the_mode(traj):
    traj.joints.receive(joints([0.1, 0.4, -0.2], 1.0))
    traj.goal_in.receive(goal(id=3, joints=[1], target=[1.0], duration=1.0))
    traj.run_cycle(1.0)
    traj.mode_in.receive(String(data='{"controlled": [2, 3]}'))
    traj.run_cycle(1.1)
    ref = msg_to_reference(traj.reference.last)
    assert ref.names == ("joint2", "joint3") and ref.q.tolist() == [0.4, -0.2]
    assert traj.statuses[-1].state == "replaced" and traj.statuses[-1].id == 3


@pytest.mark.parametrize(("kw", "reason"), [
    (dict(joints=[4], target=[0.0]), r"joints \[4\]: the arm has joints 1..3"),
    (dict(joints=[2], target=[math.radians(130)], duration=1.0),
     r"joint 2 target 130.000 deg is outside its limits \[-120.0, 120.0\] deg"),
    (dict(joints=[1], target=[0.0], profile="quintic"), r"a moving profile needs a duration"),
    (dict(joints=[1], target=[0.0], duration=1.0, bogus=1), r"unknown key"),
])
def test_trajectory_rejects_bad_goals_with_the_reason(traj, kw, reason):
    traj.joints.receive(joints([0.0, 0.0, 0.0], 1.0))
    traj.goal_in.receive(goal(id=9, **kw))
    traj.run_cycle(1.0)
    assert traj.statuses[-1].state == "rejected"
    assert traj.statuses[-1].id == 9
    import re
    assert re.search(reason, traj.statuses[-1].message), traj.statuses[-1].message


def test_trajectory_follows_a_spline_through_via_points_and_refuses_one_that_overshoots(traj):
    traj.joints.receive(joints([0.0, 0.0, 0.0], 1.0))
    d = math.radians
    traj.goal_in.receive(goal(id=4, joints=[1], target=[d(45)], duration=4.0, profile="cubic",
                              via=[[d(30)], [d(60)]], via_times=[1.0, 2.5]))
    traj.run_cycle(1.0)
    assert traj.statuses[-1].state == "running" and traj.statuses[-1].t_end == 5.0
    for t, q in ((2.0, d(30)), (3.5, d(60)), (5.0, d(45))):
        traj.run_cycle(t)
        ref = msg_to_reference(traj.reference.last)
        assert abs(ref.q[0] - q) <= 1e-9 and (t < 5.0 or ref.qd[0] == 0.0)
    # 115 deg then back to 0 in 0.2 s: every via point inside +-120 deg, the spline not
    traj.goal_in.receive(goal(id=5, joints=[1], target=[0.0], duration=1.0, profile="cubic",
                              via=[[d(115)]], via_times=[0.8]))
    traj.run_cycle(5.1)
    st = traj.statuses[-1]
    assert (st.state, st.id) == ("rejected", 5)
    assert re.search(r"joint 1: the cubic spline through the via points swings to \[-?\d+\.\d+, "
                     r"1[2-9]\d\.\d+\] deg, outside its limits \[-120.0, 120.0\] deg",
                     st.message), st.message


def test_trajectory_rejects_a_goal_before_any_joint_state(traj):
    traj.goal_in.receive(goal(id=1, joints=[1], target=[0.5], duration=1.0))
    traj.run_cycle(0.0)
    assert traj.statuses[-1].state == "rejected"
    assert "no joint state yet" in traj.statuses[-1].message
