"""The controller and sequencer nodes cycle by cycle, without spinning: messages handed to
their inputs, ``run_cycle`` at chosen times, what they publish captured. Parameter
validation as the base does it (a refused value says why and changes nothing)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import String

from uarm_msgs_py.controller_msgs import ControllerGoal, parse_controller_goal, parse_controller_status
from uarm_msgs_py.convert import joint_state_to_msg, msg_to_actuation, stamp_from_seconds
from uarm_msgs_py.mode import Mode, parse_mode, parse_object
from uarm_msgs_py.status import parse_status
from uarm_msgs_py.trajectory_goal import GoalStatus, parse_goal
from uarm_ros.analysis.coupling import rho_tau
from uarm_ros.control import PIDController, VariableStructureController
from uarm_ros.nodes.base import Tick
from uarm_ros.nodes.controller_node import ControllerNode
from uarm_ros.nodes.param_file import ConfigError
from uarm_ros.nodes.params import ParamError
from uarm_ros.nodes.sequencer_node import SequencerNode


class Capture:
    """Stands in for an Output's publisher: keeps what is published."""

    def __init__(self) -> None:
        self.msgs: list = []

    def publish(self, msg) -> None:
        self.msgs.append(msg)

    def get_subscription_count(self) -> int:
        return 1


def joint_state(q, t, qd=None):
    q = np.asarray(q, dtype=float)
    return joint_state_to_msg(q, np.zeros_like(q) if qd is None else qd, np.zeros_like(q),
                              stamp_from_seconds(t))


def controller(make, **overrides):
    """A controller the test cycles at times of its choosing, far apart: the lateness rule
    (``max_gap_s``) off unless asked (test_a_cycle_long_after_the_last_fails_the_goal_late)."""
    overrides.setdefault("max_gap_s", 3600.0)
    node = make(ControllerNode, rate_hz=1000.0, **overrides)
    node.status.pub = Capture()
    node.mode_out.pub = Capture()
    return node


def statuses(node):
    return [parse_controller_status(m.data) for m in node.status.pub.msgs]


def actuation(node):
    return msg_to_actuation(node.actuation.last, node.n)


# ---------------------------------------------------------------- controller
def test_controller_parameters_are_validated(make):
    with pytest.raises(ParamError, match=r"lock_tol_deg: -1.0 deg; must be > 0"):
        make(ControllerNode, lock_tol_deg=-1.0)
    with pytest.raises(ConfigError, match=r"chain: lqr: no control law of that name; known: "
                                          r"vsc, pid"):
        make(ControllerNode, chain=["lqr", "torque_limiter"])
    with pytest.raises(ConfigError, match=r"du: 3 values; give one for every uncertainty "
                                          r"factor"):
        make(ControllerNode, du=[1.0, 1.0, 1.0])
    node = make(ControllerNode)
    [r] = node.set_parameters([Parameter("gains", value="config/gains/none.yaml")])
    assert not r.successful and "config/gains/none.yaml: no such file" in r.reason
    [r] = node.set_parameters([Parameter("chain", value=["vsc", "torque_limiter(limit=[1, 2])"])])
    assert not r.successful and r.reason == ("chain: torque_limiter: limit: 2 values; give one "
                                             "value or 1 (one per coordinate)")
    [r] = node.set_parameters([Parameter("chain", value=["vsc", "torque_limiter(limit=0)"])])
    assert not r.successful and r.reason == ("chain: torque_limiter: limit: 0 N m is out of "
                                             "range; allowed (0, inf] N m")
    [r] = node.set_parameters([Parameter("lock_tol_deg", value=0.1)])
    crit = node.ctx.criterion
    assert r.successful and crit.lock_tol == pytest.approx(math.radians(0.1))
    assert crit.band == crit.lock_tol          # judged within at least the lock tolerance
    [r] = node.set_parameters([Parameter("stale_cycles", value=1)])
    assert not r.successful and r.reason == "stale_cycles: 1; must be >= 2"


def test_the_latched_gains_say_the_controllers_du_and_follow_a_change(make):
    """The sequencer's guard predicts on the controller's model: the gains topic carries du."""
    from uarm_msgs_py.controller_msgs import parse_gains_du

    c = controller(make, du=[0.5, 1.0, 1.0, 2.0])
    c.gains_out.pub = Capture()
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.publish_gains()
    assert parse_gains_du(c.gains_out.pub.msgs[-1].data) == (0.5, 1.0, 1.0, 2.0)
    [r] = c.set_parameters([Parameter("du", value=[0.8])])
    assert r.successful
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.001))
    c.run_cycle(0.001)                                       # a change is published at once
    assert parse_gains_du(c.gains_out.pub.msgs[-1].data) == (0.8, 0.8, 0.8, 0.8)


def test_the_latched_gains_say_the_chains_torque_limit_and_follow_a_switch(make):
    """The guard refuses a reference faster than the motors: the gains topic carries the
    torque the controller's chain lets through, and a chain switched at run time."""
    from uarm_msgs_py.controller_msgs import parse_gains_torque_limit
    from uarm_msgs_py.errors import MessageError

    c = controller(make)
    c.gains_out.pub = Capture()
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.publish_gains()
    assert parse_gains_torque_limit(c.gains_out.pub.msgs[-1].data) == (15.0,)
    c.mode_in.receive(String(data=Mode(controller="vsc", elements=(
        parse_object("torque_limiter(limit=4)"),)).to_json()))
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.001))
    c.run_cycle(0.001)
    assert parse_gains_torque_limit(c.gains_out.pub.msgs[-1].data) == (4.0,)
    c.mode_in.receive(String(data=Mode(controller="vsc", elements=()).to_json()))
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.002))
    c.run_cycle(0.002)
    assert parse_gains_torque_limit(c.gains_out.pub.msgs[-1].data) is None
    with pytest.raises(MessageError, match="torque_limit"):
        parse_gains_torque_limit('{"torque_limit": [0.0]}')


def test_at_rest_the_passive_joints_are_braked_and_nothing_moves(make):
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    act = actuation(c)
    assert act.brakes.tolist() == [False, True, True] and act.tau.tolist() == [0.0, 0.0, 0.0]
    mode = parse_mode(c.mode_out.pub.msgs[-1].data)
    assert (mode.strategy, mode.controlled, mode.locked) == ("A", (0,), (1, 2))


def test_a_ptp_goal_starts_in_the_cycle_it_arrives(make):
    """Example 4.3's first phase: P motion of joint 3 (its brake released) at once."""
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.goal_in.receive(String(data=ControllerGoal(7, "ptp", target=(math.pi / 2,) * 3)
                               .to_json()))
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.001))
    c.run_cycle(0.001)
    st = statuses(c)
    assert st[0].id == 7 and st[0].state == "running" and "sequence [3, 2, 1]" in st[0].message
    assert any("P motion: controlled [3], locked [2] starts" in s.message for s in st)
    act = actuation(c)
    assert act.brakes.tolist() == [False, True, False] and act.tau[0] != 0.0
    # the coupling topic carries rho_tau (3.37) of joint 1 on joint 3 (joint 2 locked) at q = 0
    assert c.coupling.last.position[0] == pytest.approx(
        rho_tau(c.ctx.arm, np.zeros(3), (0,), (2,)), rel=1e-9)


def test_a_resent_goal_is_applied_once_and_a_new_one_with_its_id_later_is_not_a_resend(make):
    """The sequencer resends a goal it has no answer to (graph_robot.RESEND_S): the same id
    and content within DUPLICATE_WINDOW_S start nothing new; the same id with another target
    (a restarted sequencer counts from 1 again) is a new goal."""
    from uarm_ros.control.goals.messages import DUPLICATE_WINDOW_S

    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    goal = String(data=ControllerGoal(7, "ptp", target=(math.pi / 2,) * 3).to_json())
    for k in range(1, 4):                                   # sent, then twice again
        c.goal_in.receive(goal)
        c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.25 * k))
        c.run_cycle(0.25 * k)
    starts = [s for s in statuses(c) if s.id == 7 and s.message.startswith("ptp to")]
    assert len(starts) == 1, [s.message for s in statuses(c)]
    assert c.runner.goal is not None and c.runner.goal.id == 7
    other = String(data=ControllerGoal(7, "ptp", target=(0.5,) * 3).to_json())
    c.goal_in.receive(other)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 1.0))
    c.run_cycle(1.0)
    assert c.runner.goal.q_goal.tolist() == [0.5] * 3
    t = 1.0 + DUPLICATE_WINDOW_S + 0.01                     # the first again, long after
    c.goal_in.receive(goal)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], t))
    c.run_cycle(t)
    assert c.runner.goal.q_goal.tolist() == [math.pi / 2] * 3


def test_the_control_object_switches_in_the_same_cycle(make):
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    assert isinstance(c.ctx.ctl.law, VariableStructureController)
    c.mode_in.receive(String(data=Mode(id=3, controller="pid").to_json()))
    c.joints.receive(joint_state([0.01, 0.0, 0.0], 0.001))
    c.run_cycle(0.001)
    assert isinstance(c.ctx.ctl.law, PIDController) and c.messages.kind == "pid"
    # this very cycle's torque is the PID's: u = kp (0 - 0.01) = -1 rad/s^2 (Kd e' = 0)
    M = c.ctx.arm.inertia(np.array([0.01, 0.0, 0.0]))
    assert actuation(c).tau[0] == pytest.approx(M[0, 0] * -1.0, rel=1e-9)
    [st] = [s for s in statuses(c) if s.kind == "mode"]
    assert (st.id, st.state) == (3, "succeeded")


def late_controller(make, q1: float):
    """A controller with max_gap_s 0.5 running ptp goal 3 since t = 0.001 s (joint 1 at
    ``q1`` then)."""
    c = controller(make, max_gap_s=0.5)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.goal_in.receive(String(data=ControllerGoal(3, "ptp", target=(0.3, 0.0, 0.0)).to_json()))
    c.joints.receive(joint_state([q1, 0.0, 0.0], 0.001))
    c.run_cycle(0.001)
    return c


def test_a_cycle_long_after_the_last_fails_the_goal_late(make):
    """max_gap_s (2 s in config/uarm.yaml, 0.5 s here): a controller that stood still 0.6 s (its
    process stopped) fails the running goal on its next cycle, failure "late", and holds."""
    c = late_controller(make, 0.0)
    c.joints.receive(joint_state([0.01, 0.0, 0.0], 0.4))
    c.run_cycle(0.4)                                   # 0.399 s: goes on
    assert statuses(c)[-1].state == "running"
    c.joints.receive(joint_state([0.01, 0.0, 0.0], 1.0))
    c.run_cycle(1.0)                                   # 0.6 s
    end = statuses(c)[-1]
    assert (end.id, end.state, end.failure) == (3, "failed", "late"), end
    assert end.message.startswith("the controller did not run for 0.600 s (limit 0.500 s")
    assert c.runner.goal is not None and c.runner.goal.kind == "rest"


def test_after_its_own_stall_the_controller_judges_on_a_fresh_state_not_a_queued_one(make):
    """kill -STOP of 4 s: on SIGCONT the joint states queued during the stop came first,
    fresh by arrival, 4 s old by stamp; the late goal's hold took that old position (1 deg)
    for where the arm is and drove it back from 19 deg. Cycles on such states pass; the
    first state whose stamp has caught up (to within the stale limit) is judged on."""
    c = late_controller(make, 0.02)
    before = len(statuses(c))
    for k, stamp in enumerate((0.002, 0.003, 0.5)):      # queued during the stop
        c.joints.receive(joint_state([0.02 + 0.01 * k, 0.0, 0.0], stamp))
        c.run_cycle(4.001 + 0.0001 * k)
        assert len(statuses(c)) == before and c.runner.goal.id == 3     # not judged
    c.joints.receive(joint_state([0.33, 0.0, 0.0], 3.99))  # 11 ms old: fresh enough
    c.run_cycle(4.0015)
    end = statuses(c)[-1]
    assert (end.id, end.state, end.failure) == (3, "failed", "late"), end
    assert "did not run for 4.000 s" in end.message
    assert c.runner.goal.kind == "rest" and c.runner.goal.ref.q.tolist() == [0.33]
    # a stall with no fresh state at all: judged once max_gap_s more has gone by
    c.goal_in.receive(String(data=ControllerGoal(4, "ptp", target=(0.0, 0.0, 0.0)).to_json()))
    c.joints.receive(joint_state([0.33, 0.0, 0.0], 4.002))
    c.run_cycle(4.002)
    c.run_cycle(5.0)
    assert statuses(c)[-1].id == 4 and statuses(c)[-1].state == "running"
    c.run_cycle(5.6)
    assert (statuses(c)[-1].id, statuses(c)[-1].failure) == (4, "late")


def test_after_its_own_stall_the_controller_waits_for_the_first_state_to_come(make):
    """kill -STOP of 2.5 s in CI: on SIGCONT the cycles ran before DDS handed over any joint
    state, and the stale rule judged the old one ("stale"). Cycles with nothing received since
    the last one before the stall pass; the first state that comes is judged on ("late")."""
    c = late_controller(make, 0.02)
    before = len(statuses(c))
    for t in (2.5, 2.5005, 2.501):                     # nothing has come yet
        c.run_cycle(t)
        assert len(statuses(c)) == before and c.runner.goal.id == 3
    assert c.actuation.last is not None
    c.joints.receive(joint_state([0.21, 0.0, 0.0], 2.4995))
    c.run_cycle(2.5015)
    end = statuses(c)[-1]
    assert (end.id, end.state, end.failure) == (3, "failed", "late"), end
    assert "did not run for 2.501 s" in end.message       # 0.001 to 2.5015
    assert c.runner.goal.kind == "rest" and c.runner.goal.ref.q.tolist() == [0.21]


def test_a_follow_goal_waits_for_its_trajectory_then_follows_and_rests(make):
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    goal = ControllerGoal(4, "follow", controlled=(0,), trajectory_goal=9, duration=0.5,
                          target=(0.1,))
    c.goal_in.receive(String(data=goal.to_json()))
    c.run_cycle(0.001)
    assert statuses(c)[-1].state == "running"
    c.traj_in.receive(String(data=GoalStatus(9, "running", "", ("joint1",), 0.502).to_json()))
    c.traj_in.receive(String(data=GoalStatus(9, "finished", "", ("joint1",), 0.502).to_json()))
    c.joints.receive(joint_state([0.1, 0.0, 0.0], 0.51))
    c.run_cycle(0.51)
    c.joints.receive(joint_state([0.1, 0.0, 0.0], 0.54))
    c.run_cycle(0.54)                  # the hold began at 0.51, judged from 0.54 on
    c.run_cycle(0.639)
    assert statuses(c)[-1].state == "running"
    c.run_cycle(0.641)                 # at rest for the encoders' 0.1 s hold: done
    st = statuses(c)[-1]
    assert (st.id, st.state) == (4, "succeeded") and st.errors == {1: 0.0}


def test_a_joint_leaving_its_power_range_fails_the_goal_and_commands_the_safe_state(make):
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.goal_in.receive(String(data=ControllerGoal(1, "ptp", target=(0.5,) * 3).to_json()))
    c.run_cycle(0.001)
    c.joints.receive(joint_state([math.radians(121.0), 0.0, 0.0], 0.002))
    c.run_cycle(0.002)
    st = statuses(c)[-1]
    assert st.state == "failed" and "joint 1 at +121.000 deg left its power range" in st.message
    act = actuation(c)
    assert act.tau.tolist() == [0.0] * 3 and act.brakes.tolist() == [False, True, True]


def test_bad_goals_are_refused_with_a_failed_status(make):
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.goal_in.receive(String(data=ControllerGoal(2, "ptp", target=(0.0, 0.0, 3.0))
                               .to_json()))
    c.goal_in.receive(String(data=ControllerGoal(3, "follow", controlled=(1, 2)).to_json()))
    c.goal_in.receive(String(data='{"id": 4, "kind": "jump"}'))      # dropped: no id known
    c.run_cycle(0.0)
    st = statuses(c)
    assert [(s.id, s.state) for s in st] == [(2, "rejected"), (3, "rejected")]
    assert [s.failure for s in st] == ["refused", "refused"]
    assert "joint 3 target 171.887 deg is outside its limits [-120.0, 120.0] deg" in \
        st[0].message
    assert "at most n_a passive joints may be unlocked" in st[1].message
    assert c.runner.goal.kind == "rest"
    act = actuation(c)                      # nothing of the refused goals was ever applied
    assert act.tau.tolist() == [0.0, 0.0, 0.0] and act.brakes.tolist() == [False, True, True]


# ---------------------------------------------------------------- sequencer
def sequencer(make, **overrides):
    node = make(SequencerNode, **overrides)
    for out in (node.goal_out, node.mode_out, node.traj_out, node.status_out):
        out.pub = Capture()
    return node


def test_a_new_status_publisher_of_a_controller_that_came_back_is_not_a_second_restart(
        make, monkeypatch):
    """A controller taken for dead beats again: it is taken back once its heartbeat says its
    joint state is fresh (a goal before would wait for it and miss the ack timeout); its status
    publisher, discovered after its heartbeat (endpoint by endpoint, seen under load after it
    had answered a goal), is that controller's, not a restart that lost a goal. Without the
    return it is a restart."""
    from types import SimpleNamespace

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from uarm_ros.sequencing import RobotError

    seq = make(SequencerNode)
    pubs = [SimpleNamespace(endpoint_gid=b"old")]
    monkeypatch.setattr(seq, "get_publishers_info_by_topic", lambda topic: list(pubs))
    assert not seq._controller_restarted()               # the first one seen
    pubs[:] = [SimpleNamespace(endpoint_gid=b"new")]
    assert seq._controller_restarted()                   # a restart faster than the timeout
    seq._down["controller"] = "the controller stopped: no heartbeat"
    seq._on_diagnostics(DiagnosticArray(status=[DiagnosticStatus(name="controller", values=[
        KeyValue(key="joint_state", value="none yet")])]))
    assert seq._down["controller"].startswith("the controller is back but has no fresh "
                                              "/uarm/joint_states yet")   # not ready: still out
    with pytest.raises(RobotError, match="the controller is back but has no fresh"):
        seq.robot.start_move(0, 0.1, 1.0, None)
    seq._on_diagnostics(DiagnosticArray(status=[DiagnosticStatus(name="controller", values=[
        KeyValue(key="joint_state", value="fresh")])]))
    assert "controller" not in seq._down and not seq.robot.controller_down
    pubs[:] = [SimpleNamespace(endpoint_gid=b"newer")]
    assert not seq._controller_restarted()               # the controller that came back


def test_sequencer_parameters_are_validated(make):
    with pytest.raises(ConfigError, match=r"obstacles: .*none.yaml: no such file"):
        make(SequencerNode, obstacles="config/obstacles/none.yaml")
    node = make(SequencerNode)
    [r] = node.set_parameters([Parameter("obstacles", value="config/obstacles/none.yaml")])
    assert not r.successful and "no such file" in r.reason
    [r] = node.set_parameters([Parameter("plan_replans", value=-1)])
    assert not r.successful and r.reason == "plan_replans: -1; must be >= 0"
    [r] = node.set_parameters([Parameter("obstacles", value="config/obstacles/bins.yaml")])
    assert r.successful and len(node.obstacles) == 2


def test_the_sequencer_loads_its_definitions_and_reloads_them_when_set(make, tmp_path):
    bad = tmp_path / "bad.def"
    bad.write_text("define a() = seq(wait(1), b())\ndefine b() = a()\n")
    with pytest.raises(ConfigError, match=r"definitions: .*bad.def, line 2, column 14: "
                                          r"recursive definition: a calls b"):
        make(SequencerNode, definitions=[str(bad)])
    s = sequencer(make)
    assert set(s.commands.definitions.names) >= {"pick", "swing", "twice"}   # examples.def
    mine = tmp_path / "mine.def"
    mine.write_text("// one of mine\ndefine nap(t) = seq(wait(t), wait(t))\n")
    [r] = s.set_parameters([Parameter("definitions", value=[str(bad)])])
    assert not r.successful and "recursive definition" in r.reason
    assert "pick" in s.commands.definitions                     # the set in force stays
    [r] = s.set_parameters([Parameter("definitions", value=[str(mine)])])
    assert r.successful and s.commands.definitions.names == ("nap",)
    s.command_in.receive(String(data="nap(250ms)"))
    s.command_in.receive(String(data="pick(30)"))
    s.run_cycle(0.0)
    events = [parse_status(m.data) for m in s.status_out.pub.msgs]
    assert [(e.id, e.state.value) for e in events][:3] == [(1, "accepted"), (2, "rejected"),
                                                           (1, "running")]
    assert events[1].message.startswith("line 1, column 1: unknown command 'pick'")
    s.run_cycle(0.26)
    s.run_cycle(0.52)
    end = parse_status(s.status_out.pub.msgs[-1].data)
    assert (end.id, end.state.value, end.message) == (1, "succeeded", "2 task(s) done")


def test_a_command_becomes_goals_and_statuses(make):
    s = sequencer(make, guard=False)     # the guarded path: tests/integration/test_guard_graph.py
    s.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    s.command_in.receive(String(data="ptp(90, 90, 90)"))
    s.command_in.receive(String(data="ptp(90, 90)"))
    s.run_cycle(0.0)
    events = [parse_status(m.data) for m in s.status_out.pub.msgs]
    assert [(e.id, e.state.value) for e in events] == [(1, "accepted"), (2, "rejected"),
                                                       (1, "running")]
    assert events[1].message.startswith("line 1, column 11: ptp: expected 3 angles")
    [goal] = [parse_controller_goal(m.data) for m in s.goal_out.pub.msgs]
    assert goal.kind == "ptp" and goal.target == pytest.approx((math.pi / 2,) * 3)
    [ref] = [parse_goal(m.data) for m in s.traj_out.pub.msgs]
    assert ref.profile == "setpoint" and ref.joints == (0, 1, 2)
    s.controller_in.receive(String(data=json.dumps(
        {"id": goal.id, "kind": "ptp", "state": "succeeded", "message": "done"})))
    s.run_cycle(0.02)
    end = parse_status(s.status_out.pub.msgs[-1].data)
    assert (end.id, end.state.value, end.message) == (1, "succeeded", "done")
    assert s.commands.idle


def test_a_guarded_ptp_waits_for_the_controller_s_gains(make):
    """The guard predicts with the controller's gains (its latched table): a ptp waits for
    them up to ack_timeout_s (1 s of wall time: a lockstep run is held meanwhile), then fails
    with the reason; nothing is sent."""
    s = sequencer(make)
    wall = [0.0]
    s.robot._wall = lambda: wall[0]
    s.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    s.command_in.receive(String(data="ptp(90, 90, 90)"))
    s.run_cycle(0.0)
    wall[0] = 0.98
    s.run_cycle(5.0)                     # the node's time does not count: the wall's does
    assert parse_status(s.status_out.pub.msgs[-1].data).state.value == "running"
    wall[0] = 1.02
    s.run_cycle(5.001)
    end = parse_status(s.status_out.pub.msgs[-1].data)
    assert end.state.value == "failed"
    assert end.message == ("refused before moving: the guard needs the controller's gains, and "
                           "its latched /uarm/controller/gains did not come within 1 s: is it "
                           "running?")
    assert not s.goal_out.pub.msgs and not s.traj_out.pub.msgs


def test_brakes_hold_from_where_a_new_task_finds_the_joints(make):
    """Joint 3 moves during a ptp (its own motion); the next goal brakes it where it is:
    no slip is reported for the 0.3 rad it travelled before."""
    c = controller(make)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.goal_in.receive(String(data=ControllerGoal(1, "ptp", target=(0.5,) * 3).to_json()))
    c.run_cycle(0.001)
    c.goal_in.receive(String(data=ControllerGoal(2, "follow", controlled=(0,)).to_json()))
    c.joints.receive(joint_state([0.0, 0.0, 0.3], 0.002))
    c.run_cycle(0.002)
    c.joints.receive(joint_state([0.0, 0.0, 0.3], 0.003))
    c.run_cycle(0.003)
    assert not any("slipped" in s.message for s in statuses(c))
    c.joints.receive(joint_state([0.0, 0.0, 0.31], 0.004))        # now it does slip
    c.run_cycle(0.004)
    assert "joint 3 slipped" in statuses(c)[-1].message and statuses(c)[-1].slipped == (3,)


def test_a_stale_joint_state_holds_the_arm_on_its_brakes_until_fresh_ones_arrive(make):
    """Issue 13 through the node: the age of the joint state is its arrival on the node's
    clock against the cycle's time; 40 ms old at 1 kHz with stale_cycles = 5 (limit 5 ms),
    the running ptp fails with the reason, every brake engaged and zero torque, a new goal is
    refused; the next fresh state rests the arm and a new goal runs. A cycle that comes more
    than half the limit after the previous one (the node stalled) first defers: nothing."""
    c = controller(make, stale_cycles=5)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    arrival = c.joints._latest_arrival

    def at(dt: float, since: int = arrival) -> Tick:
        t_ns = since + round(dt * 1e9)
        return Tick(0, t_ns, t_ns * 1e-9)

    c.run_cycle(at(0.0))
    c.goal_in.receive(String(data=ControllerGoal(7, "ptp", target=(0.5,) * 3).to_json()))
    c.run_cycle(at(0.001))
    assert actuation(c).tau[0] != 0.0 and statuses(c)[-1].state == "running"
    before = c.actuation.last
    c.run_cycle(at(0.039))                                        # 38 ms after its last cycle
    assert statuses(c)[-1].state == "running" and not c.runner.stale   # deferred
    assert c.actuation.last is before                             # nothing published
    c.run_cycle(at(0.040))
    st = statuses(c)[-1]
    assert (st.id, st.state, st.failure) == (7, "failed", "stale")
    assert st.message.startswith("joint state 0.040 s old, limit 0.005 s: holding on the brakes")
    assert "stopped or stalled? one process per node, a process joining" in st.message
    act = actuation(c)
    assert act.tau.tolist() == [0.0] * 3 and act.brakes.tolist() == [False, True, True]
    c.goal_in.receive(String(data=ControllerGoal(8, "ptp", target=(0.5,) * 3).to_json()))
    c.run_cycle(at(0.041))
    st = statuses(c)[-1]
    assert (st.id, st.state) == (8, "rejected") and "stale" in st.message
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.05))          # the encoder is back
    fresh = c.joints._latest_arrival
    c.run_cycle(at(0.0005, fresh))
    assert c.runner.goal.kind == "rest"
    c.goal_in.receive(String(data=ControllerGoal(9, "ptp", target=(0.5,) * 3).to_json()))
    c.run_cycle(at(0.001, fresh))
    assert statuses(c)[-1].id == 9 and statuses(c)[-1].state == "running"
    assert actuation(c).tau[0] != 0.0


def test_a_ptp_verdict_reports_the_true_state_when_the_plant_publishes_it(make):
    """The final errors of a verdict: measured (the joint states), in counts, and true (the
    simulator's true state); without /uarm/plant/true_state they are said to be unavailable."""
    c = controller(make, settle_s=0.0, rest_hold_s=0.0)
    goal = (0.5, 0.0, 0.0)
    c.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c.run_cycle(0.0)
    c.goal_in.receive(String(data=ControllerGoal(3, "ptp", target=goal).to_json()))
    c.run_cycle(0.001)
    count = 2 * math.pi / 4096
    measured = 0.5 - 0.4 * count                                   # within half a count
    c.joints.receive(joint_state([measured, 0.0, 0.0], 0.002))
    c.true_state.receive(joint_state([0.5 - 0.3 * count, 0.0, 0.0], 0.002))
    c.run_cycle(0.002)                          # joint 1 reached: every joint reached
    c.run_cycle(0.003)                          # the (zero) settle window ends: judged
    st = statuses(c)[-1]
    assert (st.id, st.state) == (3, "succeeded")
    assert st.errors[1] == pytest.approx(0.4 * count) and st.error_counts[1] == pytest.approx(0.4)
    assert st.true_errors[1] == pytest.approx(0.3 * count)
    assert "counts), true {1: +0.0264, 2: +0.0000, 3: +0.0000} deg" in st.message
    c2 = controller(make)
    c2.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    c2.run_cycle(0.0)
    c2.goal_in.receive(String(data=ControllerGoal(4, "ptp", target=(0.5,) * 3).to_json()))
    c2.goal_in.receive(String(data=ControllerGoal(5, "hold").to_json()))
    c2.run_cycle(0.001)
    [failed] = [s for s in statuses(c2) if s.id == 4 and s.terminal]
    assert failed.true_errors is None and "true state not available" in failed.message
