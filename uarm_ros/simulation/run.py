"""The simulation loop: plant, sensor, controller, one cycle per step (Appendix B's simulator
on the MuJoCo plant of :mod:`uarm_ros.plant`).

Every cycle k at t_k = k dt: read the sensor (the true state, or the encoder counts through
:class:`~uarm_ros.sensing.Encoder`), call the cycle object (the goal runner of
:mod:`uarm_ros.control.goals` with a :class:`~uarm_ros.control.goals.PtpGoal`, or the
Cartesian controller), add its torque to the energy (4.45), step the plant one dt with that
torque and the brake flags (a zero-order hold). The plant always runs the nominal arm; the
controller gets ``arm.scaled(du)`` (B.1).

- :func:`simulate_ptp`: a whole PTP motion, the goal the controller node runs on the graph;
  it ends with the goal's verdict: judged ``criterion.settle`` (0.3 s, Appendix B) after
  every joint has reached its set-point (succeeded, or settled outside its band), or failed
  (a refused motion, the power cut, a slip with ``on_slip="fail"``, not every joint reached
  by ``max_time``).
- :func:`simulate_cartesian`: the Cartesian mode (section 4.7, Example 4.5): the active tip
  coordinates follow a trajectory for ``duration`` seconds, the passive joints not unlocked
  held by their brakes.

Energy (4.45): W = sum_k sum_i |tau_i(k dt)| over the cycles of the run and the active joints
(the text has one, joint 1), with the torque the plant applied (after saturation and power
cut; on the ideal plant the commanded one). It is a sum, not an integral: it scales with 1/dt
(docs/errata.md#eq-4-45: Tables 4.15-4.16 are consistent with dt = 1 ms).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.analysis.controllability import require_controllable
from uarm_ros.control.brake_limit import BrakeLimit
from uarm_ros.control.cartesian import CartesianController, CartesianMotion
from uarm_ros.control.errors import ControlError
from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals import (
    EventKind,
    Failure,
    FinalErrors,
    GoalContext,
    GoalEvent,
    GoalRunner,
    GoalState,
    PtpGoal,
    RestCriterion,
    wrap_angles,
)
from uarm_ros.control.joint_control import Precheck
from uarm_ros.control.laws import ControlLaw, PIDController, TorqueStage
from uarm_ros.control.optimal_sequence import ControlSequence
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION
from uarm_ros.control.trajectories import Trajectory
from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant import Plant, PlantConfig, PlantError, PlantEvent
from uarm_ros.plant.mjcf import power_cut_joints
from uarm_ros.sensing import Encoder, EncoderConfig

Array = NDArray[np.float64]
Progress = Callable[[float, float], None]
"""``progress(t_sim, t_max)``, called about every 100 ms of simulated time."""



class SimulationError(RuntimeError):
    """A simulation cannot be set up as asked; the message says what is wrong."""


@dataclass(frozen=True)
class Trace:
    """What happened, one row per control cycle (``t`` (N,), s).

    ``q``, ``qd`` (N, n): the true state at the start of the cycle; ``q_meas``, ``qd_meas``:
    what the controller read (equal to the truth with ``sensor="true"``); ``tau_cmd`` (N, n):
    the controller's torques (zeros at passive joints); ``tau`` (N, n): what the plant applied
    during the step that follows; ``brakes`` (N, n_p) in ``roles.passive`` order;
    ``phase`` (N,) the 0-based phase; ``rho_tau`` (N,) the coupling index of the motion;
    ``ref`` (N, n): the reference of every controlled joint (nan where not controlled), or of
    the Cartesian coordinates ((N, n_a), m) in the Cartesian mode."""

    t: Array
    q: Array
    qd: Array
    q_meas: Array
    qd_meas: Array
    tau_cmd: Array
    tau: Array
    brakes: NDArray[np.bool_]
    phase: NDArray[np.int64]
    rho_tau: Array
    ref: Array


@dataclass(frozen=True)
class PhaseInfo:
    """A phase of the run: its motion's strategy, controlled and locked joints (1-based)."""

    index: int
    strategy: str
    controlled: tuple[int, ...]
    locked: tuple[int, ...]
    t_start: float
    controller: str = "vsc"      # the control object: "vsc" or "pid" (uarm_msgs_py.mode)


@dataclass(frozen=True)
class SimulationResult:
    """A PTP run. Joint keys are 1-based; angles in rad (``*_deg`` helpers for the edge).

    ``status``: the goal's verdict (:class:`~uarm_ros.control.goals.GoalState`: succeeded,
    settled_outside, failed, rejected), ``failure`` why it failed, ``message`` the verdict's
    text, ``error`` the same when it did not succeed; ``done``: succeeded; ``reached``: every
    joint reached its set-point at some time. ``reach_time``: joint -> s (absent: not
    reached; definition in :mod:`uarm_ros.control.goals.sequential`). Final errors q^d - q
    (rad, signed; the wrapped angle for the ``wrap`` joints): ``steady_state_error`` of the
    true final state, ``measured_error`` as the controller read it, ``error_counts`` as the
    plant's encoders read it (counts). ``q_final``: the true final angles; ``energy``: (4.45)
    at ``dt``; ``slipped``: passive joints whose brake slipped (measured or flagged)."""

    arm: Arm
    roles: JointRoles
    q0: Array
    q_goal: Array
    sequence: ControlSequence | None
    reach_time: dict[int, float]
    steady_state_error: dict[int, float]
    measured_error: dict[int, float]
    error_counts: dict[int, float]
    energy: float
    q_final: Array
    status: GoalState
    failure: Failure | None
    message: str
    t_end: float
    dt: float
    du: tuple[float, float, float, float]
    plant: str
    sensor: str
    slipped: tuple[int, ...]
    events: tuple[GoalEvent, ...]
    plant_events: tuple[PlantEvent, ...]
    phases: tuple[PhaseInfo, ...]
    trace: Trace | None
    wall_time: float
    criterion: RestCriterion
    stalls: tuple[str, ...] = ()     # controlled joints found still at the end, if not done

    @property
    def done(self) -> bool:
        """Every joint within its band and at rest when judged (the goal succeeded)."""
        return self.status is GoalState.SUCCEEDED

    @property
    def reached(self) -> bool:
        return len(self.reach_time) == self.arm.n

    @property
    def error(self) -> str | None:
        return None if self.done else self.message

    @property
    def lock_tol(self) -> float:
        return self.criterion.lock_tol

    @property
    def sequence_joints(self) -> list[int]:
        """The sequence as 1-based joints in control order (the ``--sequence`` syntax)."""
        return [] if self.sequence is None else [j for g in self.sequence.joints for j in g]

    def to_json_dict(self) -> dict[str, Any]:
        """The CLI's ``--json`` object (degrees and 1-based joints)."""
        n = self.arm.n

        def deg(errors: dict[int, float]) -> dict[str, float]:
            return {str(j): round(math.degrees(e), 6) for j, e in sorted(errors.items())}

        return {
            "sequence": self.sequence_joints,
            "reach_time_s": {str(j): (round(self.reach_time[j], 6) if j in self.reach_time
                                      else None) for j in range(1, n + 1)},
            "steady_state_error_deg": deg(self.steady_state_error),
            "measured_error_deg": deg(self.measured_error),
            "error_counts": {str(j): c for j, c in sorted(self.error_counts.items())},
            "energy": round(self.energy, 6),
            "final_deg": [round(v, 6) for v in np.degrees(self.q_final).tolist()],
            "done": self.done,
            "reached": self.reached,
            "status": self.status.value,
            "failure": None if self.failure is None else self.failure.value,
            "message": self.message,
            "error": self.error,
            "t_end_s": round(self.t_end, 6),
            "dt_s": self.dt,
            "du": list(self.du),
            "plant": self.plant,
            "sensor": self.sensor,
            "lock_tol_deg": math.degrees(self.criterion.lock_tol),
            "band_deg": math.degrees(self.criterion.band),
            "slips": list(self.slipped),
            "stalls": list(self.stalls),
            "events": [str(e) for e in self.events],
            "plant_events": [str(e) for e in self.plant_events],
            "wall_time_s": round(self.wall_time, 4),
        }


@dataclass(frozen=True)
class CartesianResult:
    """A Cartesian run: ``x``, ``x_d`` (N, n_a) m, measured and desired active coordinates
    (the true tip, from the nominal kinematics), ``error`` = x_d - x; ``trace`` as for PTP."""

    arm: Arm
    roles: JointRoles
    motion: CartesianMotion
    t: Array
    x: Array
    x_d: Array
    error: Array
    energy: float
    q_final: Array
    completed: bool
    error_message: str | None
    du: tuple[float, float, float, float]
    plant: str
    sensor: str
    plant_events: tuple[PlantEvent, ...]
    trace: Trace
    wall_time: float

    def max_error(self, after: float = 0.0) -> float:
        """max |x_d - x| (m) over the cycles at t >= ``after``."""
        sel = self.t >= after
        return float(np.max(np.abs(self.error[sel]))) if np.any(sel) else math.nan


# ------------------------------------------------------------------ set-up helpers
def _du(du: float | Sequence[float]) -> tuple[float, float, float, float]:
    d = np.broadcast_to(np.asarray(du, dtype=float), (4,))
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise SimulationError(f"du: {np.asarray(du).tolist()}; one factor or four (m, l, lc, I)"
                              ", each finite and > 0 (B.1)")
    a, b, c, e = (float(v) for v in d)
    return a, b, c, e


def plant_config(plant: str | PlantConfig, dt: float) -> PlantConfig:
    """The plant preset ("ideal", "uarm") or config at step ``dt``. MuJoCo needs constraint
    time constants >= 2 dt: those below are raised to 2 dt (and only those)."""
    if not (math.isfinite(dt) and dt > 0):
        raise SimulationError(f"dt: {dt!r} s; must be a finite number > 0")
    cfg = PlantConfig.preset(plant) if isinstance(plant, str) else plant
    changes: dict[str, Any] = {"dt": float(dt)}
    for name in ("stop_solref", "friction_solref"):
        ref = getattr(cfg, name)
        if ref[0] < 2 * dt:
            changes[name] = (2 * dt, ref[1])
    return cfg.replace(**changes)


def criterion_for(config: PlantConfig, sensor: str) -> RestCriterion:
    """The rest criterion's defaults for a plant and what the controller reads
    (:meth:`~uarm_ros.control.goals.RestCriterion.for_sensor`: the tables' 0.02 deg on the
    frictionless plant read exactly, the encoder's counts otherwise)."""
    return RestCriterion.for_sensor(
        "encoder" if sensor == "encoder" else "true", counts_per_rev=config.counts_per_rev,
        dry_friction=config.motor_coulomb > 0 or config.bearing_friction > 0)


def plant_brake_torque(plant: str | PlantConfig) -> float | None:
    """The torque an engaged brake of the plant holds (N m; FB-22: 5.65), or None when its
    brakes hold anything (the "ideal" plant's "q_l frozen"): what the guard keeps a
    predicted hold below (:data:`~uarm_ros.control.guard.BRAKE_SHARE` of it), and what the
    controller's :class:`~uarm_ros.control.brake_limit.BrakeLimit` keeps every cycle's below
    (:data:`~uarm_ros.control.brake_limit.HOLD_SHARE` of it)."""
    cfg = PlantConfig.preset(plant) if isinstance(plant, str) else plant
    return None if cfg.name == "ideal" or not math.isfinite(cfg.brake_torque) else \
        cfg.brake_torque


def brake_limit_for(plant: str | PlantConfig, on: bool = True) -> BrakeLimit | None:
    """The controller's brake limit on a plant (None where its brakes hold anything, or
    ``on`` is False: a run that shows what the brakes do unprotected)."""
    torque = plant_brake_torque(plant)
    return BrakeLimit(torque) if on and torque is not None else None


def goal_context(estimate: Arm, roles: JointRoles, gains: GainSet, criterion: RestCriterion,
                 *, precheck: Precheck | None = require_controllable,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 limiter: TorqueStage | None = None,
                 brake_limit: BrakeLimit | None = None) -> GoalContext:
    """The goals' context of a simulated run: ``limiter`` (a chain of the library) or the
    gains file's torque limiter, by default the controllability precheck of Theorems 4.2/4.3;
    ``brake_limit``: the controller's brake limit (:func:`brake_limit_for` the plant)."""
    return GoalContext(estimate, roles, gains, criterion=criterion,
                       limiter=limiter if limiter is not None else gains.limiter(roles.n_a),
                       precheck=precheck, max_condition=max_condition,
                       brake_limit=brake_limit)


def power_range(arm: Arm, roles: JointRoles, config: PlantConfig) -> Array | None:
    """(n_a, 2) rad: where the plant cuts the motors' power (infinite for joints it does not
    cut; None when it cuts none)."""
    cut = power_cut_joints(arm, roles, config)
    if not cut:
        return None
    lim = arm.joint_limits(default=(-math.inf, math.inf))
    out = np.full((roles.n_a, 2), [-math.inf, math.inf])
    for i, j in enumerate(roles.active):
        if j in cut:
            out[i] = lim[j]
    return out


def _sensor(kind: str, n: int, cfg: PlantConfig, encoder: EncoderConfig | None) -> Encoder | None:
    if kind == "true":
        return None
    if kind == "encoder":
        ec = encoder if encoder is not None else EncoderConfig(counts_per_rev=cfg.counts_per_rev)
        if ec.counts_per_rev != cfg.counts_per_rev:
            raise SimulationError(f"encoder counts_per_rev {ec.counts_per_rev} differs from the "
                                  f"plant's {cfg.counts_per_rev}")
        return Encoder(n, ec)
    raise SimulationError(f"sensor: {kind!r}; allowed: 'true' (the plant's state) or 'encoder' "
                          "(4096-count encoders with the velocity filter)")


class _Cycle(NamedTuple):
    tau: Array
    brakes: Any
    phase: int
    rho_tau: float


class _Recorder:
    """Preallocated rows of the trace (cheap per cycle)."""

    def __init__(self, steps: int, n: int, n_p: int, n_ref: int) -> None:
        self.k = 0
        self.t = np.empty(steps)
        self.q = np.empty((steps, n))
        self.qd = np.empty((steps, n))
        self.qm = np.empty((steps, n))
        self.qdm = np.empty((steps, n))
        self.tau_cmd = np.empty((steps, n))
        self.tau = np.zeros((steps, n))
        self.brakes = np.zeros((steps, n_p), dtype=bool)
        self.phase = np.zeros(steps, dtype=np.int64)
        self.rho = np.empty(steps)
        self.ref = np.full((steps, n_ref), np.nan)

    def trace(self) -> Trace:
        k = self.k
        return Trace(self.t[:k].copy(), self.q[:k].copy(), self.qd[:k].copy(), self.qm[:k].copy(),
                     self.qdm[:k].copy(), self.tau_cmd[:k].copy(), self.tau[:k].copy(),
                     self.brakes[:k].copy(), self.phase[:k].copy(), self.rho[:k].copy(),
                     self.ref[:k].copy())


def _loop(plant: Plant, encoder: Encoder | None, cycle: Callable[..., _Cycle],
          finished: Callable[[float], bool], max_steps: int, rec: _Recorder | None,
          ref_of: Callable[[], Array | None] | None, progress: Progress | None,
          t_max: float) -> tuple[float, int, str | None]:
    """Run cycles until ``finished(t)`` or ``max_steps``; returns (energy, last cycle index,
    the plant's failure message or None)."""
    active = np.asarray(plant.roles.active, dtype=np.intp)
    state = plant.state
    energy = 0.0
    next_report = 0.0
    k = 0
    for k in range(max_steps):
        t = state.t
        if encoder is None:
            q, qd = state.q, state.qd
        else:
            q, qd = encoder.update(plant.counts(), t)
        out = cycle(t, q, qd, state.slipped)
        if rec is not None:
            i = rec.k
            rec.t[i] = t
            rec.q[i] = state.q
            rec.qd[i] = state.qd
            rec.qm[i] = q
            rec.qdm[i] = qd
            rec.tau_cmd[i] = out.tau
            rec.brakes[i] = out.brakes
            rec.phase[i] = out.phase
            rec.rho[i] = out.rho_tau
            if ref_of is not None:
                r = ref_of()
                if r is not None:
                    rec.ref[i] = r
            rec.k = i + 1
        if finished(t) or k == max_steps - 1:
            break
        try:
            state = plant.step(out.tau[active], out.brakes)
        except PlantError as exc:
            return energy, k, f"the plant stopped at t = {t:.4f} s: {exc}"
        applied = state.tau
        for v in applied.tolist():
            energy += abs(v)
        if rec is not None:
            rec.tau[rec.k - 1, active] = applied
        if progress is not None and t >= next_report:
            next_report = t + 0.1
            progress(t, t_max)
    return energy, k, None


# ------------------------------------------------------------------ PTP
def simulate_ptp(arm: Arm, roles: JointRoles | str, q0: ArrayLike, q_goal: ArrayLike,
                 gains: GainSet, *, sequence: str | Sequence[int] | ControlSequence = "auto",
                 du: float | Sequence[float] = 1.0,
                 estimate: Arm | None = None,
                 plant: str | PlantConfig = "ideal",
                 sensor: Literal["true", "encoder"] = "true",
                 encoder: EncoderConfig | None = None,
                 criterion: RestCriterion | None = None,
                 dt: float = 1e-3, settle: float | None = None, max_time: float = 60.0,
                 on_slip: Literal["report", "fail"] = "report",
                 ap_active: Sequence[int] | None = None, wrap: Sequence[int] = (),
                 stop_on_power_cut: bool = True, limiter: TorqueStage | None = None,
                 brake_limit: bool = True,
                 record: bool = True, progress: Progress | None = None) -> SimulationResult:
    """Simulate the PTP motion q0 -> q_goal (rad) of ``arm`` (nominal, run by the plant) with
    the goal of :mod:`uarm_ros.control.goals` on the estimate ``arm.scaled(du)`` (or
    ``estimate``, a model given as is). See the module docstring for the loop and the end.

    ``criterion``: the rest criterion (default :func:`criterion_for` the plant and sensor);
    ``settle`` (s) replaces its settle window. ``max_time``: the goal's timeout. ``on_slip``,
    ``ap_active``, ``wrap``: the goal's and the runner's. An active joint measured outside
    the plant's power range (the "uarm" plant cuts joint 1's motor outside +-120 deg) fails
    the run unless ``stop_on_power_cut`` is False. ``limiter``: what follows the law (a
    :class:`~uarm_ros.control.library.Chain`; default the gains file's torque limiter).
    ``brake_limit``: the controller keeps what it asks of the engaged brakes within their
    torque (:func:`brake_limit_for` the plant; False: unprotected, to show a slip).
    ``record``: keep the :class:`Trace` (for plots and bags)."""
    if isinstance(roles, str):
        roles = JointRoles.parse(roles, n=arm.n)
    d = _du(du)
    if not (math.isfinite(max_time) and max_time > 0):
        raise SimulationError(f"max_time: {max_time!r} s; must be a finite number > 0")
    if settle is not None and not (math.isfinite(settle) and settle >= 0):
        raise SimulationError(f"settle: {settle!r} s; must be a finite number >= 0")
    cfg = plant_config(plant, dt)
    crit = criterion if criterion is not None else criterion_for(cfg, sensor)
    if settle is not None:
        crit = crit.replace(settle=float(settle))
    q0_ = np.asarray(q0, dtype=float)
    est = estimate if estimate is not None else (arm if d == (1.0, 1.0, 1.0, 1.0) else arm.scaled(d))
    goal = PtpGoal(q_goal, sequence=sequence, timeout=max_time, wrap=wrap, ap_active=ap_active)
    runner = GoalRunner(goal_context(est, roles, gains, crit, limiter=limiter,
                                     brake_limit=brake_limit_for(cfg, brake_limit)),
                        power_range=power_range(arm, roles, cfg) if stop_on_power_cut else None,
                        on_slip=on_slip)
    sim = Plant(arm, roles, cfg)
    brakes0 = np.ones(roles.n_p, dtype=bool)     # the goal engages every brake at the start
    sim.reset(q0_, 0.0, brakes0 if roles.n_p else None)
    sensor_obj = _sensor(sensor, arm.n, cfg, encoder)
    max_steps = int(math.ceil(max_time / cfg.dt - 1e-9))
    rec = _Recorder(max_steps + 1, arm.n, roles.n_p, arm.n) if record else None
    phases: list[PhaseInfo] = []
    events: list[GoalEvent] = []
    last: dict[str, Any] = {"motion": None, "q": q0_}
    q_goal_ = goal.q_goal

    def cycle(t: float, q: Array, qd: Array, slipped: Any) -> _Cycle:
        last["q"] = q
        if goal.state is GoalState.IDLE:
            runner.start(goal, t, q, qd)
        cmd = runner.update(t, q, qd, slipped if roles.n_p else None)
        events.extend(ev for _, ev in runner.take())
        if cmd.motion is not None and cmd.motion is not last["motion"] and not goal.terminal:
            last["motion"] = m = cmd.motion
            law = runner.ctx.ctl.law if runner.ctx.ctl is not None else None
            phases.append(PhaseInfo(cmd.phase, m.strategy.value, tuple(m.controlled_joints),
                                    tuple(m.locked_joints), t,
                                    "pid" if isinstance(law, PIDController) else "vsc"))
        return _Cycle(cmd.tau, cmd.brakes, cmd.phase, cmd.rho_tau)

    ref_row = np.full(arm.n, np.nan)

    def ref_of() -> Array:
        ref_row[:] = np.nan
        m = last["motion"]
        if m is not None:
            c = list(m.controlled)
            ref_row[c] = q_goal_[c]
        return ref_row

    wall = time.perf_counter()
    energy, _, plant_failure = _loop(sim, sensor_obj, cycle, lambda t: goal.terminal,
                                     max_steps + 1, rec, ref_of, progress, max_time)
    wall = time.perf_counter() - wall
    if plant_failure is not None:
        runner.fault(Failure.PLANT, plant_failure, sim.t, last["q"])
    elif not goal.terminal:
        runner.fault(Failure.TIMEOUT, f"the run reached --max-time {max_time:g} s before the goal "
                     "was judged (still in its settle window)", sim.t, last["q"])
    events.extend(ev for _, ev in runner.take())
    res = goal.result
    assert res is not None
    q_final = sim.state.q
    seen = wrap_angles(q_final, goal.wrap) if goal.wrap else q_final
    count = 2.0 * math.pi / cfg.counts_per_rev
    q_enc = np.asarray(sim.counts(), dtype=float) * count
    q_meas = np.asarray(last["q"], dtype=float)
    if goal.wrap:
        q_meas = wrap_angles(q_meas, goal.wrap)
        q_enc = wrap_angles(q_enc, goal.wrap)
    fe = FinalErrors.of(goal.targets(), q_meas, seen, cfg.counts_per_rev, q_enc)
    assert fe.true is not None and fe.counts is not None
    message = res.message if res.state is GoalState.REJECTED else \
        f"{res.message}; final errors {fe.describe()}"
    return SimulationResult(
        arm=arm, roles=roles, q0=q0_.copy(), q_goal=np.array(q_goal_),
        sequence=goal.runner.sequence if goal.runner is not None else None,
        reach_time=dict(sorted(res.reach_times.items())),
        steady_state_error=fe.true, measured_error=fe.measured, error_counts=fe.counts,
        energy=energy, q_final=q_final, status=res.state, failure=res.failure,
        message=message, t_end=sim.t, dt=cfg.dt, du=d, plant=cfg.name, sensor=sensor,
        slipped=tuple(sorted({ev.joint for ev in events
                              if ev.kind is EventKind.SLIP and ev.joint is not None})),
        events=tuple(events), plant_events=tuple(sim.events), phases=tuple(phases),
        trace=rec.trace() if rec is not None else None, wall_time=wall, criterion=crit,
        stalls=() if res.state is GoalState.SUCCEEDED else tuple(runner.ctx.stalls.describe(
            2.0 * math.pi / cfg.counts_per_rev if sensor == "encoder" else 0.0)))


# ------------------------------------------------------------------ Cartesian
@dataclass
class _CartesianCycle:
    ctl: CartesianController
    trajectory: Trajectory
    brakes: Any
    kinematics: Arm
    coords: NDArray[np.intp]
    error: str | None = None
    last_ref: Array = field(default_factory=lambda: np.zeros(0))

    def __call__(self, t: float, q: Array, qd: Array, slipped: Any) -> _Cycle:
        ref = self.trajectory.sample(t)
        self.last_ref = ref.q
        out = self.ctl.compute(t, q, qd, ref)
        return _Cycle(out.tau, self.brakes, 0, math.nan)


def simulate_cartesian(arm: Arm, roles: JointRoles | str, q0: ArrayLike, trajectory: Trajectory,
                       law: ControlLaw, *, coordinates: str | Sequence[int] = "x",
                       unlocked: Sequence[int] | None = None,
                       du: float | Sequence[float] = 1.0,
                       kinematics: Literal["nominal", "estimate"] = "nominal",
                       plant: str | PlantConfig = "ideal",
                       sensor: Literal["true", "encoder"] = "true",
                       encoder: EncoderConfig | None = None,
                       dt: float = 1e-3, duration: float = 3.0,
                       progress: Progress | None = None,
                       brake_limit: bool = True) -> CartesianResult:
    """Cartesian control (4.46)-(4.48) of the tip's active coordinates along ``trajectory`` for
    ``duration`` s through the same loop as :func:`simulate_ptp`. The controller's dynamics are
    ``arm.scaled(du)``; its kinematics (x, J, Jdot) are the nominal arm's (a calibrated arm:
    ``kinematics="nominal"``) or the estimate's (``"estimate"``: du's lengths then also
    mis-measure x). A refusal (singularity, lost controllability) ends the run early:
    ``completed`` False and ``error_message`` says why. ``brake_limit``: as in
    :func:`simulate_ptp`."""
    if isinstance(roles, str):
        roles = JointRoles.parse(roles, n=arm.n)
    d = _du(du)
    if not (math.isfinite(duration) and duration > 0):
        raise SimulationError(f"duration: {duration!r} s; must be a finite number > 0")
    if kinematics not in ("nominal", "estimate"):
        raise SimulationError(f"kinematics: {kinematics!r}; allowed: 'nominal' or 'estimate'")
    cfg = plant_config(plant, dt)
    motion = CartesianMotion.make(roles, coordinates, unlocked)
    if trajectory.dim != len(motion.coordinates):
        raise SimulationError(f"trajectory has {trajectory.dim} coordinates; the motion controls "
                              f"{motion.coordinate_names}")
    est = arm if d == (1.0, 1.0, 1.0, 1.0) else arm.scaled(d)
    ctl = CartesianController(est, motion, law, kinematics=arm if kinematics == "nominal" else None,
                              brake_limit=brake_limit_for(cfg, brake_limit))
    q0_ = np.asarray(q0, dtype=float)
    brakes = np.array([j not in motion.unlocked for j in roles.passive], dtype=bool)
    brakes.flags.writeable = False
    sim = Plant(arm, roles, cfg)
    sim.reset(q0_, 0.0, brakes if roles.n_p else None)
    sensor_obj = _sensor(sensor, arm.n, cfg, encoder)
    steps = int(round(duration / cfg.dt))
    n_ref = len(motion.coordinates)
    rec = _Recorder(steps + 1, arm.n, roles.n_p, n_ref)
    cyc = _CartesianCycle(ctl, trajectory, brakes, arm, np.asarray(motion.coordinates))
    failure: list[str] = []

    def cycle(t: float, q: Array, qd: Array, slipped: Any) -> _Cycle:
        try:
            return cyc(t, q, qd, slipped)
        except ControlError as exc:
            failure.append(f"t = {t:.4f} s: {exc}")
            return _Cycle(np.zeros(arm.n), np.ones(roles.n_p, dtype=bool), 0, math.nan)

    wall = time.perf_counter()
    energy, _, plant_failure = _loop(sim, sensor_obj, cycle, lambda t: bool(failure), steps + 1,
                                     rec, lambda: cyc.last_ref, progress, duration)
    if plant_failure is not None:
        failure.append(plant_failure)
    wall = time.perf_counter() - wall
    tr = rec.trace()
    if failure:        # drop the row of the refused cycle (no torque was computed for it)
        tr = Trace(*(getattr(tr, f)[:-1] for f in Trace.__dataclass_fields__))
    tips = np.array([arm.tip(q) for q in tr.q]) if len(tr.t) else np.zeros((0, 2))
    x = tips[:, list(motion.coordinates)] if len(tips) else np.zeros((0, n_ref))
    return CartesianResult(arm=arm, roles=roles, motion=motion, t=tr.t, x=x, x_d=tr.ref,
                           error=tr.ref - x, energy=energy, q_final=sim.state.q,
                           completed=not failure, error_message=failure[0] if failure else None,
                           du=d, plant=cfg.name, sensor=sensor, plant_events=tuple(sim.events),
                           trace=tr, wall_time=wall)
