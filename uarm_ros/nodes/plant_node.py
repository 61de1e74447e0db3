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
  node's clock. Until a command arrives every brake is engaged and no torque is applied;
  when none has arrived for ``actuation_timeout_cycles`` steps (the actuator died) the
  plant, as a motor driver's own watchdog, cuts every torque and engages every brake,
  logs it and reports it (``actuation``, ``actuation_timeouts`` on ``/uarm/diagnostics``),
  and follows the commands again once they return.
- Lockstep: the plant is the master of :mod:`uarm_ros.lockstep` (its driver,
  :class:`~uarm_ros.nodes.drivers.MasterDriver`): it owns ``/clock``, admits the nodes that
  join, publishes the epochs, and steps from tick k to k+1 only when tick k is complete
  (the actuation of tick k, the Done messages owed, no hold).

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

from collections import deque
from typing import Any

import numpy as np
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
from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    ENCODER_COUNTS,
    PLANT_RESET,
    PLANT_STATUS,
    ROBOT_DESCRIPTION,
    TRUE_STATE,
)
from uarm_msgs_py.plant_msgs import ResetStatus, parse_reset_request
from uarm_ros.lockstep import MASTER, LockstepMaster
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.common import (
    any_at,
    arm_spec,
    load_arm,
    load_plant_config,
    load_roles,
    per_joint,
    plant_spec,
    roles_spec,
)
from uarm_ros.nodes.param_file import ConfigError
from uarm_ros.nodes.params import ParamSpec, positive
from uarm_ros.plant import Plant, PlantConfigError, PlantError
from uarm_ros.plant.mjcf import stop_joints
from uarm_ros.units import deg_to_rad, rad_to_deg

_NS = 1_000_000_000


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
                  read_only=True, hi=100_000.0, check=positive),
        arm_spec(),
        roles_spec(),
        plant_spec(),
        ParamSpec("q0_deg", (0.0,), "initial joint angles: one for every joint or one per "
                  "joint", "deg", read_only=True),
        ParamSpec("encoder_seed", -1, "seed of the encoder noise (-1: the preset's)",
                  read_only=True, lo=-1),
        ParamSpec("publish_true_state", True, "publish /uarm/plant/true_state (diagnostics)"),
        ParamSpec("max_catchup_steps", 10, "real time: most steps one late callback takes to "
                  "catch up with the wall clock", lo=1),
        ParamSpec("actuation_timeout_cycles", 100, "real time: steps (periods of rate_hz) "
                  "without a fresh actuation after which the plant, as a motor driver's own "
                  "watchdog, cuts every torque and engages every brake (twice the actuator's "
                  "50-cycle watchdog: a living actuator sends its safe command first)", lo=2),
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
            cfg = load_plant_config(self.p.preset)
            changes: dict[str, Any] = {"dt": 1.0 / self.p.rate_hz}
            if self.p.encoder_seed >= 0:
                changes["encoder_seed"] = self.p.encoder_seed
            cfg = cfg.replace(**changes)
            self.simulator = Plant(self.arm, self.roles, cfg)
        except (PlantConfigError, PlantError) as exc:
            raise ConfigError(f"preset: {exc}") from None
        n = self.n = self.arm.n
        self.dt_ns = round(_NS / self.p.rate_hz)
        if abs(self.dt_ns * self.p.rate_hz - _NS) > 1e-6 * _NS:
            raise ConfigError(f"rate_hz: {self.p.rate_hz} Hz gives no whole number of ns per step")
        q0 = deg_to_rad(per_joint(self.p.q0_deg, n, "q0_deg"))
        self.active = np.array(self.roles.active, dtype=np.intp)
        self.passive = np.array(self.roles.passive, dtype=np.intp)
        self.state = self.simulator.reset(q0, brakes=[True] * self.roles.n_p)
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
        self.actuation_timed_out = False        # the plant's own watchdog has cut the drive
        self.actuation_timeouts = 0
        self.actuation_timeout_at_ns = -1       # node clock of the last trip
        self._last_cycle_ns = -1
        self._deferred = False
        self.safe_since_ns = 0                  # node clock since which the drive is safe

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

    def _convert(self, msg: JointState) -> ActuationArrays:
        a = msg_to_actuation(msg, self.n)
        stamp = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
        if not self.lockstep and stamp != self._last_cmd_stamp:
            self._last_cmd_stamp = stamp
            self.latency_ns.append(self.now_ns() - stamp)
        self.commands_received += 1
        return a

    # ------------------------------------------------------------ the hardware
    def _apply(self, cmd: ActuationArrays | None, steps: int = 1) -> None:
        if cmd is None:
            cmd = self._safe
        if cmd is not self.command:         # a new command: split it once
            self.command = cmd
            tau, brakes = cmd.tau, cmd.brakes
            if any_at(tau, self.roles.passive):
                self.warn_once("tau_passive", f"actuation asks torque {tau[self.passive].tolist()}"
                               f" of joints without a motor {self.roles.passive_joints}: ignored")
            if any_at(brakes, self.roles.active):
                self.warn_once("brake_active", f"actuation asks a brake of joints without one "
                               f"{self.roles.active_joints}: ignored")
            self._split = (tau[self.active], brakes[self.passive])
        tau_a, brakes_p = self._split
        try:
            if steps == 1:
                self.state = self.simulator.step(tau_a, brakes_p)
            else:
                self.state = self.simulator.steps(steps, tau_a, brakes_p)
        except PlantError as exc:
            self.get_logger().error(f"plant: {exc}; holding on the brakes")
            self.state = self.simulator.step(np.zeros(self.roles.n_a), np.ones(self.roles.n_p, bool))
        for event in self.state.events:
            self.get_logger().info(f"plant event: {event}")

    def publish_outputs(self, t_ns: int) -> None:
        """The counts (and the true state, when anyone listens) of now, stamped ``t_ns``."""
        st = self.state
        self._tau_full[self.active] = st.tau
        self.counts_out.publish(counts_to_msg(self.simulator.counts(), t_ns, self._counts_msg,
                                              tau=self._tau_full))
        if self.p.publish_true_state and self.true_out.wanted:
            self.true_out.publish(joint_state_to_msg(st.q, st.qd, self._tau_full, t_ns,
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
            self.state = self.simulator.reset(np.array(req.q), 0.0,
                                              brakes=[True] * self.roles.n_p, t=self.simulator.t)
            self.resets += 1
            self.get_logger().info(f"reset to [{deg}] deg (request {req.id})")
        message = why or (f"the simulated arm was put at [{deg}] deg at t = "
                          f"{self.simulator.t:.3f} s, at rest, every brake engaged")
        self.reset_status.publish(String(data=ResetStatus(
            req.id, "failed" if why else "succeeded", message,
            round(self.simulator.t, 9)).to_json()))

    def _reset_refusal(self, q: tuple[float, ...]) -> str:
        """Why the simulated arm cannot be put at ``q`` ("" when it can)."""
        if len(q) != self.n:
            return f"q has {len(q)} angle(s); the arm has {self.n} joints"
        lim = self.arm.joint_limits()
        for j in stop_joints(self.arm, self.roles, self.simulator.config):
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

    @property
    def actuation_timeout_s(self) -> float:
        """Real time: the plant's own actuation watchdog, ``actuation_timeout_cycles`` steps."""
        return self.p.actuation_timeout_cycles / self.p.rate_hz

    def _watch_actuation(self, t_ns: int) -> ActuationArrays | None:
        """Real time: the command to apply at ``t_ns``: the latest, or None (every brake, no
        torque) once none has come for :attr:`actuation_timeout_s` (a dead actuator), logged
        and counted once per trip and again on recovery. A cycle that comes more than half
        the timeout after the previous one (the plant's own process stalled: the commands
        sent meanwhile are still queued) keeps the held command once before judging."""
        cmd = self.actuation.value
        gap_s = (t_ns - self._last_cycle_ns) / _NS if self._last_cycle_ns >= 0 else 0.0
        self._last_cycle_ns = t_ns
        timeout = self.actuation_timeout_s
        age = self.actuation.age_s(t_ns)
        if cmd is None or age < timeout:
            self._deferred = False
            if self.actuation_timed_out and cmd is not None:
                self.actuation_timed_out = False
                self.get_logger().info("actuation: commands again; the drive follows them")
            return cmd
        if not self.actuation_timed_out:
            if gap_s > timeout / 2 and not self._deferred:
                self._deferred = True
                return cmd
            self.actuation_timed_out = True
            self.actuation_timeouts += 1
            self.actuation_timeout_at_ns = t_ns
            self.get_logger().error(
                f"actuation: none for {age:.4f} s (actuation_timeout_cycles "
                f"{self.p.actuation_timeout_cycles} = {timeout:g} s; is the actuator running?): "
                "every brake engaged, torque zero until commands come again")
        self._deferred = False
        return None

    def _note_safe(self, t_ns: int) -> None:
        """Keep when the applied command became safe (every brake, no torque; -1: it is not)."""
        tau, brakes = self._split
        if (tau == 0).all() and brakes.all():
            if self.safe_since_ns < 0:
                self.safe_since_ns = t_ns
        else:
            self.safe_since_ns = -1

    def diagnostics(self) -> dict[str, Any]:
        lat = sorted(self.latency_ns)
        cmd = self.command
        out: dict[str, Any] = {"sim_time_s": round(self.simulator.t, 6),
                               "commands": self.commands_received,
                               "overrun_steps": self.overrun_steps,
                               "brakes_engaged": bool(cmd.brakes[self.passive].all()),
                               "torque_zero": bool((cmd.tau[self.active] == 0).all())}
        if not self.lockstep:
            age = self.actuation.age_s(self.now_ns())
            out.update({"actuation": "timeout" if self.actuation_timed_out else (
                "ok" if self.actuation.value is not None else "none yet"),
                "actuation_age_s": round(age, 6) if age < 1e9 else "none",
                "actuation_timeouts": self.actuation_timeouts,
                "actuation_timeout_at_ns": self.actuation_timeout_at_ns,
                "actuation_timeout_s": self.actuation_timeout_s,
                "drive_safe_since_ns": self.safe_since_ns})
        if lat:
            out["latency_us_p50"] = round(lat[len(lat) // 2] / 1e3, 1)
            out["latency_us_p99"] = round(lat[min(len(lat) - 1, int(0.99 * len(lat)))] / 1e3, 1)
        if self.lockstep:
            out["tick"] = self.lockstep_master.k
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
        cmd = self._watch_actuation(tick.t_ns)
        self._apply(cmd, due)
        self._note_safe(tick.t_ns)
        self._rt_steps += due
        self.publish_outputs(tick.t_ns)

    # ------------------------------------------------------------ lockstep
    def step_tick(self) -> None:
        """Lockstep: one step with the actuation of the tick (the master's driver took it)."""
        self._apply(self.actuation.value)

    @property
    def lockstep_master(self) -> LockstepMaster:
        """The lockstep run's master (lockstep only): its tick ``k``, members, holds."""
        master = getattr(self.driver, "master", None)
        if master is None:
            raise RuntimeError("the plant is not the master of a lockstep run")
        return master

    @property
    def sim_time(self) -> float:
        """The simulated time (s)."""
        return self.simulator.t

