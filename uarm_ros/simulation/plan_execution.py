"""Closed-loop execution of a plan (chapter 5) on the simulated plant with the VSC.

Section 5.3: "the motions between the via points ... are *closed-loop* motions, executed with
the variable structure controller"; each P motion is cut into small steps on fifth-order
polynomials (:func:`uarm_ros.planning.execution_steps`). :class:`ClosedLoopRunner` is a
:data:`~uarm_ros.planning.StepRunner` that executes those steps one after the other on one
:class:`~uarm_ros.plant.Plant`, each from the state the last one left, through the same
cycle loop as :func:`~uarm_ros.simulation.simulate_ptp` (``run._loop``: read the sensor,
compute, record, step the plant with a zero-order hold) and the same goal runner as the
simulation and the controller node (:mod:`uarm_ros.control.goals`).

Each step is a :class:`~uarm_ros.control.goals.FollowGoal` on a quintic reference
(:meth:`FollowGoal.step <uarm_ros.control.goals.FollowGoal.step>`): *move* along the
fifth-order polynomial from the measured angles to ``step.q_c_target`` in ``step.duration``,
brakes engaged on every passive joint the motion keeps locked; *lock* each unlocked passive
joint once within the rest criterion's lock band after the polynomial's end (or where it is
``lock_timeout`` s later: a TIMEOUT event); *hold* the active joints by the A motion at
their targets (or where they were) until at rest within the band (the follow goal's
verdict; the module docstring of :mod:`uarm_ros.control.goals.follow`). A step that comes
to rest outside its band, or is still moving within it at the rest timeout, is reported
(SETTLED_OUTSIDE, TIMEOUT) and the next step goes on from where it stopped, as a plan's
execution must; a refused motion (controllability, a singular matrix, a non-finite torque),
the power cut or the plant stopping (divergence) aborts the step:
:class:`~uarm_ros.planning.StepAborted`, and the runner commands the safe state.
:meth:`ClosedLoopRunner.run_goal` runs any goal (a point-to-point goal, for instance) the
same way.

The plant runs the nominal arm; the controller the estimate ``arm.scaled(du)`` (B.1). The
samples are of the *true* state (for the checks); the controller reads the true state or
the encoders.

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

from uarm_ros.analysis.controllability import require_controllable
from uarm_ros.control.gains import GainSet, gains_from_dict
from uarm_ros.control.goals import (
    EventKind,
    Failure,
    FollowGoal,
    Goal,
    GoalEvent,
    GoalResult,
    GoalRunner,
    GoalState,
    RestCriterion,
)
from uarm_ros.control.goals.events import angles_deg
from uarm_ros.control.joint_control import Precheck
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION
from uarm_ros.model import Arm, JointRoles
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
from uarm_ros.plant import EventKind as PlantEventKind
from uarm_ros.plant import Plant, PlantConfig
from uarm_ros.sensing import Encoder, EncoderConfig
from uarm_ros.simulation.run import (
    SimulationError,
    Trace,
    _Cycle,
    _du,
    _loop,
    _Recorder,
    _sensor,
    brake_limit_for,
    criterion_for,
    goal_context,
    plant_config,
    power_range,
)
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

DEFAULT_PLAN_GAINS = gains_from_dict(
    {"description": "Table 4.4's VSC gains for every strategy (chapter 5's closed loop)",
     "gains": {s: {"gamma": 10, "p": 20, "eps": 0.2} for s in ("P", "AP", "A")}},
    source="DEFAULT_PLAN_GAINS")
"""Table 4.4 (Example 4.1's VSC) for A, P and AP: gamma 10 1/s, P 20 rad/s^2, eps 0.2 rad/s."""


class StepEventKind(StrEnum):
    STEP_START = "step_start"   # a step begins (its motion installed)
    LOCK = "lock"               # an unlocked passive joint reached its target: brake engaged
    REST = "rest"               # the step came to rest within its band
    SETTLED_OUTSIDE = "settled_outside"  # it came to rest outside its band: next step
    TIMEOUT = "timeout"         # a lock or the rest did not come in time: went on anyway
    SLIP = "slip"               # an engaged joint moved (brake slip)
    LIMIT = "limit"             # a joint reached its mechanical limiter
    SATURATION = "saturation"   # the actuator was asked for more than it can give
    REFUSED = "refused"         # a motion could not be controlled/computed: step aborted
    ABORTED = "aborted"         # the plant stopped or cut the motor: step aborted
    PLANT_RESET = "plant_reset"  # the runner was called from a configuration other than the plant's


_ROUTINE = (StepEventKind.STEP_START, StepEventKind.LOCK, StepEventKind.REST)
_FROM_GOAL = {EventKind.START: StepEventKind.STEP_START, EventKind.LOCK: StepEventKind.LOCK,
              EventKind.LOCK_TIMEOUT: StepEventKind.TIMEOUT,
              EventKind.SUCCEEDED: StepEventKind.REST,
              EventKind.SETTLED_OUTSIDE: StepEventKind.SETTLED_OUTSIDE,
              EventKind.SLIP: StepEventKind.SLIP, EventKind.REJECTED: StepEventKind.REFUSED,
              EventKind.REFUSED: StepEventKind.REFUSED}
"""The goal events a plan run logs (FAILED: TIMEOUT when not at rest, REFUSED, ABORTED)."""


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
    polynomial's end and of its end; ``settled`` True when it came to rest within its band
    (the follow goal succeeded); ``target_error`` (n_a,) rad: target - true angle of the
    controlled joints at the end; ``residual_qd`` (n,) the true velocity at the end (rad/s);
    ``energy`` (4.45) over the step; ``result`` the goal's; ``trace`` every cycle
    (:class:`~uarm_ros.simulation.Trace`, plant time)."""

    index: int
    step: ExecutionStep
    t_start: float
    t_motion_end: float
    t_end: float
    settled: bool
    target_error: Array
    residual_qd: Array
    energy: float
    result: GoalResult
    trace: Trace


def _continues(result: GoalResult) -> bool:
    """A step result after which a plan goes on: at rest (within its band or not), or
    within its band but still moving at the rest timeout."""
    return result.state in (GoalState.SUCCEEDED, GoalState.SETTLED_OUTSIDE) or \
        result.failure is Failure.NOT_AT_REST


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


class ClosedLoopRunner:
    """A :data:`~uarm_ros.planning.StepRunner` on the simulated plant (module docstring).

    ``arm``: the nominal arm the plant runs; the controller's model is ``arm.scaled(du)``
    or ``estimate``. ``gains``: per strategy (default :data:`DEFAULT_PLAN_GAINS`; a file's
    ``torque_limit`` makes the limiter). ``plant``: "ideal", "uarm" or a
    :class:`~uarm_ros.plant.PlantConfig`; ``sensor``: "true" or "encoder"; ``criterion``:
    the :class:`~uarm_ros.control.goals.RestCriterion` (default
    :func:`~uarm_ros.simulation.run.criterion_for` the plant and sensor); ``dt``: control
    cycle and plant step (s). ``precheck``: the controllability test before every motion.
    ``brake_limit``: the controller keeps what it asks of the engaged brakes within their
    torque (:func:`~uarm_ros.simulation.run.brake_limit_for`; False: unprotected).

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
                 restart_tol: float = 1e-9, brake_limit: bool = True) -> None:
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
        self.config = plant_config(plant, dt)
        self.sensor = sensor
        base = _sensor(sensor, arm.n, self.config, encoder)
        self._encoder: Encoder | None = None if base is None else _OncePerInstant(base)
        self.criterion = criterion if criterion is not None else criterion_for(
            self.config, sensor)
        if sensor == "encoder" and \
                self.criterion.lock_tol < math.pi / self.config.counts_per_rev - 1e-15:
            raise SimulationError(
                f"rest criterion lock_tol {math.degrees(self.criterion.lock_tol):.4f} deg is "
                f"below half an encoder count ({180.0 / self.config.counts_per_rev:.4f} deg): a "
                "target between two counts could never be reached; use at least half a count")
        ctx = goal_context(self.estimate, roles, self.gains, self.criterion, precheck=precheck,
                           max_condition=max_condition,
                           brake_limit=brake_limit_for(self.config, brake_limit))
        self.runner = GoalRunner(ctx, power_range=power_range(arm, roles, self.config))
        self.restart_tol = float(restart_tol)
        self.plant: Plant = Plant(arm, roles, self.config)
        self._started = False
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

    def _restart(self, q: Array, brakes: NDArray[np.bool_], why: str | None) -> None:
        if self._started:
            self.t_offset += self.plant.t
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
        if self.failed:
            raise StepAborted(f"not run: an earlier step was aborted ({self.error})",
                              MotionSamples(np.zeros(1), q_now[None, :].copy(),
                                            np.zeros((1, self.arm.n))))
        crit = self.criterion
        goal = FollowGoal.step(step)
        rec = self.run_goal(goal, q_now, step.duration + crit.lock_timeout + crit.rest_timeout,
                            step=step)
        samples = MotionSamples(t=rec.trace.t - rec.trace.t[0], q=rec.trace.q, qd=rec.trace.qd)
        if not _continues(rec.result):
            self.error = rec.result.message
            raise StepAborted(rec.result.message, samples)
        return samples

    def run_goal(self, goal: Goal, q_now: ArrayLike, max_time: float, *,
                 step: ExecutionStep | None = None) -> StepRecord:
        """Run ``goal`` from ``q_now`` (rad; the plant is restarted there at rest when it is
        elsewhere) until its verdict, at most ``max_time`` s; its record (``step``: the plan
        step it executes, else None)."""
        q_now = np.asarray(q_now, dtype=float)
        index = len(self.records)
        brakes = np.ones(self.roles.n_p, dtype=bool) if step is None else \
            np.array([j not in step.motion.unlocked for j in self.roles.passive])
        if not self._started:
            self._restart(q_now, brakes, None)
        elif float(np.max(np.abs(self.plant.state.q - q_now))) > self.restart_tol:
            self._restart(q_now, brakes, f"called from {angles_deg(q_now)}, not from where the plant "
                                         f"is ({angles_deg(self.plant.state.q)}): restarted there at "
                                         "rest")
        wall = time.perf_counter()
        plant, runner = self.plant, self.runner
        t0 = plant.t
        seen = len(plant.events)
        last: dict[str, Any] = {"q": q_now}
        ref_row = np.full(self.arm.n, np.nan)

        def log(t: float) -> None:
            nonlocal seen
            for pe in plant.events[seen:]:
                if pe.kind is PlantEventKind.LIMIT:
                    self._event(StepEventKind.LIMIT, t, index, pe.joint, f"joint {pe.joint} "
                                f"reached its mechanical limiter at "
                                f"{math.degrees(pe.value):+.2f} deg")
                elif pe.kind is PlantEventKind.SATURATION:
                    self._event(StepEventKind.SATURATION, t, index, pe.joint,
                                f"joint {pe.joint}'s actuator saturated (asked {pe.value:+.3g} N m)")
            seen = len(plant.events)
            for g, ev in runner.take():
                if g is goal:
                    self._goal_event(ev, goal, index, step)

        def cycle(t: float, q: Array, qd: Array, slipped: Any) -> _Cycle:
            last["q"] = q
            if goal.state is GoalState.IDLE:
                runner.start(goal, t, q, qd)
            if goal.state is GoalState.REJECTED:
                log(t)
                return _Cycle(runner.ctx.zero_tau, runner.ctx.all_brakes, index, math.nan)
            cmd = runner.update(t, q, qd, slipped)
            log(t)
            return _Cycle(cmd.tau, cmd.brakes, index, cmd.rho_tau)

        def reference_row() -> Array:
            ref_row[:] = np.nan
            if isinstance(goal, FollowGoal) and not goal.terminal:
                ref = goal.hold_ref.sample(0.0) if goal.holding else None
                if ref is None and goal.state is GoalState.RUNNING:
                    ref = goal.reference.sample(plant.t)
                if ref is not None:
                    ref_row[list(goal.motion.controlled)] = ref.q
            return ref_row

        max_steps = int(math.ceil(max_time / self.config.dt)) + 3
        rec = _Recorder(max_steps + 1, self.arm.n, self.roles.n_p, self.arm.n)
        energy, _, failure = _loop(plant, self._encoder, cycle, lambda t: goal.terminal,
                                   max_steps + 1, rec, reference_row, None, 0.0)
        if failure is not None:
            runner.fault(Failure.PLANT, failure, plant.t, last["q"])
        elif not goal.terminal:
            runner.fault(Failure.TIMEOUT, f"no verdict within {max_time:g} s", plant.t, last["q"])
        log(plant.t)
        self.energy += energy
        tr = rec.trace()
        state = plant.state
        res = goal.result
        assert res is not None
        c = list(step.motion.controlled) if step is not None else []
        target_error = step.q_c_target - state.q[c] if step is not None else np.zeros(0)
        record = StepRecord(
            index=index, step=step,  # type: ignore[arg-type]
            t_start=self.t_offset + t0,
            t_motion_end=self.t_offset + t0 + (step.duration if step is not None else 0.0),
            t_end=self.t_offset + plant.t, settled=res.state is GoalState.SUCCEEDED,
            target_error=target_error, residual_qd=state.qd, energy=energy, result=res,
            trace=tr)
        self.records.append(record)
        self.wall_time += time.perf_counter() - wall
        return record

    def _event(self, kind: StepEventKind, t: float, index: int, joint: int | None,
               message: str) -> None:
        self.events.append(StepEvent(kind, self.t_offset + t, index, joint, message))

    def _goal_event(self, ev: GoalEvent, goal: Goal, index: int,
                    step: ExecutionStep | None) -> None:
        kind = _FROM_GOAL.get(ev.kind)
        message = ev.message
        if ev.kind is EventKind.FAILED:
            failure = goal.result.failure if goal.result is not None else None
            kind = StepEventKind.TIMEOUT if failure is Failure.NOT_AT_REST else \
                StepEventKind.REFUSED if failure is Failure.REFUSED else StepEventKind.ABORTED
        elif ev.kind is EventKind.START and step is not None:
            message = (f"{step.motion.describe()} to {angles_deg(step.q_c_target)} in "
                       f"{step.duration:.3f} s")
        if kind is not None:
            self._event(kind, ev.t, index, ev.joint, message)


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


__all__ = ["DEFAULT_PLAN_GAINS", "ClosedLoopRunner", "PlanRun", "PlanTimings",
           "StepEvent", "StepEventKind", "StepRecord", "simulate_plan"]
