"""The ``actuator`` node: the actuator module of Figure 4.21 (section 4.8.2).

Every cycle it writes the controller's latest command (``/uarm/controller/actuation``) to
the hardware (``/uarm/actuator/actuation``):

- torques of the active joints through the control core's
  :class:`~uarm_ros.control.TorqueLimiter` (|tau_i| <= ``torque_limit``); a limited cycle is
  reported (``/uarm/actuator/status`` on every change of the limited joints, the count in
  ``limited_cycles``), never silent;
- brake commands of the passive joints as given;
- what the hardware cannot do (torque asked of a joint without a motor, a brake of a joint
  without one) is dropped and reported (``ignored_cycles``);
- watchdog: when no command has arrived for ``watchdog_cycles`` periods of ``rate_hz``
  (the controller's rate: the timeout derives from it; or none ever did), every brake is
  engaged and every torque is zero, from the first cycle at which the age of the latest
  command reaches the timeout; it recovers with the next fresh command. The age is
  measured from the command's arrival on the node's clock (real time) or its stamp
  (lockstep). In real time a cycle that comes more than half the timeout after the
  node's previous one (the node itself was stalled, as a whole process is under load)
  first lets the commands queued meanwhile arrive: it publishes nothing and the next
  cycle judges (one such deferral in a row). With ``trigger: input`` the node cycles on
  each command and, while they stop, every few periods on its own clock
  (:mod:`uarm_ros.nodes.drivers`), so the watchdog still fires;
- a cycle that raises (contained by the node base) is followed by the safe command;
- stopping the node (Ctrl-C) publishes that safe command once more.

The output keeps the stamp of the joint state the command was computed from (sense to
actuate latency); a safe command of the watchdog is stamped with the cycle's time (in
lockstep every output is stamped with its tick).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from uarm_msgs_py.convert import ActuationArrays, actuation_to_msg, msg_to_actuation
from uarm_msgs_py.names import ACTUATOR_ACTUATION, ACTUATOR_STATUS, CONTROLLER_ACTUATION
from uarm_ros.control import TorqueLimiter
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.common import any_at, arm_spec, load_arm, load_roles, per_joint, roles_spec
from uarm_ros.nodes.params import ParamSpec, positive, rate_spec, trigger_spec

_NS = 1_000_000_000


class ActuatorNode(UarmNode):
    """Controller commands in, hardware commands out (limited, watched)."""

    NAME = "actuator"
    PARAMS = (
        rate_spec(1000.0),
        trigger_spec(),
        arm_spec(),
        roles_spec(),
        ParamSpec("torque_limit", (15.0,), "most torque sent to an active joint: one for every "
                  "active joint or one per active joint (UARM: 0.25 N m stall x 60:1 gear)",
                  "N m", check=positive),
        ParamSpec("watchdog_cycles", 50, "commands missed in a row (periods of rate_hz) at "
                  "which every brake is engaged and the torque cut: the watchdog's timeout is "
                  "watchdog_cycles / rate_hz", lo=2),
    )

    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        self.n = self.arm.n
        self.active = np.array(self.roles.active, dtype=np.intp)
        self.passive = np.array(self.roles.passive, dtype=np.intp)
        self.limiter = self._limiter(self.p.torque_limit)
        self.safe_tau = np.zeros(self.n)
        self.safe_brakes = np.zeros(self.n, dtype=bool)
        self.safe_brakes[self.passive] = True
        self._motor = np.zeros(self.n)              # 1.0 where a joint has a motor
        self._motor[self.active] = 1.0
        self._brake = self.safe_brakes.copy()       # True where a joint has a brake
        self.tripped = True
        self.limited: tuple[int, ...] = ()
        self.ignored_cycles = 0
        self.trips = 0
        self.last_tau = self.safe_tau
        self.last_brakes = self.safe_brakes
        self._msg = JointState()
        self._status = ""
        self._last_cycle_ns = -1
        self._deferred = False
        self.command = self.state_input(CONTROLLER_ACTUATION, JointState, self._convert, delay=0,
                                        trigger=True)
        self.actuation = self.output(ACTUATOR_ACTUATION, JointState)
        self.status = self.output(ACTUATOR_STATUS, String, lockstep=False)
        self._publish_status("no command yet")

    def _limiter(self, limits: tuple[float, ...]) -> TorqueLimiter:
        lim = per_joint(limits, self.roles.n_a, "torque_limit", "active joint")
        return TorqueLimiter(lim if lim.size > 1 else float(lim[0]))

    def _convert(self, msg: JointState) -> ActuationArrays:
        return msg_to_actuation(msg, self.n)

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        limits = values.get("torque_limit", self.p.torque_limit)
        if len(limits) not in (1, self.roles.n_a):
            return (f"torque_limit: {len(limits)} values; give one for every active joint or "
                    f"one per active joint {self.roles.active_joints}")
        return None

    def on_parameters(self, changed: dict[str, Any]) -> None:
        if "torque_limit" in changed:
            self.limiter = self._limiter(self.p.torque_limit)

    @property
    def watchdog_timeout_s(self) -> float:
        """The watchdog's timeout: ``watchdog_cycles`` periods of ``rate_hz``."""
        return self.p.watchdog_cycles / self.p.rate_hz

    # ------------------------------------------------------------ the cycle
    def cycle(self, tick: Tick) -> None:
        cmd = self.command.value
        timeout = self.watchdog_timeout_s
        age = self.command.age_s(tick.t_ns)
        gap = (tick.t_ns - self._last_cycle_ns) / _NS
        self._last_cycle_ns = tick.t_ns
        if cmd is None or age >= timeout:
            if not self.tripped:
                if not self.lockstep and gap > timeout / 2 and not self._deferred:
                    self._deferred = True        # stalled itself: queued commands come first
                    return
                self.tripped = True
                self.trips += 1
                why = (f"no command for {age:.4f} s (timeout {self.p.watchdog_cycles} cycles "
                       f"= {timeout:g} s): brakes engaged, torque zero")
                self.get_logger().warning(f"watchdog: {why}")
                self._publish_status(why)
            self._deferred = False
            self._write(self.safe_tau, self.safe_brakes, tick.t_ns)
            return
        self._deferred = False
        tau, brakes = cmd.tau, cmd.brakes         # the input's own arrays: copied to change
        if any_at(tau, self.roles.passive) or any_at(brakes, self.roles.active):
            self.ignored_cycles += 1
            self.warn_once("ignored", "command asks torque of a joint without a motor or a brake "
                           "of a joint without one: that part is dropped")
            tau, brakes = tau * self._motor, brakes & self._brake
        tau_a, limited = self.limiter.limit(tau[self.active], self.roles.active_joints)
        if limited:
            tau = tau.copy()
            tau[self.active] = tau_a
        if self.tripped or limited != self.limited:
            was_tripped = self.tripped
            self.tripped = False
            self.limited = limited
            self._publish_status("commands again" if was_tripped else (
                f"torque limited at joints {list(limited)}" if limited else "torque within limits"))
        self._write(tau, brakes, tick.t_ns if self.lockstep else self.command.stamp_ns)

    def _write(self, tau: np.ndarray, brakes: np.ndarray, stamp_ns: int) -> None:
        self.last_tau, self.last_brakes = tau, brakes
        self.actuation.publish(actuation_to_msg(tau, brakes, max(stamp_ns, 0), self._msg))

    def _publish_status(self, message: str) -> None:
        state = "stopped" if self._stopped else ("tripped" if self.tripped else "ok")
        text = json.dumps({"watchdog": state, "limited": list(self.limited),
                           "limited_cycles": self.limiter.count,
                           "ignored_cycles": self.ignored_cycles, "message": message},
                          separators=(", ", ": "))
        if text != self._status:
            self._status = text
            self.status.publish(String(data=text))

    def on_cycle_error(self) -> None:
        """A cycle that raised: every brake engaged, no torque."""
        self.tripped = True
        self._write(self.safe_tau, self.safe_brakes, self.now_ns())

    def on_stop(self) -> None:
        """Engage every brake and cut the torque before the node goes."""
        self.tripped = True
        self._write(self.safe_tau, self.safe_brakes, self.now_ns())
        self._stopped = True
        self._publish_status("stopped: brakes engaged, torque zero")

    def diagnostics(self) -> dict[str, Any]:
        age = self.command.age_s(self.now_ns())
        return {"watchdog": "tripped" if self.tripped else "ok", "trips": self.trips,
                "limited_cycles": self.limiter.count, "ignored_cycles": self.ignored_cycles,
                "command_age_s": round(age, 6) if math.isfinite(age) else "none",
                "watchdog_timeout_s": self.watchdog_timeout_s}
