"""The ``plant`` node: the simulated UARM in place of the hardware (section 4.8).

Reads ``/uarm/actuator/actuation`` (motor torques of the active joints, brake commands of
the passive ones), publishes ``/uarm/plant/encoder_counts`` (the encoders' integer counts,
and in effort the torque the motors applied over the last step, after the actuator's
saturation and power cut, as a motor amplifier reports it), ``/uarm/plant/true_state``
(diagnostics and bags only; published only while someone subscribes) and, latched, the
arm's URDF on ``/uarm/robot_description``.

- Real time: a wall timer at ``rate_hz`` (1 kHz) steps the simulation holding the latest
  command (a zero-order hold, as the hardware's amplifiers do), catching up when a
  callback comes late (at most ``max_catchup_steps`` per callback; beyond that the lost
  time is counted as ``overrun_steps``), then publishes the counts stamped with the
  node's clock. Until a command arrives every brake is engaged and no torque is applied.
- Lockstep: the plant is the master of :mod:`uarm_msgs_py.lockstep`: it owns ``/clock``,
  admits the nodes that join, publishes the epochs, and steps from tick k to k+1 only when
  tick k is complete (the actuation of tick k, the Done messages owed, no hold).

A command that asks torque of a joint without a motor, or a brake of a joint without one,
cannot be carried out by the hardware: that part is ignored and reported once (the
actuator node never sends such commands). Stopping the node engages every brake of the
simulated arm and cuts the torque (the hardware's power-off state).

Reset (simulation only, :mod:`uarm_msgs_py.plant_msgs`): a request on ``/uarm/plant/reset``
puts the simulated arm at its ``q``, at rest, every brake engaged, between two steps (the
simulated time goes on); the answer is on ``/uarm/plant/status``. Refused, with the reason,
for a ``q`` of the wrong length or beyond a mechanical limiter. The sequencer's
``reset(...)`` uses it; the real arm's driver has no such topic.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np
from rclpy.time import Time as RosTime
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from uarm_msgs_py import qos as Q
from uarm_msgs_py.convert import (
    ActuationArrays,
    counts_to_msg,
    description_to_msg,
    joint_state_to_msg,
    msg_to_actuation,
)
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.lockstep import (
    MASTER,
    Done,
    Epoch,
    Join,
    Member,
    Schedule,
    delay0_cycle,
    first_due,
    period_of,
)
from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    CLOCK,
    ENCODER_COUNTS,
    LOCKSTEP_DONE,
    LOCKSTEP_EPOCH,
    LOCKSTEP_JOIN,
    LOCKSTEP_TICK,
    PLANT_RESET,
    PLANT_STATUS,
    ROBOT_DESCRIPTION,
    TRUE_STATE,
)
from uarm_msgs_py.plant_msgs import ResetStatus, parse_reset_request
from uarm_ros.nodes.base import Tick, UarmNode, ns_to_stamp
from uarm_ros.nodes.common import arm_spec, load_arm, load_roles, per_joint, roles_spec
from uarm_ros.nodes.param_file import ConfigError, resolve_path
from uarm_ros.nodes.params import ParamSpec, positive
from uarm_ros.plant import Plant, PlantConfig, PlantConfigError, PlantError
from uarm_ros.plant.mjcf import stop_joints
from uarm_ros.units import deg_to_rad, rad_to_deg

_NS = 1_000_000_000
_BURST = 50
"""Lockstep: most ticks advanced in one callback before yielding to the executor."""


def _names(value: str) -> str | None:
    """comma-separated node names"""
    names = [n.strip() for n in value.split(",") if n.strip()]
    bad = [n for n in names if not n.isidentifier()]
    return f"{bad} are not node names" if bad else None


class PlantNode(UarmNode):
    """The simulated hardware; in lockstep the master of the run."""

    NAME = MASTER
    LOCKSTEP_MASTER = True
    PARAMS = (
        ParamSpec("rate_hz", 1000.0, "simulation step rate (dt = 1 / rate_hz)", "Hz",
                  read_only=True, check=positive),
        arm_spec(),
        roles_spec(),
        ParamSpec("preset", "uarm", "simulated hardware: a preset (uarm, ideal) or a plant "
                  "file (config/plant/*.yaml)", read_only=True),
        ParamSpec("q0_deg", (0.0,), "initial joint angles: one for every joint or one per "
                  "joint", "deg", read_only=True),
        ParamSpec("encoder_seed", -1, "seed of the encoder noise (-1: the preset's)",
                  read_only=True, lo=-1),
        ParamSpec("publish_true_state", True, "publish /uarm/plant/true_state (diagnostics)"),
        ParamSpec("max_catchup_steps", 10, "real time: most steps one late callback takes to "
                  "catch up with the wall clock", lo=1),
        ParamSpec("lockstep_expect", "", "lockstep: the nodes to wait for before tick 0, "
                  "comma-separated", read_only=True, check=_names),
        ParamSpec("lockstep_resend_s", 1.0, "lockstep: wall time without progress after "
                  "which the tick is published again", "s", check=positive),
    )

    # ------------------------------------------------------------ setup
    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        try:
            cfg = (PlantConfig.preset(self.p.preset) if self.p.preset in ("uarm", "ideal")
                   else PlantConfig.from_yaml(resolve_path(self.p.preset)))
            changes: dict[str, Any] = {"dt": 1.0 / self.p.rate_hz}
            if self.p.encoder_seed >= 0:
                changes["encoder_seed"] = self.p.encoder_seed
            cfg = cfg.replace(**changes)
            self.plant = Plant(self.arm, self.roles, cfg)
        except (PlantConfigError, PlantError) as exc:
            raise ConfigError(f"preset: {exc}") from None
        n = self.n = self.arm.n
        self.dt_ns = round(_NS / self.p.rate_hz)
        if abs(self.dt_ns * self.p.rate_hz - _NS) > 1e-6 * _NS:
            raise ConfigError(f"rate_hz: {self.p.rate_hz} Hz gives no whole number of ns per step")
        q0 = deg_to_rad(per_joint(self.p.q0_deg, n, "q0_deg"))
        self.active = np.array(self.roles.active, dtype=np.intp)
        self.passive = np.array(self.roles.passive, dtype=np.intp)
        self.state = self.plant.reset(q0, brakes=[True] * self.roles.n_p)
        self._tau_full = np.zeros(n)
        self._safe = ActuationArrays(0.0, np.zeros(n), np.ones(n, dtype=bool))
        self.command = self._safe
        self._split = (np.zeros(self.roles.n_a), np.ones(self.roles.n_p, dtype=bool))
        self.commands_received = 0
        self.latency_ns: deque[int] = deque(maxlen=20000)
        self._last_cmd_stamp = -1
        self.overrun_steps = 0
        self._rt_origin = -1
        self._rt_steps = 0

        self.actuation = self.state_input(ACTUATOR_ACTUATION, JointState, self._convert,
                                          delay=0)
        self.counts_out = self.output(ENCODER_COUNTS, JointState)
        self.true_out = self.output(TRUE_STATE, JointState)
        self.description_out = self.output(ROBOT_DESCRIPTION, String, lockstep=False)
        self.description_out.publish(description_to_msg(self.arm.to_urdf()))
        self.reset_status = self.output(PLANT_STATUS, String, event=True, lockstep=False)
        self.create_subscription(String, PLANT_RESET, self._on_reset, Q.COMMAND_QOS)
        self.resets = 0
        self._counts_msg = JointState()
        self._true_msg = JointState()
        if self.lockstep:
            self._master_setup()

    def _convert(self, msg: JointState) -> ActuationArrays:
        a = msg_to_actuation(msg, self.n)
        stamp = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
        if not self.lockstep and stamp != self._last_cmd_stamp:
            self._last_cmd_stamp = stamp
            self.latency_ns.append(self._clock_ns() - stamp)
        self.commands_received += 1
        return a

    # ------------------------------------------------------------ the hardware
    def _apply(self, cmd: ActuationArrays | None, steps: int = 1) -> None:
        if cmd is None:
            cmd = self._safe
        if cmd is not self.command:         # a new command: split it once
            self.command = cmd
            tau, brakes = cmd.tau, cmd.brakes
            if self.passive.size and np.any(tau[self.passive] != 0.0):
                self.warn_once("tau_passive", f"actuation asks torque {tau[self.passive].tolist()}"
                               f" of joints without a motor {self.roles.passive_joints}: ignored")
            if self.active.size and np.any(brakes[self.active]):
                self.warn_once("brake_active", f"actuation asks a brake of joints without one "
                               f"{self.roles.active_joints}: ignored")
            self._split = (tau[self.active], brakes[self.passive])
        tau_a, brakes_p = self._split
        try:
            if steps == 1:
                self.state = self.plant.step(tau_a, brakes_p)
            else:
                self.state = self.plant.steps(steps, tau_a, brakes_p)
        except PlantError as exc:
            self.get_logger().error(f"plant: {exc}; holding on the brakes")
            self.state = self.plant.step(np.zeros(self.roles.n_a), np.ones(self.roles.n_p, bool))
        for event in self.state.events:
            self.get_logger().info(f"plant event: {event}")

    def _publish_outputs(self, t_ns: int) -> None:
        stamp = ns_to_stamp(t_ns)
        st = self.state
        self._tau_full[self.active] = st.tau
        self.counts_out.publish(counts_to_msg(self.plant.counts(), stamp, self._counts_msg,
                                              tau=self._tau_full))
        if self.p.publish_true_state and self.true_out.matched():
            self.true_out.publish(joint_state_to_msg(st.q, st.qd, self._tau_full, stamp,
                                                     self._true_msg))

    # ------------------------------------------------------------ reset (simulation only)
    def _on_reset(self, msg: String) -> None:
        try:
            req = parse_reset_request(msg.data)
        except MessageError as exc:
            self.get_logger().warning(f"{PLANT_RESET}: refused: {exc}")
            return
        why = self._reset_refusal(req.q)
        deg = ", ".join(f"{v:.2f}" for v in rad_to_deg(req.q))
        if not why:
            self.state = self.plant.reset(np.array(req.q), 0.0, brakes=[True] * self.roles.n_p,
                                          t=self.plant.t)
            self.resets += 1
            self.get_logger().info(f"reset to [{deg}] deg (request {req.id})")
        message = why or (f"the simulated arm was put at [{deg}] deg at t = {self.plant.t:.3f} "
                          "s, at rest, every brake engaged")
        self.reset_status.publish(String(data=ResetStatus(
            req.id, "failed" if why else "succeeded", message, round(self.plant.t, 9)).to_json()))

    def _reset_refusal(self, q: tuple[float, ...]) -> str:
        """Why the simulated arm cannot be put at ``q`` ("" when it can)."""
        if len(q) != self.n:
            return f"q has {len(q)} angle(s); the arm has {self.n} joints"
        lim = self.arm.joint_limits()
        for j in stop_joints(self.arm, self.roles, self.plant.config):
            lo, hi = float(lim[j, 0]), float(lim[j, 1])
            if not lo <= q[j] <= hi:
                return (f"joint {j + 1} at {float(rad_to_deg(q[j])):g} deg is beyond its "
                        f"mechanical limiters [{float(rad_to_deg(lo)):g}, "
                        f"{float(rad_to_deg(hi)):g}] deg")
        return ""

    def on_stop(self) -> None:
        """Power off: every brake engaged, no torque."""
        if not hasattr(self, "_safe"):          # stopped before its setup ended
            return
        self.command = self._safe

    def diagnostics(self) -> dict[str, Any]:
        lat = sorted(self.latency_ns)
        out: dict[str, Any] = {"sim_time_s": round(self.plant.t, 6),
                               "commands": self.commands_received,
                               "overrun_steps": self.overrun_steps}
        if lat:
            out["latency_us_p50"] = round(lat[len(lat) // 2] / 1e3, 1)
            out["latency_us_p99"] = round(lat[min(len(lat) - 1, int(0.99 * len(lat)))] / 1e3, 1)
        if self.lockstep:
            out["tick"] = self.k
        return out

    # ------------------------------------------------------------ real time
    def cycle(self, tick: Tick) -> None:
        if self._rt_origin < 0:
            self._rt_origin = tick.t_ns
        due = (tick.t_ns - self._rt_origin) // self.dt_ns - self._rt_steps
        if due < 1:
            return
        if due > self.p.max_catchup_steps:
            lost = due - self.p.max_catchup_steps
            self.overrun_steps += lost
            self.warn_once("overrun", f"real time: a cycle came {due} steps late; the simulation "
                           f"took {self.p.max_catchup_steps} and fell {lost} steps behind the "
                           "wall clock (counted in overrun_steps)")
            self._rt_steps += lost
            due = self.p.max_catchup_steps
        self._apply(self.actuation.value, due)
        self._rt_steps += due
        self._publish_outputs(tick.t_ns)

    # ------------------------------------------------------------ lockstep master
    def _master_setup(self) -> None:
        self.k = 0
        self.version = 0
        self.started = False
        self._published = -1
        self.members: dict[str, Member] = {MASTER: Member(
            MASTER, 1, 0, {ACTUATOR_ACTUATION: 0}, (ENCODER_COUNTS, TRUE_STATE))}
        self.sessions: dict[str, str] = {}
        self.joins: dict[str, Join] = {}          # requests not yet admitted
        self.refused: dict[str, str] = {}
        self.acks: dict[str, int] = {}
        self.done: dict[str, int] = {}
        self.holds: set[str] = set()
        self.event_counts: dict[str, dict[str, int]] = {}
        self.event_base: dict[str, dict[str, int]] = {}
        self._events_dirty = False
        self.expect = [n.strip() for n in self.p.lockstep_expect.split(",") if n.strip()]
        self.schedule = Schedule(self._epoch(0))
        self._progress = (time.monotonic(), -1)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK, Q.CLOCK_QOS)
        self._clock_msg = ClockMsg()
        self._tick_pub = self.create_publisher(ClockMsg, LOCKSTEP_TICK, Q.COMMAND_QOS)
        self._tick_msg = ClockMsg()
        self._epoch_pub = self.create_publisher(String, LOCKSTEP_EPOCH, Q.LATCHED_QOS)
        self.create_subscription(String, LOCKSTEP_JOIN, self._on_join, Q.STATUS_QOS)
        self.create_subscription(String, LOCKSTEP_DONE, self._on_done, Q.LOCKSTEP_QOS)
        self._resend_timer = self.create_timer(0.1, self._check_stall, clock=self._steady)
        self._burst_timer: Any = None
        self._maybe_start()

    def _epoch(self, version: int, resend: bool = False) -> Epoch:
        return Epoch(version, self.k, self.k, self.dt_ns, dict(self.members),
                     self._event_totals(), resend, dict(self.refused))

    def _event_totals(self) -> dict[str, int]:
        totals: dict[str, int] = {}
        for name, counts in self.event_counts.items():
            base = self.event_base.get(name, {})
            for topic in set(counts) | set(base):
                c = counts.get(topic, 0) + base.get(topic, 0)
                if c:
                    totals[topic] = totals.get(topic, 0) + c
        return totals

    def _on_join(self, msg: String) -> None:
        try:
            join = Join.from_json(msg.data)
        except MessageError as exc:
            self.warn_once("join", str(exc))
            return
        if join.node == MASTER:
            return
        old = self.sessions.get(join.node)
        if join.node in self.members and old is not None and old != join.session:
            # a restarted node: same member, a new session; its event counts start again
            base = self.event_base.setdefault(join.node, {})
            self._events_dirty = True
            for topic, c in self.event_counts.pop(join.node, {}).items():
                base[topic] = base.get(topic, 0) + c
            self.sessions[join.node] = join.session
            self.done[join.node] = -1
            self.holds.discard(join.node)
            self.get_logger().info(f"lockstep: {join.node} restarted; resending tick {self.k}")
            self._resend()
        self.joins[join.node] = join
        self._maybe_advance()

    def _on_done(self, msg: String) -> None:
        try:
            d = Done.from_json(msg.data)
        except MessageError as exc:
            self.warn_once("done", str(exc))
            return
        if d.node not in self.members or self.sessions.get(d.node) != d.session:
            return
        self.acks[d.node] = max(self.acks.get(d.node, 0), d.epoch)
        self.done[d.node] = max(self.done.get(d.node, -1), d.tick)
        if d.hold:
            self.holds.add(d.node)
        else:
            self.holds.discard(d.node)
        if d.events != self.event_counts.get(d.node, {}):
            self.event_counts[d.node] = dict(d.events)
            self._events_dirty = True
        self._maybe_advance()

    def _ls_on_input(self, stamp: int, topic: str) -> None:
        self._maybe_advance()

    def _admit(self) -> bool:
        """Apply the pending joins and leaves at this tick boundary; True if the roster changed."""
        changed = False
        for name, join in list(self.joins.items()):
            del self.joins[name]
            if join.leave:
                if name in self.members:
                    del self.members[name]
                    for table in (self.acks, self.done, self.sessions):
                        table.pop(name, None)
                    self.holds.discard(name)
                    changed = True
                continue
            try:
                period = period_of(join.rate_hz, self.dt_ns)
            except MessageError as exc:
                self._refuse(name, str(exc))
                continue
            current = self.members.get(name)
            if current is not None and self.sessions.get(name) == join.session and (
                    current.period == period and dict(current.inputs) == dict(join.inputs)
                    and current.outputs == join.outputs and current.events_out == join.events_out
                    and current.events_in == join.events_in):
                continue
            since = first_due(period, self.k)
            if current is not None and current.period == period:
                since = current.since if current.since <= self.k else since
            member = Member(name, period, since, dict(join.inputs), join.outputs,
                            join.events_out, join.events_in)
            trial = {**self.members, name: member}
            clash = [t for t in member.outputs for m in self.members.values()
                     if m.name != name and t in m.outputs]
            cycle = delay0_cycle(trial)
            if clash:
                self._refuse(name, f"{clash} already published by another member")
                continue
            if cycle:
                self._refuse(name, f"its delay-0 inputs close a cycle {' -> '.join(cycle)}; "
                                   "give one of them delay 1")
                continue
            self.members[name] = member
            self.sessions[name] = join.session
            self.refused.pop(name, None)
            self.done.setdefault(name, -1)
            changed = True
        return changed

    def _refuse(self, name: str, why: str) -> None:
        self.refused[name] = why
        self.get_logger().error(f"lockstep: refused {name}: {why}")
        self._epoch_pub.publish(String(data=self._epoch(self.version).to_json()))

    def _publish_epoch(self) -> None:
        self.version += 1
        epoch = self._epoch(self.version)
        self.schedule = Schedule(epoch)
        self._epoch_pub.publish(String(data=epoch.to_json()))

    def _maybe_start(self) -> None:
        if self.started:
            return
        missing = [n for n in self.expect if n not in self.joins and n not in self.members]
        if missing:
            return
        self._admit()
        self.started = True
        self._publish_epoch()
        self.get_logger().info(f"lockstep: started with {sorted(self.members)}")

    def _acked(self) -> bool:
        v = self.version
        return all(self.acks.get(n, 0) >= v for n in self.members if n != MASTER)

    def _ready(self) -> bool:
        if self.holds:
            return False
        k = self.k
        for name in self.schedule.waits_for(k):
            if self.done.get(name, -1) < k:
                return False
        j = self.schedule.required_tick(ACTUATOR_ACTUATION, k, 0)
        return j is None or self.actuation._has(j * self.dt_ns)

    def _maybe_advance(self) -> None:
        if self._stopped:
            return
        if not self.started:
            self._maybe_start()
            if not self.started:
                return
        for _ in range(_BURST):
            if not self._acked():
                return
            if self._published < self.k:
                self._publish_tick()
            if not self._ready():
                return
            j = self.schedule.required_tick(ACTUATOR_ACTUATION, self.k, 0)
            if j is None:
                self.actuation._take_latest()
            else:
                self.actuation._take(j * self.dt_ns)
            w0 = time.perf_counter()
            self._apply(self.actuation.value)
            w1 = time.perf_counter()
            self.stats.record(w1, w1 - w0)
            self.k += 1
            changed = self._admit() if self.joins else False
            if self._events_dirty:
                self._events_dirty = False
                changed = changed or self._event_totals() != dict(self.schedule.epoch.events)
            if changed:
                self._publish_epoch()
        self._arm_burst()

    def _arm_burst(self) -> None:
        if self._burst_timer is None:
            self._burst_timer = self.create_timer(0.0, self._on_burst, clock=self._steady)

    def _on_burst(self) -> None:
        timer, self._burst_timer = self._burst_timer, None
        if timer is not None:
            self.destroy_timer(timer)
        self._maybe_advance()

    def _publish_tick(self) -> None:
        t_ns = self.k * self.dt_ns
        self._ls_clock.set_ros_time_override(RosTime(nanoseconds=t_ns))
        stamp = None
        if self._clock_pub.get_subscription_count():     # nobody listens: nothing to send
            stamp = self._clock_msg.clock = ns_to_stamp(t_ns)
            self._clock_pub.publish(self._clock_msg)
        if self.schedule.tick_signal(self.k):
            self._tick_msg.clock = stamp if stamp is not None else ns_to_stamp(t_ns)
            self._tick_pub.publish(self._tick_msg)
        self._publish_outputs(t_ns)
        self._published = self.k

    def _resend(self) -> None:
        if not self.started:
            return
        self._epoch_pub.publish(String(data=self._epoch(self.version, resend=True).to_json()))
        if self._published == self.k:
            self._published = -1
            if self._acked():
                self._publish_tick()

    def _check_stall(self) -> None:
        now = time.monotonic()
        last_time, last_k = self._progress
        if self.k != last_k:
            self._progress = (now, self.k)
        elif self.started and now - last_time > self.p.lockstep_resend_s:
            self._progress = (now, self.k)
            waiting = sorted(n for n in self.schedule.waits_for(self.k)
                             if self.done.get(n, -1) < self.k)
            unacked = sorted(n for n in self.members
                             if n != MASTER and self.acks.get(n, 0) < self.version)
            self.get_logger().warning(
                f"lockstep: no progress at tick {self.k} for {self.p.lockstep_resend_s} s "
                f"(waiting for done {waiting}, ack {unacked}, hold {sorted(self.holds)}, "
                f"actuation {not self._ready() and not waiting}); resending")
            self._resend()

    @property
    def sim_time(self) -> float:
        return self.plant.t

