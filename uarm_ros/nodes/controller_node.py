"""The ``controller`` node: the controller module of Figures 4.20-4.21 (section 4.8.2), a shell
around the goal runner of :mod:`uarm_ros.control.goals`: it converts messages, holds the
parameters, and drives the goals (what happens in a cycle is the runner's; what the goal
and mode messages do is :class:`~uarm_ros.control.goals.messages.MessageDriver`'s).

Every cycle (``rate_hz``) the runner gets the measured joint state and its age (its
arrival on the node's clock in real time, its stamp in lockstep, against the cycle's time)
and runs the current goal on the estimated model ``arm.scaled(du)`` (B.1): feedback
linearisation of its motion (Table 4.1), then the ``chain`` of control objects of the
library (:mod:`uarm_ros.control.library`): the law (the VSC (4.38)-(4.41), the PID (4.9) or
a plug-in), then its elements (the torque limiter, plug-in filters), switched at run time
by a mode request (``controller(...)``), then the brake limit: no engaged brake asked for
more than ``brake_share`` of the ``preset``'s brake torque
(:mod:`uarm_ros.control.brake_limit`; a goal's verdict says when it scaled). The node
publishes the actuation (torques, brakes), the torque coupling index rho_tau (3.37), the
goal statuses (``running``, then one verdict: succeeded, settled_outside, failed, rejected,
with the reach times and the final errors, measured, in counts, and true from
``/uarm/plant/true_state`` when the simulated plant publishes it),
the motion on the latched ``/uarm/controller/mode`` and the gains on the latched
``/uarm/controller/gains``. Goals and mode requests apply at the start of the next cycle:
a switch costs no cycle. A joint state older than ``stale_cycles`` control periods holds
the arm on its brakes with zero torque, fails the running goal and refuses new ones until
fresh states arrive (in real time a cycle that comes more than half that limit after the
node's previous one -- the node itself was stalled -- first lets the states queued meanwhile
in: it publishes nothing, the next cycle judges); a stall of the node itself longer than
``max_gap_s`` (2 s: a frozen process) fails the running goal and holds the arm where it
is, so that no goal resumes after its controller stood still; an active joint outside its
limits (the UARM's power range) or a refused motion does the same; a stall, timeout, slip
(``on_slip = fail``) or cancel holds the arm where it is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from uarm_msgs_py import controller_msgs as cm
from uarm_msgs_py import convert
from uarm_msgs_py import names as topics
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import Mode, parse_mode
from uarm_msgs_py.trajectory_goal import parse_goal_status
from uarm_ros.analysis.controllability import require_controllable
from uarm_ros.control.breakaway import breakaway_to_dict
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import GainsTable
from uarm_ros.control.goals import GoalContext, GoalRunner
from uarm_ros.control.goals.messages import MessageDriver
from uarm_ros.control.joint_control import JointController
from uarm_ros.control.library import Library, LibraryError, parse_chain
from uarm_ros.nodes.base import Tick, UarmNode, ns_to_stamp
from uarm_ros.nodes.common import load_arm, load_roles, per_joint
from uarm_ros.nodes.controller_params import (
    CONTROLLER_PARAMS,
    brake_limit,
    criterion,
    gains_table,
)
from uarm_ros.nodes.param_file import ConfigError


class ControllerNode(UarmNode):
    """Control objects chosen at run time -> motor torques, brakes, coupling index."""

    NAME = "controller"
    PARAMS = CONTROLLER_PARAMS

    # ------------------------------------------------------------ setup
    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        self.n = self.arm.n
        values = self.p.as_dict()
        gains = gains_table(values)
        self.library = Library()
        law, elements = self._chain(values)
        self.ctx = GoalContext(self.arm, self.roles, gains.gain_set("vsc"),
                               precheck=require_controllable)
        lim = self.arm.joint_limits(default=(-math.inf, math.inf))
        self.runner = GoalRunner(self.ctx, power_range=lim[list(self.roles.active)])
        self.runner.stale_hint = (f" (no fresh {topics.JOINT_STATES}: the encoder, or the plant "
                                  "whose counts it reads, stopped or stalled? one process per "
                                  "node, a process joining the graph can stall a node about "
                                  "333 ms: README, 'A process joining or leaving')")
        try:
            self.messages = MessageDriver(self.runner, self.arm, gains, self.library, law,
                                          elements, lambda: self.reference.value)
        except LibraryError as exc:
            raise ConfigError(f"chain: {exc}") from None
        self._configure(values, gains)
        self._t = 0.0
        self._last_cycle_ns = -1
        self._deferred = False                # real time: a stale judgement put off once
        self._catch_up: tuple[int, int, int] | None = None   # real time, after its own stall
        self._seen = 0                        # joint states received by the last cycle
        self._stamp_ran_ns = -1               # the stamp of the state the runner last ran on
        self._pending: list[tuple[Any, Any]] = []
        self._brakes_in: Any = None
        self._brakes_out = np.zeros(self.n, dtype=bool)
        self._act_msg, self._rho_msg = JointState(), JointState()
        self.joints = self.state_input(topics.JOINT_STATES, JointState, self._convert, delay=0,
                                       trigger=True)
        self.true_state = self.state_input(topics.TRUE_STATE, JointState, self._convert,
                                           delay=None)
        self.reference = self.state_input(topics.REFERENCE, JointTrajectory,
                                          convert.msg_to_reference, delay=0)
        self.mode_in = self.event_input(topics.MODE_REQUEST, String, self._queue(parse_mode))
        self.goal_in = self.event_input(topics.CONTROLLER_GOAL, String,
                                        self._queue(cm.parse_controller_goal))
        self.traj_in = self.event_input(topics.TRAJECTORY_STATUS, String,
                                        self._queue(parse_goal_status))
        self.actuation = self.output(topics.CONTROLLER_ACTUATION, JointState)
        self.coupling = self.output(topics.COUPLING, JointState)
        self.status = self.output(topics.CONTROLLER_STATUS, String, event=True)
        self.mode_out = self.output(topics.MODE, String, lockstep=False)
        self.gains_out = self.output(topics.CONTROLLER_GAINS, String, lockstep=False)
        self.publish_gains()

    def _queue(self, parse: Any) -> Any:
        def receive(msg: String) -> None:              # MessageError: reported, dropped
            item = parse(msg.data)
            if parse is parse_mode:
                self.messages.prepare(item)            # plug-ins loaded here, not in a cycle
            self._pending.append((parse, item))
        return receive

    def _configure(self, v: dict[str, Any], gains: GainsTable | None = None) -> None:
        """Everything made from parameters (setup and changes); ConfigError on a bad file."""
        ctx, d = self.ctx, self.messages
        d.set_gains(gains if gains is not None else gains_table(v))
        du = tuple(float(x) for x in per_joint(v["du"], 4, "du", "uncertainty factor (m, l, lc, I)"))
        ctx.arm = self.arm if du == (1.0,) * 4 else self.arm.scaled(du)
        self._du = du
        ctx.criterion = criterion(v)
        ctx.brake_limit = brake_limit(v, ctx.brake_limit)
        ctx.slips.threshold = math.radians(v["slip_threshold_deg"])
        self.runner.on_slip = v["on_slip"]
        self.runner.stale_after = v["stale_cycles"] / v["rate_hz"]
        self.runner.max_gap = v["max_gap_s"]
        d.ptp_timeout, d.wait, d.counts_per_rev = (v["ptp_timeout_s"], v["rest_timeout_s"],
                                                   v["counts_per_rev"])
        if ctx.ctl is not None:       # the running motion on the new model and limiter
            ctx.ctl = JointController(ctx.arm, ctx.ctl.motion, ctx.ctl.law, ctx.limiter,
                                      brake_limit=ctx.brake_limit)

    def _chain(self, v: dict[str, Any]) -> Any:
        """(law, elements) of the ``chain`` parameter, every name and parameter checked."""
        try:
            return parse_chain(v["chain"], self.library, self.roles.n_a)
        except (LibraryError, MessageError) as exc:
            raise ConfigError(f"chain: {exc}") from None

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        try:
            gains_table(values)
            per_joint(values["du"], 4, "du", "uncertainty factor (m, l, lc, I)")
            self._chain(values)
            criterion(values)
        except (ConfigError, GainsError, ValueError) as exc:
            return str(exc)
        return None

    def on_parameters(self, changed: dict[str, Any]) -> None:
        files = "gains" in changed or "pid_gains" in changed
        self._configure(self.p.as_dict(), None if files else self.messages.gains)
        if "chain" in changed:           # applied as a mode request at the next cycle
            law, elements = self._chain(self.p.as_dict())
            self._pending.append((parse_mode, Mode(controller=law.name, params=law.params,
                                                   elements=elements)))

    def _convert(self, msg: JointState) -> Any:
        return convert.msg_to_joint_state(msg, self.n)

    # ------------------------------------------------------------ out
    def _publish(self, q: Any) -> None:
        """The statuses, the mode and the gains table of this cycle."""
        true = self.true_state.value
        for st in self.messages.statuses(self._t, q, None if true is None else true.q,
                                       self.get_logger().warning):
            self.status.publish(String(data=st.to_json()))
        mode = self.messages.mode_changed()
        if mode is not None:
            self.mode_out.publish(String(data=mode.to_json()))
        if self.messages.gains_changed:
            self.publish_gains()

    def publish_gains(self) -> None:
        self.messages.gains_changed = False
        table = self.messages.gains
        brk = None if table.breakaway is None else breakaway_to_dict(table.breakaway)
        lim = self.messages.chain.torque_limit(self.roles.n_a)
        self.gains_out.publish(String(data=cm.gains_table_to_json(
            table.to_json_table(), table.source, brk, self._du,
            None if lim is None else lim.tolist())))

    # ------------------------------------------------------------ the cycle
    def cycle(self, tick: Tick) -> None:
        js = self.joints.value
        if js is None:                      # goals wait for the first measured state
            return
        age = max(0.0, (tick.t_ns - self.joints.time_ns) * 1e-9)
        gap = (tick.t_ns - self._last_cycle_ns) * 1e-9 if self._last_cycle_ns >= 0 else 0.0
        self._last_cycle_ns = tick.t_ns
        if not self.lockstep and self._stale_queue(tick, gap):
            return                     # a state queued while the node stood still: not acted on
        if (not self.lockstep and age > self.runner.stale_after and not self.runner.stale
                and gap > self.runner.stale_after / 2 and not self._deferred):
            self._deferred = True      # stalled itself: the states queued meanwhile come first
            return
        self._deferred = False
        t, q, qd = tick.t, js.q, js.qd
        self._t = t
        for parse, item in self._pending:
            if parse is parse_mode:
                self.messages.mode(item, t, q, qd)
            elif parse is parse_goal_status:
                self.messages.trajectory_status(item, t)
            else:
                self.messages.goal(item, t, q, qd)
        self._pending.clear()
        cmd = self.runner.update(t, q, qd, age=age)
        self._stamp_ran_ns = self.joints.stamp_ns
        self._publish(q)
        if cmd.brakes is not self._brakes_in:
            self._brakes_in = cmd.brakes
            self._brakes_out = np.zeros(self.n, dtype=bool)
            self._brakes_out[list(self.roles.passive)] = cmd.brakes
        stamp = ns_to_stamp(tick.t_ns if self.lockstep else self.joints.stamp_ns)
        self.actuation.publish(convert.actuation_to_msg(cmd.tau, self._brakes_out, stamp,
                                                        self._act_msg))
        self.coupling.publish(convert.coupling_to_msg(cmd.rho_tau, stamp, self._rho_msg))

    def _stale_queue(self, tick: Tick, gap: float) -> bool:
        """Real time, after the node itself stood still longer than ``max_gap_s``: the joint
        states queued meanwhile arrive first, fresh by their arrival but as old as the stall
        by their stamps (a kill -STOP of 4 s: the hold took the arm back 18 deg to where it
        had been). While states arrive, cycles pass (nothing published: the actuator's
        watchdog keeps the arm safe) until one whose stamp has advanced by the stall, to
        within the stale limit, comes -- the encoder's own stamps, whatever clock they are
        on -- or ``max_gap_s`` more has gone by; then the runner judges (and fails the goal,
        late) on it. Cycles also pass while no state at all has come since the last cycle
        before the stall: on SIGCONT the timers fire before DDS hands over what it holds
        (CI: the stale rule judged the 2.5 s freeze on the old state, "stale", not "late");
        if none comes within ``max_gap_s`` (the encoder or the plant died meanwhile) the
        runner judges, its stale rule first. A gap shorter than ``max_gap_s`` is not waited
        on: right after a kill -9 of the plant this node's next cycle came 1.0 s late (seen
        twice; Fast DDS's shared-memory health check of a dead peer's port can block a
        publisher, eProsima/Fast-DDS#6535), and the arm was held as stale at once."""
        before, self._seen = self._seen, self.joints.received
        if gap > self.runner.max_gap and self._catch_up is None and self._stamp_ran_ns >= 0:
            self._catch_up = (self._stamp_ran_ns + int((gap - self.runner.stale_after) * 1e9),
                              tick.t_ns + int(self.runner.max_gap * 1e9), before)
        if self._catch_up is None:
            return False
        target, until, seen = self._catch_up
        if tick.t_ns < until:
            if self.joints.received == seen:
                return True            # nothing has come since before the stall yet
            arriving = (tick.t_ns - self.joints.time_ns) * 1e-9 <= self.runner.stale_after
            if self.joints.stamp_ns < target and arriving:
                return True
        self._catch_up = None          # caught up, or nothing came (the runner judges)
        return False

    def on_stop(self) -> None:
        """A last safe command before the node goes (the actuator's watchdog would too)."""
        js = getattr(self, "joints", None)        # None: stopped before its setup ended
        if js is not None and js.value is not None and self.runner.running is not None:
            self.runner.hold("the controller node stopped", self._t, js.value.q)
            self._publish(js.value.q)

    def diagnostics(self) -> dict[str, Any]:
        g, lim, brk = self.runner.goal, self.ctx.limiter, self.ctx.brake_limit
        age = self.joints.age_s(self.now_ns())
        return {"joint_state": "none yet" if math.isinf(age) else (
                    "stale" if age > self.runner.stale_after else "fresh"),
                "task": g.kind if g is not None else "none",
                "goal": g.id if g is not None and g.id is not None else "none",
                "controller": self.messages.kind, "goals_done": self.messages.goals_done,
                "limited_cycles": lim.count if lim is not None else 0,
                "brake_limit_nm": "none" if brk is None else round(brk.bound, 4),
                "brake_limited_cycles": brk.count if brk is not None else 0}
