"""A stand-in controller node for the tests and the graph benchmark: a PD on the active joint
1 with every brake engaged (an A motion with the passive joints locked), following the
trajectory node's reference of joint 1 when there is one, else holding ``setpoint_deg``.
Built on the node base as the real controller is (a trigger input, the same topics), with
the arithmetic of a trivial controller, so the graph's own costs show."""

from __future__ import annotations

import math

import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from uarm_msgs_py.convert import actuation_to_msg, msg_to_joint_state, msg_to_reference
from uarm_msgs_py.names import CONTROLLER_ACTUATION, JOINT_STATES, REFERENCE
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.common import arm_spec, load_arm, load_roles, roles_spec
from uarm_ros.nodes.params import ParamSpec, rate_spec, trigger_spec

TARGET = "tests.nodes.standin:StandInController"


class StandInController(UarmNode):
    NAME = "controller"
    PARAMS = (
        rate_spec(1000.0),
        trigger_spec(),
        arm_spec(),
        roles_spec(),
        ParamSpec("setpoint_deg", 0.0, "joint 1 set-point without a reference", "deg"),
        ParamSpec("kp", 200.0, "proportional gain", "N m/rad", lo=0.0),
        ParamSpec("kd", 15.0, "derivative gain", "N m s/rad", lo=0.0),
        ParamSpec("follow_reference", True, "follow /uarm/trajectory/reference of joint 1"),
        ParamSpec("publishing", True, "publish commands (false: go silent, for the watchdog)"),
        ParamSpec("stop_at_s", -1.0, "lockstep: at the cycle at this time, leave the run (silent "
                  "from the tick the plant takes it out on; -1: never)", "s"),
    )

    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        self.n = self.arm.n
        self.brakes = np.zeros(self.n, dtype=bool)
        self.brakes[list(self.roles.passive)] = True
        self.tau = np.zeros(self.n)
        self.sent = 0
        self.leaving = False
        self._msg = JointState()
        self.js = self.state_input(JOINT_STATES, JointState,
                                   lambda m: msg_to_joint_state(m, self.n), delay=0, trigger=True)
        self.ref = self.state_input(REFERENCE, JointTrajectory, msg_to_reference, delay=0)
        self.out = self.output(CONTROLLER_ACTUATION, JointState)

    def cycle(self, tick: Tick) -> None:
        js = self.js.value
        if js is None or not self.p.publishing:
            return
        q_d, qd_d = math.radians(self.p.setpoint_deg), 0.0
        ref = self.ref.value
        if self.p.follow_reference and ref is not None and "joint1" in ref.names:
            i = ref.names.index("joint1")
            q_d, qd_d = float(ref.q[i]), float(ref.qd[i])
        self.tau[0] = self.p.kp * (q_d - js.q[0]) + self.p.kd * (qd_d - js.qd[0])
        stamp = tick.t_ns if self.lockstep else self.js.stamp_ns
        self.out.publish(actuation_to_msg(self.tau, self.brakes, stamp, self._msg))
        self.sent += 1
        self.last_stamp_ns = stamp
        if self.lockstep and 0 <= self.p.stop_at_s <= tick.t + 1e-12:
            if not self.leaving:             # the run waits for it until it is out: no
                self.leaving = True          # more cycles then, so nothing published
                self.lockstep_leave()


class GoalSender(UarmNode):
    """A lockstep member standing in for the sequencer: at the ticks of ``send_at_s`` it
    publishes the goals of ``goals`` (JSON texts) on /uarm/trajectory/goal, one per time,
    and records the trajectory node's statuses."""

    NAME = "sequencer"
    PARAMS = (
        rate_spec(50.0),
        ParamSpec("goals", ("{}",), "goal JSON texts"),
        ParamSpec("send_at_s", (0.1,), "when to send each goal", "s"),
        ParamSpec("mode_requests", ("",), "mode JSON texts sent at the same times ('' = none)"),
    )

    def setup(self) -> None:
        from std_msgs.msg import String

        from uarm_msgs_py.names import MODE_REQUEST, TRAJECTORY_GOAL, TRAJECTORY_STATUS
        from uarm_msgs_py.trajectory_goal import parse_goal_status

        self._String = String
        self.statuses: list = []
        self.status_in = self.event_input(
            TRAJECTORY_STATUS, String, lambda m: self.statuses.append(parse_goal_status(m.data)))
        self.goal_out = self.output(TRAJECTORY_GOAL, String, event=True)
        self.mode_out = self.output(MODE_REQUEST, String, event=True)
        self._next = 0

    def cycle(self, tick: Tick) -> None:
        times = self.p.send_at_s
        while self._next < len(times) and tick.t >= times[self._next] - 1e-9:
            i = self._next
            modes = self.p.mode_requests
            if i < len(modes) and modes[i]:
                self.mode_out.publish(self._String(data=modes[i]))
            if self.p.goals[i] != "{}":
                self.goal_out.publish(self._String(data=self.p.goals[i]))
            self._next += 1
