"""From a plan to point-to-point steps a runner executes, and the check of what was executed.

Section 5.2/5.3: each P (or AP) segment is cut into steps of at most ``step``
(10 deg by default) of the controlled joints, each a fifth-order polynomial from
rest to rest at an average speed that keeps |S| below ``threshold`` (Figure 5.1),
so that the motion stays on the planned surface. A segments are one step each, at
``a_speed`` (their speed is limited only by the actuators' torque).

The runner contract (what the control engineer's closed-loop runner implements):
for each :class:`ExecutionStep`, starting from rest,

* brake (lock) every passive joint not in ``step.motion.unlocked``, release the
  unlocked ones;
* drive the controlled joints ``step.motion.controlled`` (0-based, in that order)
  from where they are to ``step.q_c_target`` (rad) on a fifth-order polynomial of
  ``step.duration`` s (zero velocity and acceleration at both ends), or along
  ``step.reference`` when it has one (a move's via points), with the strategy
  ``step.motion.strategy``;
* bring the arm to rest (lock the unlocked joints once they stop; stop the remaining
  active joints where they are), then report the sampled configurations (N, n) rad.

A runner that cannot complete a step (a motion refused, the plant stopped) raises
:class:`StepAborted` with the samples of what it did execute; :func:`execute` then stops
and returns an :class:`Execution` with ``completed`` False and the reason.

:func:`execute` runs a list of steps through such a runner; :func:`check_path` compares
the executed samples with the plan. :func:`ideal_runner` is the runner of a perfectly
tracked closed loop (the exact dynamics of :mod:`uarm_ros.planning.sensitivity`); the
closed loop on the simulated plant with the VSC is
:class:`uarm_ros.simulation.plan_execution.ClosedLoopRunner`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.trajectories import Trajectory
from uarm_ros.model import Arm, Motion, Strategy
from uarm_ros.planning.obstacles import Obstacles, configurations_collide, link_clearance
from uarm_ros.planning.planner import Plan
from uarm_ros.planning.sensitivity import (
    MotionSamples,
    _max_abs_s_ideal,
    fastest_speed,
    quintic,
    simulate_ideal_p_motion,
    simulate_ideal_reference,
)
from uarm_ros.planning.surfaces import GainStepper
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ExecutionStep:
    """One point-to-point motion from rest to rest (see the runner contract above)."""

    segment: int          # index into plan.segments
    motion: Motion
    q_c_target: Array     # (n_a,) rad, in motion.controlled order
    duration: float       # s
    start_q: Array        # planned configuration at the start (rad)
    end_q: Array          # planned configuration at the end, on the planned surface (rad)
    max_abs_s: float      # predicted max |S| of the ideal closed loop (N m); 0 for A steps
    # what the controlled joints follow when it is not the quintic (a move's via points or
    # profile: q_c from t = 0 at its start to its end, absolute, rad); None: the quintic
    reference: Trajectory | None = None

    @property
    def strategy(self) -> Strategy:
        return self.motion.strategy

    @property
    def average_speed(self) -> float:
        """Largest controlled-joint displacement over the duration (rad/s)."""
        disp = np.max(np.abs(self.q_c_target - self.start_q[list(self.motion.controlled)]))
        return float(disp / self.duration)


def execution_steps(plan: Plan, *, step: float = math.radians(10.0), threshold: float = 1e-3,
                    a_speed: float = math.radians(20.0), max_speed: float = math.radians(60.0),
                    min_duration: float = 0.2, close_at_goal: bool = True
                    ) -> tuple[ExecutionStep, ...]:
    """Cut ``plan`` into :class:`ExecutionStep` s (module docstring).

    P/AP steps go at the fastest average speed (<= ``max_speed``) for which the ideal
    closed loop keeps max |S| <= ``threshold`` N m from the step's planned start; A steps at
    ``a_speed``; every step lasts at least ``min_duration`` s. Speeds in rad/s.

    ``close_at_goal``: when the plan ends with a P or AP motion, a last A step (planned
    displacement zero, ``min_duration`` long) drives the active joints onto the goal. The
    passive joints are then locked at their set-points, but the active ones carry what the
    executed P motion drifted from its planned surface ((5.4) holds only as |S| -> 0, and
    friction adds to it): the closing A motion removes that, as Figure 5.6's last swing does.
    """
    for name, value in (("step", step), ("threshold", threshold), ("a_speed", a_speed),
                        ("max_speed", max_speed), ("min_duration", min_duration)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: {value}; must be > 0")
    arm = plan.arm
    assert arm.friction is not None
    out: list[ExecutionStep] = []
    for k, seg in enumerate(plan.segments):
        c = list(seg.motion.controlled)
        dqc = seg.to_q[c] - seg.from_q[c]
        if seg.strategy is Strategy.A:
            dur = max(min_duration, float(np.max(np.abs(dqc))) / a_speed)
            out.append(ExecutionStep(k, seg.motion, seg.to_q[c].copy(), dur, seg.from_q.copy(),
                                     seg.to_q.copy(), 0.0))
            continue
        n_sub = max(1, math.ceil(float(np.max(np.abs(dqc))) / step - 1e-9))
        fractions = np.linspace(0.0, 1.0, n_sub + 1)
        stepper = GainStepper(arm, seg.motion)
        pts = stepper.integrate(seg.from_q[None, :], dqc[None, :], fractions)[0]
        pts[-1] = seg.to_q
        starts, ends = pts[:-1], pts[1:]
        sub = ends[:, c] - starts[:, c]
        size = np.max(np.abs(sub), axis=1)
        direction = sub[0] / size[0]
        # max |S| of every sub-step at 1 rad/s (one batch), then the square law
        s_ref = _max_abs_s_ideal(arm, seg.motion, starts, size, np.ones(n_sub), direction, 200)
        for i in range(n_sub):
            if arm.friction.is_zero and s_ref[i] > 0:
                v = min(max_speed, math.sqrt(threshold / s_ref[i]))
            elif arm.friction.is_zero:
                v = max_speed
            else:
                v = min(max_speed, fastest_speed(arm, seg.motion, starts[i], float(size[i]),
                                                 threshold, direction=direction,
                                                 bounds=(1e-4, max_speed)))
            dur = max(min_duration, float(size[i]) / v)
            v_eff = float(size[i]) / dur
            s_pred = float(s_ref[i] * v_eff * v_eff) if arm.friction.is_zero else float("nan")
            out.append(ExecutionStep(k, seg.motion, ends[i, c].copy(), dur, starts[i].copy(),
                                     ends[i].copy(), s_pred))
    if close_at_goal and plan.segments and plan.segments[-1].strategy is not Strategy.A:
        last = plan.segments[-1]
        roles = last.motion.roles
        a = list(roles.active)
        end = last.to_q.copy()
        end[a] = plan.goal[a]
        out.append(ExecutionStep(len(plan.segments) - 1, roles.motion(controlled=roles.active),
                                 end[a].copy(), min_duration, last.to_q.copy(), end, 0.0))
    return tuple(out)


# ------------------------------------------------------------------ running steps
StepRunner = Callable[[ExecutionStep, Array], MotionSamples]
"""runner(step, q_now) -> samples of the executed step from the arm's configuration q_now."""


class StepAborted(RuntimeError):
    """A runner could not complete a step: ``reason`` says why, ``samples`` hold what it
    executed of the step (at least the configuration it started from)."""

    def __init__(self, reason: str, samples: MotionSamples) -> None:
        super().__init__(reason)
        self.reason = reason
        self.samples = samples


def ideal_runner(arm: Arm, samples_per_step: int = 200) -> StepRunner:
    """A runner with a perfect closed loop: A steps move the controlled joints exactly on the
    quintic (everything else braked); P/AP steps follow the exact dynamics of the ideal motion
    from the actual configuration. At the end the arm is brought to rest where it is (the
    remaining joints' residual velocity is dropped: brakes on, actives stopped)."""

    def run(step: ExecutionStep, q_now: Array) -> MotionSamples:
        c = list(step.motion.controlled)
        if step.reference is not None:
            return simulate_ideal_reference(arm, step.motion, q_now, step.reference,
                                            steps=samples_per_step)
        if step.strategy is Strategy.A:
            tau = np.linspace(0.0, 1.0, samples_per_step + 1)
            p, dp, _ = quintic(tau)
            d = step.q_c_target - q_now[c]
            q = np.repeat(q_now[None, :], len(tau), axis=0)
            qd = np.zeros_like(q)
            q[:, c] = q_now[c] + p[:, None] * d
            qd[:, c] = dp[:, None] * d / step.duration
            return MotionSamples(t=tau * step.duration, q=q, qd=qd)
        return simulate_ideal_p_motion(arm, step.motion, q_now, step.q_c_target, step.duration,
                                       steps=samples_per_step)

    return run


@dataclass(frozen=True, eq=False)
class Execution:
    """Samples of an executed step list: times (s, from 0), q (N, n) rad, the step of each
    sample, and each step's end velocity before the arm was stopped (rad/s).

    ``completed`` is False when a step was aborted (:class:`StepAborted`): ``error`` says
    why; the samples then end with what the runner executed of that step, and
    ``residual_qd`` has a row for it too."""

    t: Array
    q: Array
    step_index: NDArray[np.intp]
    residual_qd: Array
    completed: bool = True
    error: str | None = None

    @property
    def steps_run(self) -> int:
        """How many steps the runner was given (the last one aborted if not ``completed``)."""
        return len(self.residual_qd)

    def segment_of(self, steps: Sequence[ExecutionStep]) -> NDArray[np.intp]:
        """(N,) the plan segment of each sample (for :func:`check_path`'s ``segment_of``)."""
        seg = np.array([s.segment for s in steps], dtype=np.intp)
        if len(seg) == 0:
            return np.zeros(len(self.t), dtype=np.intp)
        return seg[self.step_index]


def execute(steps: Sequence[ExecutionStep], runner: StepRunner, q_start: ArrayLike) -> Execution:
    """Run ``steps`` one after the other through ``runner`` from ``q_start`` (rad); stop at
    the first :class:`StepAborted`."""
    q_now = np.asarray(q_start, dtype=float).copy()
    ts, qs, idx, resid = [], [], [], []
    t0 = 0.0
    error: str | None = None
    for k, st in enumerate(steps):
        try:
            samples = runner(st, q_now)
        except StepAborted as exc:
            samples, error = exc.samples, exc.reason
        q = np.asarray(samples.q, dtype=float)
        ts.append(t0 + np.asarray(samples.t, dtype=float))
        qs.append(q)
        idx.append(np.full(len(q), k, dtype=np.intp))
        resid.append(np.asarray(samples.qd, dtype=float)[-1])
        t0 = float(ts[-1][-1])
        q_now = q[-1].copy()
        if error is not None:
            break
    n = len(q_now)
    if not qs:
        return Execution(np.zeros(1), q_now[None, :], np.zeros(1, dtype=np.intp), np.zeros((0, n)))
    return Execution(np.concatenate(ts), np.vstack(qs), np.concatenate(idx), np.vstack(resid),
                     completed=error is None, error=error)


# ------------------------------------------------------------------ checking
@dataclass(frozen=True, eq=False)
class DeviationReport:
    """How far executed samples stray from the planned surfaces, and whether they collide.

    ``deviation`` (N,) rad: each sample's Euclidean joint-space distance to the planned path
    (the polyline through the plan's surface samples; with ``segment_of``, through its own
    segment's samples). ``colliding`` / ``outside_limits``: sample indices. ``goal_error``
    rad: last sample to the plan's goal (Euclidean); ``final_error`` (n,) rad: goal - last
    sample, per joint. ``clearance`` (N,) m: each sample's distance from the links' capsules
    to the nearest obstacle (:func:`~uarm_ros.planning.obstacles.link_clearance`; <= 0
    where it collides, inf without obstacles). ``tolerance`` rad (None: not checked): the
    samples farther than it from the plan are ``deviating``.
    """

    deviation: Array
    colliding: NDArray[np.intp]
    outside_limits: NDArray[np.intp]
    goal_error: float
    final_error: Array = field(default_factory=lambda: np.zeros(0))
    clearance: Array = field(default_factory=lambda: np.zeros(0))
    tolerance: float | None = None

    @property
    def max_deviation(self) -> float:
        return float(np.max(self.deviation)) if self.deviation.size else 0.0

    @property
    def worst_sample(self) -> int:
        return int(np.argmax(self.deviation)) if self.deviation.size else 0

    @property
    def min_clearance(self) -> float:
        """m; inf without obstacles."""
        return float(np.min(self.clearance)) if self.clearance.size else math.inf

    @property
    def deviating(self) -> NDArray[np.intp]:
        """Sample indices farther than ``tolerance`` from the plan (none when unchecked)."""
        if self.tolerance is None:
            return np.zeros(0, dtype=np.intp)
        return np.flatnonzero(self.deviation > self.tolerance)

    @property
    def deviates(self) -> bool:
        """Some sample is farther than ``tolerance`` from the plan."""
        return len(self.deviating) > 0

    @property
    def collision_free(self) -> bool:
        return len(self.colliding) == 0 and len(self.outside_limits) == 0

    @property
    def ok(self) -> bool:
        """Collision-free, inside the limits and (when checked) within the tolerance."""
        return self.collision_free and not self.deviates

    def describe(self) -> str:
        text = (f"max deviation from the planned surfaces {float(rad_to_deg(self.max_deviation)):.3f} "
                f"deg (sample {self.worst_sample}), goal error "
                f"{float(rad_to_deg(self.goal_error)):.3f} deg")
        if self.clearance.size and math.isfinite(self.min_clearance):
            text += f", min clearance {self.min_clearance * 1e3:.1f} mm"
        text += "; "
        if self.deviates:
            assert self.tolerance is not None
            text += (f"DEVIATES: {len(self.deviating)} samples farther than "
                     f"{float(rad_to_deg(self.tolerance)):g} deg from the plan; ")
        if self.collision_free:
            return text + "no sample collides or leaves the joint limits"
        return text + (f"{len(self.colliding)} samples collide, {len(self.outside_limits)} leave "
                       "the joint limits")


def _distance_to_polyline(points: Array, poly: Array, chunk: int = 2048) -> Array:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    den = np.where(den > 0, den, 1.0)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        t = np.einsum("kij,ij->ki", p[:, None, :] - a[None], ab) / den
        t = np.clip(t, 0.0, 1.0)
        near = a[None] + t[..., None] * ab[None]
        out[s:s + chunk] = np.min(np.linalg.norm(p[:, None, :] - near, axis=2), axis=1)
    return out


def _deviation(Q: Array, path: Array) -> Array:
    if len(path) < 2:
        return np.asarray(np.linalg.norm(Q - path[0], axis=1))
    return _distance_to_polyline(Q, path)


def check_path(plan: Plan, executed_q: ArrayLike, *, segment_of: ArrayLike | None = None,
               tolerance: float | None = None,
               obstacles: Obstacles | None = None) -> DeviationReport:
    """Compare executed configurations (N, n) rad with the plan: deviation from its surfaces,
    collisions with its obstacles, clearance, joint limits, end error (:class:`DeviationReport`).

    ``segment_of`` (N,): the plan segment each sample was executed for (e.g.
    :meth:`Execution.segment_of`); each sample is then measured against its own segment's
    surface instead of the whole path. ``tolerance`` (rad): flag the samples beyond it.
    ``obstacles``: check collisions and clearance against these instead of
    ``plan.obstacles`` (e.g. the file's, when the plan was made with a ``margin``)."""
    Q = np.atleast_2d(np.asarray(executed_q, dtype=float))
    if Q.ndim != 2 or Q.shape[1] != plan.arm.n:
        raise ValueError(f"executed_q: expected (N, {plan.arm.n}) configurations, got {Q.shape}")
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance: {tolerance} rad; must be a finite number >= 0")
    if segment_of is None or not plan.segments:
        dev = _deviation(Q, plan.path)
    else:
        seg = np.asarray(segment_of)
        if seg.shape != (len(Q),) or not np.issubdtype(seg.dtype, np.integer):
            raise ValueError(f"segment_of: expected {len(Q)} integer segment indices, one per "
                             f"sample, got shape {seg.shape} of {seg.dtype}")
        if len(seg) and (seg.min() < 0 or seg.max() >= len(plan.segments)):
            raise ValueError(f"segment_of: indices {int(seg.min())}..{int(seg.max())}; the plan "
                             f"has segments 0..{len(plan.segments) - 1}")
        dev = np.empty(len(Q))
        for k in np.unique(seg):
            sel = seg == k
            dev[sel] = _deviation(Q[sel], plan.segments[int(k)].path)
    lim = plan.arm.joint_limits()
    outside = np.flatnonzero(np.any((Q < lim[:, 0] - 1e-9) | (Q > lim[:, 1] + 1e-9), axis=1))
    obs = plan.obstacles if obstacles is None else obstacles
    colliding = np.flatnonzero(configurations_collide(plan.arm, obs, Q))
    return DeviationReport(deviation=dev, colliding=colliding, outside_limits=outside,
                           goal_error=float(np.linalg.norm(Q[-1] - plan.goal)),
                           final_error=plan.goal - Q[-1],
                           clearance=link_clearance(plan.arm, obs, Q),
                           tolerance=tolerance)
