"""The simulated UARM (section 4.8): a plant a controller cannot tell from the arm.

One call, one control cycle: ``plant.step(torque, brakes)`` applies the commanded joint
torques of the active joints and the brake flags of the passive joints for one RK4 step of
``config.dt`` and returns the :class:`PlantState`. MuJoCo stays inside this module.

What the plant does, and never does
- It always runs the arm it was given, with its nominal parameters (B.1): controllers work
  on ``arm.scaled(du)``; the plant never takes an estimate.
- Actuator: the motor cannot give more than ``config.torque_limit`` at the joint, so that
  is what the joint receives when more is asked: the state flags it (``saturated``) and a
  SATURATION event is logged. Outside its power range (``arm.limits``, mode "power_cut") an
  active joint's motor gives 0 torque (``power_cut``), as the UARM's hardware does for joint 1
  outside [-120, 120] deg; the joint coasts, there is no limiter on it.
- Brakes are friction brakes: an engaged brake is the joint's Coulomb friction
  (``dof_frictionloss``) raised to ``config.brake_torque``, solved exactly by MuJoCo's no-slip
  pass. A brake engaged on a moving joint therefore decelerates it, as the real one does: the
  FB-22 stops the UARM's joint 2 from 1 rad/s within ~10 ms and 1.5e-3 rad; even the
  "ideal" brake takes a few steps (RK4 combines four stage accelerations, each of which
  would stop the joint, into a velocity factor of 0.375 per step: ~1e-3 rad of travel at
  1 rad/s). A load beyond the rating makes the joint slip.
  The plant reports any displacement of an engaged joint beyond ``config.slip_threshold``
  from where the brake engaged (``slipped``, SLIP event); it never snaps a velocity to zero
  and never clamps a state.
- Mechanical limiters (mode "stop") are MuJoCo joint ranges with stiff soft constraints: a
  joint pressed against one penetrates it slightly (``at_limit``, LIMIT event).
- Encoders: :meth:`Plant.counts` gives integer counts (4096 per revolution) of the true
  angles, with optional seeded noise; the velocity estimate is the encoder module's job
  (:mod:`uarm_ros.sensing`). ``PlantState.q`` and ``qd`` are the truth, for diagnostics.

Joint numbers in events are 1-based; arrays in the state are ordered as ``roles.active``
(``tau``, ``saturated``, ``power_cut``) or ``roles.passive`` (``brakes``, ``slip``,
``slipped``), or by joint (``q``, ``qd``, ``at_limit``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant.mjcf import arm_to_mjcf, base_friction, power_cut_joints, stop_joints
from uarm_ros.plant.plant_config import PlantConfig
from uarm_ros.sensing.encoder import rad_to_counts

Array = NDArray[np.float64]
_MAX_TORQUE = 1e10  # mjMAXVAL: MuJoCo replaces larger controls by 0 with a mere warning
BoolArray = NDArray[np.bool_]


class PlantError(RuntimeError):
    """The plant cannot do what it was asked (bad command shape, non-finite torque, divergence)."""


class EventKind(StrEnum):
    """What happened to a joint."""

    SATURATION = "saturation"           # asked for more than the actuator's limit: limit applied
    POWER_CUT = "power_cut"             # an active joint left its power range: motor off
    POWER_RESTORED = "power_restored"   # it came back into the range: motor on again
    LIMIT = "limit"                     # a joint reached its mechanical limiter
    SLIP = "slip"                       # an engaged joint moved beyond slip_threshold


@dataclass(frozen=True)
class PlantEvent:
    """One event: ``joint`` 1-based, ``t`` in s, ``value`` its magnitude in SI units
    (SATURATION: the commanded torque, N m; POWER_CUT/POWER_RESTORED/LIMIT: the joint
    angle, rad; SLIP: the displacement from where the brake engaged, rad).
    SATURATION and POWER_* are stamped at the start of the step they affect, LIMIT and
    SLIP at the end of the step in which they were seen. Each is logged once per onset
    (a saturation lasting 100 steps is one event; the state's flags say it goes on)."""

    kind: EventKind
    joint: int
    t: float
    value: float

    def __str__(self) -> str:
        unit = "N m" if self.kind is EventKind.SATURATION else "rad"
        return f"t={self.t:.4f} s joint {self.joint}: {self.kind.value} ({self.value:+.6g} {unit})"


class PlantState(NamedTuple):
    """The plant after a step (an immutable record; cheap to make every cycle).

    ``t`` (s); ``q``, ``qd`` (n,): true joint angles (rad) and velocities (rad/s);
    ``tau_cmd``, ``tau`` (n_a,): commanded and applied joint torques (N m);
    ``saturated``, ``power_cut`` (n_a,): the actuator limit was hit / the motor is off;
    ``brakes`` (n_p,): engaged; ``slip`` (n_p,): displacement since engagement (rad, 0 when
    released); ``slipped`` (n_p,): it exceeded ``slip_threshold`` during this engagement;
    ``at_limit`` (n,): pressed against a mechanical limiter;
    ``events``: what happened during the last ``step``/``steps`` call.
    ``q``, ``qd`` and ``slip`` are the caller's own copies; the other arrays are read-only
    (the plant replaces them, never changes them in place).
    """

    t: float
    q: Array
    qd: Array
    tau_cmd: Array
    tau: Array
    saturated: BoolArray
    power_cut: BoolArray
    brakes: BoolArray
    slip: Array
    slipped: BoolArray
    at_limit: BoolArray
    events: tuple[PlantEvent, ...]

    @property
    def any_slip(self) -> bool:
        """Some engaged joint moved beyond the slip threshold."""
        return bool(self.slipped.any())


def _ro(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (the plant replaces, never mutates, the arrays it shares)."""
    a.flags.writeable = False
    return a


class Plant:
    """The simulated arm behind ``step(torque, brakes)``.

    ``arm``: the true arm (nominal parameters); ``roles``: which joints have motors
    (a :class:`JointRoles` or a configuration string such as ``"3APP"``); ``config``: the
    hardware (:meth:`PlantConfig.uarm` by default); ``rng``: the encoder noise generator
    (default: seeded from ``config.encoder_seed``).

    ``mj_model``/``mj_data`` are exposed for tests and diagnostics only; a controller reads
    :meth:`counts` (or, in idealised studies, ``state.q``/``state.qd``).
    An instance owns its MuJoCo data: not to be shared between threads.
    """

    def __init__(self, arm: Arm, roles: JointRoles | str, config: PlantConfig | None = None,
                 rng: np.random.Generator | None = None) -> None:
        if isinstance(roles, str):
            roles = JointRoles.parse(roles, n=arm.n)
        if roles.n != arm.n:
            raise PlantError(f"roles are for {roles.n} joints, the arm {arm.name!r} has {arm.n}")
        if "(du=" in arm.name:  # the name Arm.scaled gives its estimates
            raise PlantError(
                f"arm {arm.name!r} is a controller's estimate (Arm.scaled); the plant always"
                " runs the nominal arm (B.1): give it the arm itself")
        self.arm = arm
        self.roles = roles
        self.config = cfg = config if config is not None else PlantConfig.uarm()
        self.n, self.n_a, self.n_p = arm.n, roles.n_a, roles.n_p
        self.dt = cfg.dt
        self.mjcf = arm_to_mjcf(arm, roles, cfg)
        self.mj_model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.mj_data = mujoco.MjData(self.mj_model)
        self._rng = rng if rng is not None else np.random.default_rng(cfg.encoder_seed)
        # views into MjData/MjModel buffers, made once (they stay valid across resets)
        self._qpos = self.mj_data.qpos
        self._qvel = self.mj_data.qvel
        self._ctrl = self.mj_data.ctrl
        self._floss = self.mj_model.dof_frictionloss

        # The per-joint checks run every step on a handful of joints: plain Python on
        # scalars is several times cheaper there than numpy calls on tiny arrays.
        self._passive = np.array(roles.passive, dtype=np.intp)
        self._passive_list = list(roles.passive)
        self._inv_gear = 1.0 / cfg.gear_ratio
        self._limit = cfg.torque_limit
        self._limited = math.isfinite(self._limit)
        self._threshold = cfg.slip_threshold
        coulomb, _ = base_friction(arm, roles, cfg)
        assert arm.friction is not None
        # frictionloss of each passive joint with its brake released / engaged
        self._floss_released = [coulomb[j] for j in roles.passive]
        self._floss_engaged = [arm.friction.coulomb[j] + cfg.brake_torque for j in roles.passive]
        lim = arm.joint_limits()
        # (position in roles.active, joint, lower, upper) of the power-cut joints
        self._cut = [(roles.active.index(j), j, float(lim[j, 0]), float(lim[j, 1]))
                     for j in power_cut_joints(arm, roles, cfg)]
        # (joint, lower, upper) of the joints with a mechanical limiter
        self._stops = [(j, float(lim[j, 0]), float(lim[j, 1]))
                       for j in stop_joints(arm, roles, cfg)]
        self.events: list[PlantEvent] = []
        self.reset(np.zeros(self.n))

    # ------------------------------------------------------------------ setup
    def reset(self, q0: ArrayLike, qd0: ArrayLike | float = 0.0,
              brakes: ArrayLike | None = None, t: float = 0.0) -> PlantState:
        """Start again at time ``t`` (s, default 0; a running simulation passes its own time
        to go on from there) from (q0, qd0) with the given brakes (default: all released).
        Clears the event log (the state returned holds the events of the start: a joint
        starting outside its power range or on a limiter); the encoder rng carries on."""
        q = np.asarray(q0, dtype=float)
        qd = np.asarray(qd0, dtype=float)
        if qd.ndim == 0:
            qd = np.full(self.n, float(qd))
        if q.shape != (self.n,) or qd.shape != (self.n,):
            raise PlantError(f"reset: q0 and qd0 must hold {self.n} values each, got shapes"
                             f" {q.shape} and {qd.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and math.isfinite(t)):
            raise PlantError(f"reset: q0 {q.tolist()}, qd0 {qd.tolist()} and t {t} must be "
                             "finite")
        m, d = self.mj_model, self.mj_data
        mujoco.mj_resetData(m, d)
        d.time = float(t)
        self._qpos[:] = q
        self._qvel[:] = qd
        self._floss[self._passive] = self._floss_released
        # flags as Python lists, mirrored by read-only arrays rebuilt only when one changes
        self._engaged_l = [False] * self.n_p
        self._engaged = _ro(np.zeros(self.n_p, dtype=bool))
        self._any_engaged = False
        self._q_hold = np.zeros(self.n_p)
        self._slipped_l = [False] * self.n_p
        self._slipped = _ro(np.zeros(self.n_p, dtype=bool))
        self._watch: list[tuple[int, int, float]] = []  # (k, joint, q_hold) to check for slip
        self._sat_l = [False] * self.n_a
        self._saturated = _ro(np.zeros(self.n_a, dtype=bool))
        self._cut_l = [False] * len(self._cut)
        self._cut_any = False
        self._power_cut = _ro(np.zeros(self.n_a, dtype=bool))
        self._stop_l = [False] * len(self._stops)
        self._at_limit = _ro(np.zeros(self.n, dtype=bool))
        self._tau_cmd = _ro(np.zeros(self.n_a))
        self._tau = _ro(np.zeros(self.n_a))
        self._new_events: list[PlantEvent] = []
        self.events = []
        mujoco.mj_forward(m, d)
        if brakes is not None:
            self._set_brakes(brakes)
        self._check_power()
        if self._stops:
            self._check_limits()
        return self.state

    # ------------------------------------------------------------------ stepping
    def step(self, torque: ArrayLike, brakes: ArrayLike) -> PlantState:
        """One RK4 step of ``dt``: ``torque`` (n_a,) N m at the active joints (after the gear),
        ``brakes`` (n_p,) engaged flags of the passive joints, both in ``roles`` order."""
        self._new_events = []
        flags = self._parse_brakes(brakes)  # validate both before changing anything
        tau_sat = self._command(torque)
        if flags is not None:
            self._apply_brakes(flags)
        self._advance(tau_sat)
        return self.state

    def steps(self, count: int, torque: ArrayLike, brakes: ArrayLike) -> PlantState:
        """``count`` steps holding the same command (a zero-order hold): the state at the end,
        with every event of the ``count`` steps. Cheaper than ``count`` calls of :meth:`step`."""
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
            raise PlantError(f"steps: count {count!r}; must be an integer >= 1")
        self._new_events = []
        flags = self._parse_brakes(brakes)
        tau_sat = self._command(torque)
        if flags is not None:
            self._apply_brakes(flags)
        advance = self._advance
        for _ in range(int(count)):
            advance(tau_sat)
        return self.state

    def _command(self, torque: ArrayLike) -> Array:
        """Validate the command, apply the actuator limit, flag saturation."""
        tau = np.array(torque, dtype=float)  # the caller's array may change later: copy
        if tau.shape != (self.n_a,):
            if tau.ndim == 0 and self.n_a == 1:
                tau = tau.reshape(1)
            else:
                raise PlantError(
                    f"torque: expected {self.n_a} value(s), one per active joint "
                    f"{list(self.roles.active_joints)}, got shape {tau.shape}")
        values = tau.tolist()
        if not all(abs(v) < _MAX_TORQUE for v in values):  # also catches nan
            raise PlantError(f"torque: {values} is not finite or beyond {_MAX_TORQUE:g} N m"
                             " (MuJoCo would zero it silently)")
        self._tau_cmd = _ro(tau)
        if not self._limited:
            return tau
        limit = self._limit
        sat = [abs(v) > limit for v in values]
        if sat != self._sat_l:
            t = self.mj_data.time
            for k, (now, was) in enumerate(zip(sat, self._sat_l, strict=True)):
                if now and not was:
                    self._log(EventKind.SATURATION, self.roles.active[k], t, values[k])
            self._sat_l = sat
            self._saturated = _ro(np.array(sat, dtype=bool))
        if any(sat):
            return _ro(np.clip(tau, -limit, limit))
        return tau

    def _set_brakes(self, brakes: ArrayLike) -> None:
        flags = self._parse_brakes(brakes)
        if flags is not None:
            self._apply_brakes(flags)

    def _parse_brakes(self, brakes: ArrayLike) -> list[bool] | None:
        """The flags as a list of bools, or None when they equal the current ones."""
        if isinstance(brakes, np.ndarray):
            if brakes.shape != (self.n_p,):
                raise self._brakes_error(brakes)
            flags = brakes.tolist()
        else:
            try:
                flags = list(brakes)  # type: ignore[arg-type]
            except TypeError:
                raise self._brakes_error(brakes) from None
            if len(flags) != self.n_p:
                raise self._brakes_error(brakes)
        if flags == self._engaged_l:  # the usual case: nothing changed (1 == True too)
            return None
        if not all(isinstance(f, bool | int | float | np.bool_) and f in (0, 1) for f in flags):
            raise PlantError(f"brakes: {flags}; each flag must be True/False (or 1/0)")
        return [bool(f) for f in flags]

    def _apply_brakes(self, flags: list[bool]) -> None:
        for k, (now, was) in enumerate(zip(flags, self._engaged_l, strict=True)):
            if now != was:
                j = self._passive_list[k]
                self._floss[j] = self._floss_engaged[k] if now else self._floss_released[k]
                self._q_hold[k] = self._qpos[j]
                self._slipped_l[k] = False
        self._engaged_l = flags
        self._engaged = _ro(np.array(flags, dtype=bool))
        self._slipped = _ro(np.array(self._slipped_l, dtype=bool))
        self._any_engaged = any(flags)
        self._rewatch()

    def _brakes_error(self, brakes: object) -> PlantError:
        return PlantError(
            f"brakes: expected {self.n_p} flag(s), one per passive joint "
            f"{list(self.roles.passive_joints)}, got {brakes!r}")

    def _rewatch(self) -> None:
        """The engaged joints that have not slipped yet: the ones to check every step."""
        self._watch = [(k, self._passive_list[k], float(self._q_hold[k]))
                       for k in range(self.n_p) if self._engaged_l[k] and not self._slipped_l[k]]

    def _check_power(self) -> None:
        """Flag the active joints outside their power range (events on every change)."""
        if not self._cut:
            return
        qpos, flags = self._qpos, self._cut_l
        changed = False
        for i, (_, j, lo, hi) in enumerate(self._cut):
            x = qpos[j]
            out = x < lo or x > hi
            if out != flags[i]:
                kind = EventKind.POWER_CUT if out else EventKind.POWER_RESTORED
                self._log(kind, j, self.mj_data.time, float(x))
                flags[i] = out
                changed = True
        if changed:
            cut = np.zeros(self.n_a, dtype=bool)
            for (pos, _, _, _), out in zip(self._cut, flags, strict=True):
                cut[pos] = out
            self._power_cut = _ro(cut)
            self._cut_any = any(flags)

    def _advance(self, tau_sat: Array) -> None:
        d = self.mj_data
        t0 = d.time
        self._check_power()
        if self._cut_any:
            tau = tau_sat.copy()
            for (pos, _, _, _), out in zip(self._cut, self._cut_l, strict=True):
                if out:
                    tau[pos] = 0.0
            self._tau = _ro(tau)
        else:
            self._tau = tau_sat
        np.multiply(self._tau, self._inv_gear, out=self._ctrl)
        mujoco.mj_step(self.mj_model, d)
        if not d.time > t0:  # MuJoCo resets the data when the state blows up
            raise PlantError(
                f"the simulation diverged after t = {t0:.6f} s (MuJoCo reset its state);"
                " check the torques and the step dt")
        if self._watch:
            qpos, threshold = self._qpos, self._threshold
            for k, j, hold in self._watch:
                disp = qpos[j] - hold
                if abs(disp) > threshold:
                    self._log(EventKind.SLIP, j, d.time, float(disp))
                    self._slipped_l[k] = True
                    self._slipped = _ro(np.array(self._slipped_l, dtype=bool))
                    self._rewatch()
        if self._stops:
            self._check_limits()

    def _check_limits(self) -> None:
        qpos, flags = self._qpos, self._stop_l
        changed = False
        for i, (j, lo, hi) in enumerate(self._stops):
            x = qpos[j]
            at = x <= lo or x >= hi
            if at != flags[i]:
                if at:
                    self._log(EventKind.LIMIT, j, self.mj_data.time, float(x))
                flags[i] = at
                changed = True
        if changed:
            at_limit = np.zeros(self.n, dtype=bool)
            for (j, _, _), at in zip(self._stops, flags, strict=True):
                at_limit[j] = at
            self._at_limit = _ro(at_limit)

    def _log(self, kind: EventKind, joint0: int, t: float, value: float) -> None:
        event = PlantEvent(kind, joint0 + 1, float(t), value)
        self._new_events.append(event)
        self.events.append(event)

    # ------------------------------------------------------------------ reading
    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return float(self.mj_data.time)

    @property
    def state(self) -> PlantState:
        """The current state (its events are those of the last step/steps call)."""
        if self._any_engaged:
            slip = self._qpos[self._passive] - self._q_hold
            slip *= self._engaged
        else:
            slip = np.zeros(self.n_p)
        return PlantState(
            float(self.mj_data.time), self._qpos.copy(), self._qvel.copy(),
            self._tau_cmd, self._tau, self._saturated, self._power_cut,
            self._engaged, slip, self._slipped, self._at_limit, tuple(self._new_events),
        )

    def counts(self) -> NDArray[np.int64]:
        """Encoder counts of every joint (integers, ``config.counts_per_rev`` per revolution),
        with ``config.encoder_noise_counts`` of Gaussian noise drawn from the plant's rng."""
        q = self._qpos
        sigma = self.config.encoder_noise_counts
        if sigma > 0:
            q = q + self._rng.normal(0.0, sigma * 2.0 * math.pi / self.config.counts_per_rev,
                                     self.n)
        return rad_to_counts(q, self.config.counts_per_rev)

    def holding_torque(self) -> Array:
        """Constraint torque on each passive joint (N m, (n_p,)) as MuJoCo computed it for the
        last step: the brake's friction plus any limiter force. Diagnostics only (compare
        with ``config.brake_torque``)."""
        return self.mj_data.qfrc_constraint[self._passive].copy()

    def __repr__(self) -> str:
        return (f"Plant({self.arm.name!r}, {self.roles.label()!r}, config={self.config.name!r},"
                f" dt={self.dt}, t={self.t:.4f})")


def make_plant(arm: Arm, roles: JointRoles | str | Sequence[int],
               config: PlantConfig | str = "uarm", rng: np.random.Generator | None = None) -> Plant:
    """A :class:`Plant` from loose arguments: roles as a configuration string ("3APP") or
    1-based active joint numbers, config as a preset name ("uarm", "ideal") or a PlantConfig."""
    if not isinstance(roles, JointRoles):
        roles = JointRoles.parse(roles if isinstance(roles, str) else list(roles), n=arm.n)
    cfg = PlantConfig.preset(config) if isinstance(config, str) else config
    return Plant(arm, roles, cfg, rng)
