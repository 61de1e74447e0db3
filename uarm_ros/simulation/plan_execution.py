"""Closed-loop execution of a plan (chapter 5) on the simulated plant with the VSC.

Section 5.3: "the motions between the via points ... are *closed-loop* motions, executed with
the variable structure controller"; each P motion is cut into small steps on fifth-order
polynomials (:func:`uarm_ros.planning.execution_steps`). :class:`ClosedLoopRunner` is a
:data:`~uarm_ros.planning.StepRunner` that executes those steps one after the other on one
:class:`~uarm_ros.plant.Plant`, each from the state the last one left, through the same
cycle loop as :func:`~uarm_ros.simulation.simulate_ptp` (``run._loop``: read the sensor,
compute, record, step the plant with a zero-order hold).

One step, cycle by cycle (t in plant time, t0 the step's first cycle, T its duration):

1. *move* (t0 <= t < t0 + T): brakes engaged on every passive joint the motion keeps locked,
   released on its unlocked ones; the controlled joints follow the quintic
   :class:`~uarm_ros.control.QuinticTrajectory` from their measured angles at t0 to
   ``step.q_c_target``, the VSC tracking q_d, qd_d and qdd_d ((4.38)); feedback
   linearisation of the step's strategy (A, P or AP) on the estimated model.
2. *lock* (t >= t0 + T; the reference holds the target): each unlocked passive joint is
   locked (brake on) at the first cycle its measured error is within ``criterion.tol`` (and
   its measured speed below ``criterion.lock_velocity``, no bound by default, as chapter 4's
   lock criterion); while some remain, the others are controlled on (an AP motion for the
   rest of a group, n_a > 1). One not locked ``lock_timeout`` s after t0 + T is locked where
   it is (a TIMEOUT event): while a passive joint stays unlocked at rest, the momentum left
   in it keeps the uncontrolled joints moving off the planned surface, so waiting is worse.
3. *hold*: once every passive joint is locked, the active joints are held by an A motion at
   their target (those the step controlled) or where they were at the switch (the others:
   "stopped where they are"). The step ends at the first cycle at which every controlled
   target is within ``tol`` and every measured joint speed below ``velocity``, and has been
   for ``hold`` s; or, with a TIMEOUT event, ``timeout`` s after the hold began (the
   residual velocity is then in the samples).

The plant runs the nominal arm; the controller the estimate ``arm.scaled(du)`` (B.1). The
samples are of the *true* state (for the checks); the controller reads the true state or
the encoders. A refused motion (controllability, a singular matrix, a non-finite torque) or
the plant stopping (divergence, joint 1 leaving its power range) aborts the step:
:class:`~uarm_ros.planning.StepAborted`, and the runner commands the safe state.

:func:`simulate_plan` plans nothing: it cuts a plan into steps, runs them through this
runner with :func:`~uarm_ros.planning.execute` and checks the executed path with
:func:`~uarm_ros.planning.check_path`.

Gains: a :class:`~uarm_ros.control.GainSet` (``--gains FILE``); by default
:data:`DEFAULT_PLAN_GAINS`, Table 4.4's VSC gains (gamma 10 1/s, P 20 rad/s^2, eps 0.2
rad/s) for every strategy, as the ``simulate`` CLI defaults. On section 5.3's plan they track
the quintics within 0.001 deg (P steps) with the exact model on the ideal plant, within
0.1 deg on the "uarm" plant and 0.23 deg (2.6 counts) with its encoders
(bench/bench_plan_execution.py; the tests check the outcome: deviation, clearance, goal).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.analysis.controllability import NotControllableError, require_controllable
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import GainSet, gains_from_dict
from uarm_ros.control.joint_control import JointController, Precheck
from uarm_ros.control.laws import TorqueLimiter
from uarm_ros.control.ptp import DEFAULT_LOCK_TOL
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION
from uarm_ros.control.trajectories import QuinticTrajectory, Reference, SetPoint, Trajectory
from uarm_ros.model import Arm, JointRoles, Motion
from uarm_ros.planning.execution import (
    DeviationReport,
    Execution,
    ExecutionStep,
    StepAborted,
    check_path,
    execute,
    execution_steps,
)
from uarm_ros.planning.obstacles import Obstacles
from uarm_ros.planning.planner import Plan
from uarm_ros.planning.sensitivity import MotionSamples
from uarm_ros.plant import EventKind, Plant, PlantConfig
from uarm_ros.sensing import Encoder, EncoderConfig
from uarm_ros.simulation.run import (
    SimulationError,
    Trace,
    _Cycle,
    _du,
    _loop,
    _Recorder,
    _sensor,
    plant_config,
)
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

DEFAULT_PLAN_GAINS = gains_from_dict(
    {"description": "Table 4.4's VSC gains for every strategy (chapter 5's closed loop)",
     "gains": {s: {"gamma": 10, "p": 20, "eps": 0.2} for s in ("P", "AP", "A")}},
    source="DEFAULT_PLAN_GAINS")
"""Table 4.4 (Example 4.1's VSC) for A, P and AP: gamma 10 1/s, P 20 rad/s^2, eps 0.2 rad/s."""


# ------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class RestCriterion:
    """When a step's joints are locked and when it has come to rest (module docstring,
    phases 2-3); measured values, SI units.

    ``tol`` (rad): a controlled joint is at its target when its measured error is within it
    (default 0.02 deg, the lock criterion of chapter 4; see :meth:`for_run`).
    ``lock_velocity`` (rad/s): a passive joint is locked only below this speed (default inf:
    no bound, as chapter 4). ``lock_timeout`` (s after the polynomial's end, default 0.5):
    lock it anyway. ``velocity`` (rad/s): at rest when every joint is slower (default
    0.5 deg/s) ... ``hold`` (s): ... for this long (default 20 ms). ``timeout`` (s after the
    hold began, default 2): end the step anyway."""

    tol: float = DEFAULT_LOCK_TOL
    lock_velocity: float = math.inf
    lock_timeout: float = 0.5
    velocity: float = math.radians(0.5)
    hold: float = 0.02
    timeout: float = 2.0

    def __post_init__(self) -> None:
        for name in ("tol", "velocity", "timeout", "lock_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"rest criterion {name}: {v!r}; must be a finite number > 0")
        if not self.lock_velocity > 0:
            raise ValueError(f"rest criterion lock_velocity: {self.lock_velocity!r} rad/s; must "
                             "be > 0 (inf for no bound)")
        if not (math.isfinite(self.hold) and self.hold >= 0):
            raise ValueError(f"rest criterion hold: {self.hold!r} s; must be a finite number >= 0")

    @classmethod
    def for_run(cls, config: PlantConfig, sensor: str) -> RestCriterion:
        """The default for a plant and sensor. Read exactly (sensor "true"): ``tol`` 0.02 deg
        on a frictionless plant, one encoder count (0.088 deg) with dry friction (the "uarm"
        preset's friction stops the VSC within a count, not within 0.02 deg:
        :mod:`uarm_ros.plant.plant_config`). With encoders: ``tol`` one count (an angle between
        two counts is read up to half a count off) and ``hold`` 0.1 s: a joint creeping at
        v changes count only every 1.5e-3 rad / v, and the filtered speed falls below
        ``velocity`` between counts, so a short hold would call a creeping arm at rest (the
        next P step would then start with momentum and leave its surface)."""
        count = 2.0 * math.pi / config.counts_per_rev
        if sensor == "encoder":
            return cls(tol=count, hold=0.1)
        if config.motor_coulomb > 0 or config.bearing_friction > 0:
            return cls(tol=count)
        return cls()


class StepEventKind(StrEnum):
    STEP_START = "step_start"   # a step begins (its motion installed)
    LOCK = "lock"               # an unlocked passive joint reached its target: brake engaged
    REST = "rest"               # the step came to rest
    TIMEOUT = "timeout"         # it did not within the criterion's timeout: ended anyway
    SLIP = "slip"               # the plant reports an engaged joint moving (brake slip)
    LIMIT = "limit"             # a joint reached its mechanical limiter
    SATURATION = "saturation"   # the actuator was asked for more than it can give
    REFUSED = "refused"         # a motion could not be controlled/computed: step aborted
    ABORTED = "aborted"         # the plant stopped or cut the motor: step aborted
    PLANT_RESET = "plant_reset"  # the runner was called from a configuration other than the plant's


_ROUTINE = (StepEventKind.STEP_START, StepEventKind.LOCK, StepEventKind.REST)


@dataclass(frozen=True)
class StepEvent:
    """One event: ``t`` (s since the runner's first step), ``step`` (0-based index into the
    steps run), ``joint`` (1-based or None), a message a user can read."""

    kind: StepEventKind
    t: float
    step: int
    joint: int | None
    message: str

    @property
    def routine(self) -> bool:
        """A step start, a lock or a rest: what every step does."""
        return self.kind in _ROUTINE

    def __str__(self) -> str:
        return f"t={self.t:.3f} s step {self.step + 1}: {self.message}"


@dataclass(frozen=True, eq=False)
class StepRecord:
    """How one step went: times (s since the runner's first step) of its start, of the
    polynomial's end and of its end; ``settled`` False after a TIMEOUT or an abort;
    ``target_error`` (n_a,) rad: target - true angle of the controlled joints at the end;
    ``residual_qd`` (n,) the true velocity at the end (rad/s); ``energy`` (4.45) over the
    step; ``trace`` every cycle (:class:`~uarm_ros.simulation.Trace`, plant time)."""

    index: int
    step: ExecutionStep
    t_start: float
    t_motion_end: float
    t_end: float
    settled: bool
    target_error: Array
    residual_qd: Array
    energy: float
    trace: Trace


# ------------------------------------------------------------------ the runner
class _OncePerInstant(Encoder):
    """The encoder read once per instant: a second read at the same time (the first cycle of
    a step is the last cycle of the one before, which the plant did not step) returns the
    same reading instead of differentiating over a zero interval."""

    def __init__(self, base: Encoder) -> None:
        super().__init__(base.n, base.config)
        self._t: float | None = None
        self._last: tuple[Array, Array] | None = None

    def reset(self) -> None:
        super().reset()
        self._t, self._last = None, None

    def update(self, counts: ArrayLike, t: float) -> tuple[Array, Array]:
        if self._last is not None and t == self._t:
            return self._last
        self._last = super().update(counts, t)
        self._t = t
        return self._last


class _Step:
    """The cycle callback of one step (module docstring): move, lock, hold until at rest."""

    def __init__(self, runner: ClosedLoopRunner, index: int, step: ExecutionStep,
                 t0: float) -> None:
        self.r = runner
        self.index = index
        self.step = step
        crit = runner.criterion
        self.t_motion_end = t0 + step.duration
        self.t_lock_timeout = self.t_motion_end + crit.lock_timeout
        self.t_timeout = self.t_motion_end + crit.timeout      # moved on when the hold begins
        roles = runner.roles
        self.targets = {j: float(v) for j, v in zip(step.motion.controlled, step.q_c_target,
                                                     strict=True)}
        self.engaged = {j: j not in step.motion.unlocked for j in roles.passive}
        self.pending = list(step.motion.unlocked)     # passive joints still to lock
        self.since: float | None = None               # rest criterion holding since
        self.done = False
        self.settled = False
        self.failure: str | None = None
        self.ref: Trajectory | None = None
        self.controlled: list[int] = list(step.motion.controlled)
        self.goal_idx: list[int] = []                 # controlled joints with a target
        self.goal_val: Array = np.zeros(0)
        self._brakes = self._brake_array()
        self._seen = len(runner.plant.events)
        self._ref_row = np.full(roles.n, np.nan)
        self._last_ref: Reference | None = None

    # -- helpers
    def _brake_array(self) -> NDArray[np.bool_]:
        a = np.array([self.engaged[j] for j in self.r.roles.passive], dtype=bool)
        a.flags.writeable = False
        return a

    def _event(self, kind: StepEventKind, t: float, joint: int | None, message: str) -> None:
        self.r.events.append(StepEvent(kind, self.r.t_offset + t, self.index, joint, message))

    def _abort(self, kind: StepEventKind, t: float, message: str) -> _Cycle:
        self.failure = message
        self.done = True
        self._event(kind, t, None, message)
        for j in self.engaged:
            self.engaged[j] = True
        self._brakes = self._brake_array()
        return self._safe()

    def _safe(self) -> _Cycle:
        return _Cycle(np.zeros(self.r.roles.n), self._brakes, self.index, math.nan)

    def _install(self, motion: Motion, ref: Trajectory, t: float, q: Array) -> bool:
        """Switch the controller to ``motion`` with a fresh law; False (and aborted) if refused."""
        r = self.r
        try:
            law = r.gains.law(motion)
            if r.ctl is None:
                r.ctl = JointController(r.estimate, motion, law, r.limiter,
                                        max_condition=r.max_condition, precheck=r.precheck, q=q)
            else:
                r.ctl.switch(motion, law, q=q)
        except (ControlError, NotControllableError, GainsError, ValueError) as exc:
            self._abort(StepEventKind.REFUSED, t, f"{motion.describe()} refused at "
                        f"{_deg(q)}: {exc}")
            return False
        self.ref = ref
        self.controlled = list(motion.controlled)
        self.goal_idx = [j for j in self.controlled if j in self.targets]
        self.goal_val = np.array([self.targets[j] for j in self.goal_idx])
        return True

    def start(self, t: float, q: Array) -> bool:
        st = self.step
        c = list(st.motion.controlled)
        ref = QuinticTrajectory(q[c], st.q_c_target, t, self.t_motion_end)
        if not self._install(st.motion, ref, t, q):
            return False
        self._event(StepEventKind.STEP_START, t, None,
                    f"{st.motion.describe()} to {_deg(st.q_c_target)} in {st.duration:.3f} s")
        return True

    def _plant_events(self, t: float) -> bool:
        """Report the plant's new events; False when one aborts the step."""
        evs = self.r.plant.events
        if len(evs) == self._seen:
            return True
        new, self._seen = evs[self._seen:], len(evs)
        for ev in new:
            j = ev.joint
            if ev.kind is EventKind.SLIP:
                self._event(StepEventKind.SLIP, t, j,
                            f"joint {j} slipped: its brake is engaged but it moved "
                            f"{math.degrees(ev.value):+.4f} deg (the brake cannot hold the load)")
            elif ev.kind is EventKind.LIMIT:
                self._event(StepEventKind.LIMIT, t, j, f"joint {j} reached its mechanical "
                            f"limiter at {math.degrees(ev.value):+.2f} deg")
            elif ev.kind is EventKind.SATURATION:
                self._event(StepEventKind.SATURATION, t, j, f"joint {j}'s actuator saturated "
                            f"(asked {ev.value:+.3g} N m)")
            elif ev.kind is EventKind.POWER_CUT:
                self._abort(StepEventKind.ABORTED, t, f"joint {j} left its power range at "
                            f"{math.degrees(ev.value):+.2f} deg: the motor is off and the arm "
                            "coasts; the plan cannot go on")
                return False
        return True

    # -- the cycle
    def __call__(self, t: float, q: Array, qd: Array, slipped: Any) -> _Cycle:
        if self.done:                       # the loop's last call after an abort or the rest
            return self._safe()
        if not self._plant_events(t):
            return self._safe()
        if t >= self.t_motion_end - 1e-12:
            self._settle(t, q, qd)
            if self.failure is not None:
                return self._safe()
        ctl = self.r.ctl
        assert ctl is not None and self.ref is not None
        self._last_ref = ref = self.ref.sample(t)
        try:
            out = ctl.compute(t, q, qd, ref)
        except ControlError as exc:
            return self._abort(StepEventKind.REFUSED, t, f"{ctl.motion.describe()} refused: {exc}")
        return _Cycle(out.tau, self._brakes, self.index, out.rho_tau)

    def _settle(self, t: float, q: Array, qd: Array) -> None:
        crit = self.r.criterion
        if self.pending:
            late = t >= self.t_lock_timeout - 1e-12
            newly = [j for j in self.pending if late or (
                abs(self.targets[j] - q[j]) <= crit.tol and abs(qd[j]) <= crit.lock_velocity)]
            if newly:
                for j in newly:
                    self.pending.remove(j)
                    self.engaged[j] = True
                    e = math.degrees(self.targets[j] - q[j])
                    if abs(self.targets[j] - q[j]) <= crit.tol and abs(qd[j]) <= crit.lock_velocity:
                        self._event(StepEventKind.LOCK, t, j + 1,
                                    f"joint {j + 1} locked: error {e:+.4f} deg")
                    else:
                        self._event(StepEventKind.TIMEOUT, t, j + 1,
                                    f"joint {j + 1} locked where it is, {crit.lock_timeout:g} s "
                                    f"after the polynomial's end: error {e:+.4f} deg, speed "
                                    f"{math.degrees(qd[j]):+.3f} deg/s (criterion "
                                    f"{math.degrees(crit.tol):.4f} deg)")
                self._brakes = self._brake_array()
                if not self._install(*self._rest_motion(q), t, q):
                    return
                self.since = None
                if not self.pending:
                    self.t_timeout = t + crit.timeout
            return
        if not self.done:
            ok = bool(np.all(np.abs(qd) <= crit.velocity))
            if ok and self.goal_idx:
                ok = bool(np.all(np.abs(self.goal_val - q[self.goal_idx]) <= crit.tol))
            if ok:
                if self.since is None:
                    self.since = t
                if t - self.since >= crit.hold - 1e-12:
                    self.done = self.settled = True
                    self._event(StepEventKind.REST, t, None, "at rest")
                    return
            else:
                self.since = None
        if t >= self.t_timeout - 1e-12 and not self.done:
            err = {j + 1: round(math.degrees(self.targets[j] - q[j]), 4) for j in self.targets}
            speed = round(math.degrees(float(np.max(np.abs(qd)))), 3)
            self._event(StepEventKind.TIMEOUT, t, None,
                        f"not at rest {crit.timeout:g} s after the hold began (errors "
                        f"{err} deg, max speed {speed} deg/s): next step")
            self.done = True

    def _rest_motion(self, q: Array) -> tuple[Motion, Trajectory]:
        """The motion once some unlocked joints are locked: the rest of them with enough active
        joints (those of the step first), or the A motion holding the active joints."""
        roles = self.r.roles
        k = roles.n_a - len(self.pending)
        mine = [j for j in self.step.motion.controlled if j in roles.active]
        extra = (mine + [j for j in roles.active if j not in mine])[:k]
        motion = roles.motion(controlled=tuple(extra) + tuple(self.pending))
        ref = np.array([self.targets.get(j, float(q[j])) for j in motion.controlled])
        return motion, SetPoint(ref)

    def reference_row(self) -> Array:
        """The last cycle's reference of the controlled joints (nan elsewhere), for the trace."""
        row = self._ref_row
        row[:] = np.nan
        if self._last_ref is not None:
            row[self.controlled] = self._last_ref.q
        return row


class ClosedLoopRunner:
    """A :data:`~uarm_ros.planning.StepRunner` on the simulated plant (module docstring).

    ``arm``: the nominal arm the plant runs; the controller's model is ``arm.scaled(du)``
    or ``estimate``. ``gains``: per strategy (default :data:`DEFAULT_PLAN_GAINS`; a file's
    ``torque_limit`` makes the limiter). ``plant``: "ideal", "uarm" or a
    :class:`~uarm_ros.plant.PlantConfig`; ``sensor``: "true" or "encoder"; ``criterion``:
    :class:`RestCriterion` (default :meth:`RestCriterion.for_sensor`); ``dt``: control cycle
    and plant step (s). ``precheck``: the controllability test before every motion.

    State: the plant (created at the first call, at rest at ``q_now`` with the first step's
    brakes), ``t_offset`` (s of simulated time before the current plant run), ``events``,
    ``records`` (one :class:`StepRecord` per step), ``energy``; ``failed``/``error`` after an
    abort (later calls raise :class:`~uarm_ros.planning.StepAborted` at once). A call from a
    configuration farther than ``restart_tol`` (rad) from the plant's restarts the plant
    there at rest (a PLANT_RESET event): :func:`~uarm_ros.planning.execute` always calls it
    from where the last step ended. Not thread-safe.
    """

    def __init__(self, arm: Arm, roles: JointRoles | str, gains: GainSet | None = None, *,
                 du: float | Sequence[float] = 1.0, estimate: Arm | None = None,
                 plant: str | PlantConfig = "ideal",
                 sensor: Literal["true", "encoder"] = "true",
                 encoder: EncoderConfig | None = None,
                 criterion: RestCriterion | None = None, dt: float = 1e-3,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 precheck: Precheck | None = require_controllable,
                 restart_tol: float = 1e-9) -> None:
        if isinstance(roles, str):
            roles = JointRoles.parse(roles, n=arm.n)
        if roles.n != arm.n:
            raise SimulationError(f"roles {roles.label()} are for {roles.n} joints, the arm "
                                  f"{arm.name!r} has {arm.n}")
        if roles.n_p == 0:
            raise SimulationError(f"roles {roles.label()}: every joint is active; the plans of "
                                  "chapter 5 are for arms with passive joints")
        self.arm, self.roles = arm, roles
        self.du = _du(du)
        self.estimate = estimate if estimate is not None else (
            arm if self.du == (1.0, 1.0, 1.0, 1.0) else arm.scaled(self.du))
        self.gains = gains if gains is not None else DEFAULT_PLAN_GAINS
        self.limiter: TorqueLimiter | None = self.gains.limiter(roles.n_a)
        self.config = plant_config(plant, dt)
        self.sensor = sensor
        base = _sensor(sensor, arm.n, self.config, encoder)
        self._encoder: Encoder | None = None if base is None else _OncePerInstant(base)
        self.criterion = criterion if criterion is not None else RestCriterion.for_run(
            self.config, sensor)
        if sensor == "encoder" and self.criterion.tol < math.pi / self.config.counts_per_rev:
            raise SimulationError(
                f"rest criterion tol {math.degrees(self.criterion.tol):.4f} deg is below half an "
                f"encoder count ({180.0 / self.config.counts_per_rev:.4f} deg): a target between "
                "two counts could never be reached; use at least half a count")
        self.max_condition = max_condition
        self.precheck = precheck
        self.restart_tol = float(restart_tol)
        self.plant: Plant = Plant(arm, roles, self.config)
        self._started = False
        self.ctl: JointController | None = None
        self.t_offset = 0.0
        self.events: list[StepEvent] = []
        self.records: list[StepRecord] = []
        self.energy = 0.0
        self.error: str | None = None
        self.wall_time = 0.0

    @property
    def failed(self) -> bool:
        return self.error is not None

    @property
    def t(self) -> float:
        """Simulated time since the first step (s)."""
        return self.t_offset + self.plant.t

    def _restart(self, q: Array, step: ExecutionStep, why: str | None) -> None:
        if self._started:
            self.t_offset += self.plant.t
        brakes = np.array([j not in step.motion.unlocked for j in self.roles.passive])
        self.plant.reset(q, 0.0, brakes)
        if self._encoder is not None:
            self._encoder.reset()
        if why is not None:
            self.events.append(StepEvent(StepEventKind.PLANT_RESET, self.t_offset,
                                         len(self.records), None, why))
        self._started = True

    def __call__(self, step: ExecutionStep, q_now: Array) -> MotionSamples:
        q_now = np.asarray(q_now, dtype=float)
        if q_now.shape != (self.arm.n,):
            raise ValueError(f"q_now: expected {self.arm.n} joint angles, got shape {q_now.shape}")
        if step.motion.roles != self.roles:
            raise ValueError(f"step {step.motion.describe()} is for roles "
                             f"{step.motion.roles.label()}; this runner's are {self.roles.label()}")
        index = len(self.records)
        if self.failed:
            raise StepAborted(f"not run: an earlier step was aborted ({self.error})",
                              MotionSamples(np.zeros(1), q_now[None, :].copy(),
                                            np.zeros((1, self.arm.n))))
        if not self._started:
            self._restart(q_now, step, None)
        elif float(np.max(np.abs(self.plant.state.q - q_now))) > self.restart_tol:
            self._restart(q_now, step, f"called from {_deg(q_now)}, not from where the plant "
                                       f"is ({_deg(self.plant.state.q)}): restarted there at rest")
        wall = time.perf_counter()
        plant = self.plant
        t0 = plant.t
        cyc = _Step(self, index, step, t0)
        q0 = plant.state.q if self._encoder is None else \
            self._encoder.update(plant.counts(), t0)[0]
        ok = cyc.start(t0, q0)
        crit = self.criterion
        max_steps = int(math.ceil((step.duration + crit.lock_timeout + crit.timeout)
                                  / self.config.dt)) + 3
        rec = _Recorder(max_steps + 1, self.arm.n, self.roles.n_p, self.arm.n)
        failure: str | None = None
        energy = 0.0
        if ok:
            energy, _, failure = _loop(plant, self._encoder, cyc, lambda t: cyc.done,
                                       max_steps + 1, rec, cyc.reference_row, None, 0.0)
        else:       # refused before anything moved: one sample of where it stands
            rec.t[0], rec.q[0], rec.qd[0] = t0, plant.state.q, plant.state.qd
            rec.k = 1
        if failure is not None:
            cyc._abort(StepEventKind.ABORTED, plant.t, failure)
        self.energy += energy
        tr = rec.trace()
        state = plant.state
        c = list(step.motion.controlled)
        self.records.append(StepRecord(
            index=index, step=step, t_start=self.t_offset + t0,
            t_motion_end=self.t_offset + t0 + step.duration, t_end=self.t_offset + plant.t,
            settled=cyc.settled, target_error=step.q_c_target - state.q[c],
            residual_qd=state.qd, energy=energy, trace=tr))
        self.wall_time += time.perf_counter() - wall
        samples = MotionSamples(t=tr.t - t0, q=tr.q, qd=tr.qd)
        if cyc.failure is not None:
            self.error = cyc.failure
            raise StepAborted(cyc.failure, samples)
        return samples


def _deg(q: ArrayLike) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in np.asarray(rad_to_deg(np.asarray(q)))) + "] deg"


# ------------------------------------------------------------------ a whole plan
@dataclass(frozen=True)
class PlanTimings:
    """Wall times (s) of planning (the plan's own stats, nan if unknown), cutting the plan
    into steps and simulating them; the simulated time (s)."""

    plan: float
    steps: float
    simulate: float
    simulated: float

    @property
    def real_time_factor(self) -> float:
        return self.simulated / self.simulate if self.simulate > 0 else math.inf


@dataclass(frozen=True, eq=False)
class PlanRun:
    """A plan executed closed loop: the steps, the executed samples (true state), the check
    against the plan, the events and per-step records, the timings."""

    plan: Plan
    steps: tuple[ExecutionStep, ...]
    execution: Execution
    report: DeviationReport
    events: tuple[StepEvent, ...]
    records: tuple[StepRecord, ...]
    timings: PlanTimings
    plant: str
    sensor: str
    energy: float

    @property
    def completed(self) -> bool:
        """Every step ran (none was aborted)."""
        return self.execution.completed and self.execution.steps_run == len(self.steps)

    @property
    def timeouts(self) -> int:
        return sum(1 for e in self.events if e.kind is StepEventKind.TIMEOUT)

    @property
    def slips(self) -> tuple[int, ...]:
        """Passive joints (1-based) whose brake slipped."""
        return tuple(sorted({e.joint for e in self.events
                             if e.kind is StepEventKind.SLIP and e.joint is not None}))

    @property
    def ok(self) -> bool:
        """Completed, no slip, and the check passed (collision-free, within the tolerance)."""
        return self.completed and not self.slips and self.report.ok

    def to_json_dict(self) -> dict[str, Any]:
        """The ``executed`` object of ``python -m uarm_ros.plan --execute --json``."""
        rep = self.report
        tol = rep.tolerance
        clear = rep.min_clearance
        return {
            "plant": self.plant,
            "sensor": self.sensor,
            "completed": self.completed,
            "error": self.execution.error,
            "steps": len(self.steps),
            "steps_run": self.execution.steps_run,
            "max_deviation_deg": round(float(rad_to_deg(rep.max_deviation)), 6),
            "tolerance_deg": None if tol is None else round(float(rad_to_deg(tol)), 6),
            "deviates": rep.deviates,
            "min_clearance_m": round(clear, 6) if math.isfinite(clear) else None,
            "collisions": int(len(rep.colliding)),
            "outside_limits": int(len(rep.outside_limits)),
            "final_error_deg": [round(float(v), 6) for v in rad_to_deg(rep.final_error)],
            "final_deg": [round(float(v), 6) for v in rad_to_deg(self.execution.q[-1])],
            "timeouts": self.timeouts,
            "slips": list(self.slips),
            "events": [str(e) for e in self.events if not e.routine],
            "energy": round(self.energy, 6),
            "simulated_s": round(self.timings.simulated, 6),
            "wall_s": {"plan": round(self.timings.plan, 4), "steps": round(self.timings.steps, 4),
                       "simulate": round(self.timings.simulate, 4)},
        }

    def describe(self) -> str:
        t = self.timings
        head = (f"executed {self.execution.steps_run} of {len(self.steps)} steps on the "
                f"{self.plant} plant ({self.sensor} sensor) in {t.simulated:.2f} s simulated, "
                f"{t.simulate:.2f} s wall ({t.real_time_factor:.0f}x real time)")
        err = ", ".join(f"{float(v):+.4f}" for v in rad_to_deg(self.report.final_error))
        lines = [head, "  " + self.report.describe(), f"  final error per joint [{err}] deg"]
        if not self.completed:
            lines.append(f"  ABORTED: {self.execution.error}")
        lines += [f"  {e}" for e in self.events if not e.routine]
        return "\n".join(lines)


def simulate_plan(arm: Arm, roles: JointRoles | str, plan: Plan,
                  plant: str | PlantConfig = "ideal",
                  sensor: Literal["true", "encoder"] = "true", *,
                  gains: GainSet | None = None, steps: Sequence[ExecutionStep] | None = None,
                  step_options: dict[str, Any] | None = None,
                  tolerance: float | None = math.radians(1.0),
                  obstacles: Obstacles | None = None,
                  progress: Callable[[int, int], None] | None = None,
                  **runner_options: Any) -> PlanRun:
    """Execute ``plan`` closed loop on the simulated plant and check it (module docstring).

    ``arm``: the nominal arm (the plant's; usually ``plan.arm``); ``steps``: the execution
    steps (default ``execution_steps(plan, **step_options)``); ``tolerance`` (rad): the
    deviation check_path flags (default 1 deg; None: none); ``obstacles``: check against these
    instead of ``plan.obstacles`` (the file's, for a plan made with a margin);
    ``progress(done, total)`` after
    every step; ``runner_options``: :class:`ClosedLoopRunner`'s keywords (du, estimate,
    encoder, criterion, dt, ...). The executed samples are checked segment by segment."""
    if isinstance(roles, str):
        roles = JointRoles.parse(roles, n=arm.n)
    if arm.n != plan.arm.n or roles.active != plan.roles.active:
        raise SimulationError(f"the plan is for {plan.arm.n} joints with {plan.roles.label()}; "
                              f"given {arm.n} joints with {roles.label()}")
    t0 = time.perf_counter()
    st = tuple(steps) if steps is not None else execution_steps(plan, **(step_options or {}))
    t_steps = time.perf_counter() - t0
    runner = ClosedLoopRunner(arm, roles, gains, plant=plant, sensor=sensor, **runner_options)
    total = len(st)

    def run(step: ExecutionStep, q_now: Array) -> MotionSamples:
        try:
            return runner(step, q_now)
        finally:
            if progress is not None:
                progress(len(runner.records), total)

    t1 = time.perf_counter()
    ex = execute(st, run, plan.start)
    t_sim = time.perf_counter() - t1
    report = check_path(plan, ex.q, segment_of=ex.segment_of(st) if st else None,
                        tolerance=tolerance, obstacles=obstacles)
    stats = plan.stats
    timings = PlanTimings(plan=stats.seconds if stats is not None else math.nan, steps=t_steps,
                          simulate=t_sim, simulated=runner.t)
    return PlanRun(plan=plan, steps=st, execution=ex, report=report, events=tuple(runner.events),
                   records=tuple(runner.records), timings=timings, plant=runner.config.name,
                   sensor=sensor, energy=runner.energy)


__all__ = ["DEFAULT_PLAN_GAINS", "ClosedLoopRunner", "PlanRun", "PlanTimings", "RestCriterion",
           "StepEvent", "StepEventKind", "StepRecord", "simulate_plan"]
