"""The follow goal: a controlled motion tracking a reference, then lock, hold, rest.

A :class:`FollowGoal` runs one joint motion (A, P or AP; its unlocked passive joints are its
controlled passive ones, every other brake engaged). Cycle by cycle (t0 its first cycle):

1. *move*: the controlled joints follow the reference (a :class:`ReferenceSource`: a
   trajectory of its own, such as a plan step's quintic, or one another module publishes);
   while the reference gives nothing they are held where they were at t0.
2. *lock* (once the reference has ended; it then holds its targets): each unlocked passive
   joint is locked at the first cycle its measured error is within ``criterion.lock_tol``
   (and its speed within ``lock_velocity``); ``criterion.lock_timeout`` s (a plan step,
   ``step=True``) or ``criterion.move_lock_timeout`` s (any other goal: a ``move``) after
   the reference ended it is locked where it is (a LOCK_TIMEOUT event: while a passive joint
   stays unlocked the active joints keep moving to drive it; the criterion's docstring says
   why the two differ).
   After each lock the rest motion of :func:`~uarm_ros.control.goals.rest_motion` controls
   the joints still unlocked.
3. *hold and rest*: with every passive joint locked, the active joints are held by the A
   motion at their targets (those the goal controlled; the others where they were). The
   goal is judged from then on (:class:`~uarm_ros.control.goals.Settle`): it succeeds once
   every target is within ``criterion.band`` and every joint has been slower than
   ``criterion.velocity`` for ``criterion.hold`` s; a braked joint locked outside its band
   settles it outside as soon as the arm rests; ``criterion.rest_timeout`` s after the hold
   began it settles outside (a target still outside) or fails, not at rest (within its band
   but still moving).

It fails when its reference source reports a failure (the trajectory it follows refused,
replaced or lost: the arm is held) or a motion is refused (safe state).

Targets: given (in ``motion.controlled`` order), else where the reference ends. Reach times:
a passive joint's at its lock, a held joint's when the rest began (from t0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from uarm_ros.control.errors import ControlError
from uarm_ros.control.goals.base import REFUSALS, Array, Goal, GoalCommand, GoalContext
from uarm_ros.control.goals.criterion import RestCriterion, Settle
from uarm_ros.control.goals.criterion import hunting_note as _hunting
from uarm_ros.control.goals.events import (
    EventKind,
    Failure,
    GoalEvent,
    GoalRejected,
    GoalState,
    angles_deg,
)
from uarm_ros.control.goals.rest_motion import rest_motion
from uarm_ros.control.trajectories import QuinticTrajectory, Reference, SetPoint, Trajectory
from uarm_ros.model import Motion


class ReferenceSource(Protocol):
    """Where a follow goal's reference comes from (its controlled joints, in order)."""

    def begin(self, t: float, q_c: Array) -> None:
        """The goal starts at ``t`` with its controlled joints at ``q_c``."""

    def sample(self, t: float) -> Reference | None:
        """The reference at ``t``; None: nothing to follow yet (hold where they were)."""

    def finished_at(self) -> float | None:
        """When the reference ended (it holds its last value from then on); None: not yet."""

    def failure(self, t: float) -> str | None:
        """A reason the goal cannot go on (the reference was refused or lost), or None."""

    def describe(self) -> str: ...


class StepLike(Protocol):
    """A point-to-point step (:class:`~uarm_ros.planning.ExecutionStep`): a motion, the
    target of its controlled joints, the duration of its quintic, its planned end."""

    @property
    def motion(self) -> Motion: ...
    @property
    def q_c_target(self) -> Array: ...
    @property
    def duration(self) -> float: ...
    @property
    def end_q(self) -> Array: ...


class TrajectoryReference:
    """A trajectory of the goal's own; ``quintic`` target: a fifth-order polynomial from
    where the joints are at the start to ``target`` in ``duration`` s (a plan step)."""

    def __init__(self, trajectory: Trajectory | None = None, *,
                 target: ArrayLike | None = None, duration: float = 0.0) -> None:
        if trajectory is None and target is None:
            raise ValueError("a trajectory or a quintic target is needed")
        if trajectory is None and not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration: {duration!r} s; must be a finite number > 0")
        self.trajectory = trajectory
        self.target = None if target is None else np.asarray(target, dtype=float)
        self.duration = float(duration)

    def begin(self, t: float, q_c: Array) -> None:
        if self.target is not None:
            self.trajectory = QuinticTrajectory(q_c, self.target, t, t + self.duration)

    def sample(self, t: float) -> Reference | None:
        assert self.trajectory is not None
        return self.trajectory.sample(t)

    def finished_at(self) -> float | None:
        assert self.trajectory is not None
        return self.trajectory.t_end

    def failure(self, t: float) -> str | None:
        return None

    def describe(self) -> str:
        if self.target is not None:
            return f"a quintic to {angles_deg(self.target)} in {self.duration:.3f} s"
        return "its trajectory"


class FollowGoal(Goal):
    """Follow ``reference`` with ``motion``, then lock, hold and rest (module docstring)."""

    kind = "follow"
    follows_gains = True

    def __init__(self, motion: Motion, reference: ReferenceSource, *,
                 targets: Sequence[float] | None = None, step: bool = False,
                 id: int | None = None) -> None:
        super().__init__(id=id)
        self.is_step = bool(step)            # a plan step: the criterion's lock_timeout
        if targets is not None and len(targets) != len(motion.controlled):
            raise ValueError(f"target: {len(targets)} values for the controlled joints "
                             f"{motion.controlled_joints}")
        self.motion = motion
        self.reference = reference
        self._targets = None if targets is None else [float(v) for v in targets]
        self.targets_: dict[int, float] = {}
        self.pending = list(motion.unlocked)
        self.timed_out: set[int] = set()     # passive joints braked by the lock timeout
        self.holding = False
        self.settle: Settle | None = None
        self.hold_ref = SetPoint(np.zeros(len(motion.controlled)))
        self.brakes = np.zeros(0, dtype=bool)

    @classmethod
    def step(cls, step: StepLike, id: int | None = None) -> FollowGoal:
        """A plan step: its motion along a quintic to its target in its duration."""
        return cls(step.motion, TrajectoryReference(target=step.q_c_target,
                                                    duration=step.duration),
                   targets=list(step.q_c_target), step=True, id=id)

    def lock_timeout(self, criterion: RestCriterion) -> float:
        """How long after the reference ended a passive joint is locked where it is (s)."""
        return criterion.lock_timeout if self.is_step else criterion.move_lock_timeout

    def initialise(self, ctx: GoalContext, t: float, q: Array, qd: Array) -> None:
        super().initialise(ctx, t, q, qd)
        c = list(self.motion.controlled)
        try:
            ctx.install(self.motion, q)
        except REFUSALS as exc:
            raise GoalRejected(f"{self.motion.describe()} refused at {angles_deg(q)}: "
                               f"{exc}") from None
        if self._targets is not None:
            self.targets_ = dict(zip(c, self._targets, strict=True))
        self.hold_ref = SetPoint(q[c])
        self.brakes = ctx.brakes_for(self.motion)
        self.reference.begin(t, q[c])

    def describe(self) -> str:
        return f"{self.motion.describe()} follows {self.reference.describe()}"

    def targets(self) -> dict[int, float]:
        return dict(self.targets_)

    def hold_motion(self) -> Motion | None:
        return self.motion if self.holding else None

    # ------------------------------------------------------------ the cycle
    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        ctx = self.ctx
        assert ctx is not None
        events: list[GoalEvent] = []
        if self.state is GoalState.RUNNING:
            why = self.reference.failure(t)
            if why is not None:
                events.append(self.terminate(GoalState.FAILED, Failure.TRAJECTORY, why, t, q))
            else:
                fin = self.reference.finished_at()
                if fin is not None and t >= fin - 1e-12:
                    self._lock_hold_rest(t, q, qd, fin, events)
            if self.state is GoalState.FAILED and self.result is not None and \
                    self.result.failure is Failure.REFUSED:
                return GoalCommand(ctx.zero_tau, ctx.all_brakes, math.nan, None, self.phase,
                                   tuple(events))
        ref = None if self.holding else self.reference.sample(t)
        if ref is None:
            ref = self.hold_ref.sample(t)
        try:
            out = ctx.compute(t, q, qd, ref)
        except ControlError as exc:
            assert ctx.ctl is not None
            events.append(self.terminate(GoalState.FAILED, Failure.REFUSED,
                                         f"{ctx.ctl.motion.describe()} refused: {exc}", t, q))
            return GoalCommand(ctx.zero_tau, ctx.all_brakes, math.nan, None, self.phase,
                               tuple(events))
        assert ctx.ctl is not None
        return GoalCommand(out.tau, self.brakes, out.rho_tau, ctx.ctl.motion, self.phase,
                           tuple(events))

    def _lock_hold_rest(self, t: float, q: Array, qd: Array, fin: float,
                        events: list[GoalEvent]) -> None:
        ctx = self.ctx
        assert ctx is not None
        crit = ctx.criterion
        if not self.targets_:                  # none given: where the reference ended
            ref = self.reference.sample(t)
            c = list(self.motion.controlled)
            self.targets_ = dict(zip(c, (ref.q if ref is not None else q[c]).tolist(),
                                     strict=True))
        tg = self.targets_
        if self.pending:
            timeout = self.lock_timeout(crit)
            late = t >= fin + timeout - 1e-12
            newly = [j for j in self.pending if late or crit.locks(tg[j] - q[j], qd[j])]
            if not newly:
                return
            for j in newly:
                self.pending.remove(j)
                e = tg[j] - float(q[j])
                self.reach_times[j + 1] = t - self.t_start
                if crit.locks(e, qd[j]):
                    events.append(GoalEvent(EventKind.LOCK, t, self.phase, j + 1, e,
                                            f"joint {j + 1} locked: error "
                                            f"{math.degrees(e):+.4f} deg"))
                else:
                    self.timed_out.add(j)
                    events.append(GoalEvent(
                        EventKind.LOCK_TIMEOUT, t, self.phase, j + 1, e,
                        f"joint {j + 1} locked where it is {timeout:g} s after its "
                        f"reference ended: error {math.degrees(e):+.4f} deg, speed "
                        f"{math.degrees(qd[j]):+.3f} deg/s (tolerance "
                        f"{math.degrees(crit.lock_tol):.4f} deg)"))
            self._rest(t, q, events)
        elif not self.holding:
            self._rest(t, q, events)
        else:
            self._judge(t, q, qd, events)

    def _rest(self, t: float, q: Array, events: list[GoalEvent]) -> None:
        """The rest motion after a lock (or at the reference's end): the joints still
        unlocked with enough active joints, or the A motion holding the targets."""
        ctx = self.ctx
        assert ctx is not None and ctx.ctl is not None
        motion = rest_motion(self.motion, self.pending)
        if motion != ctx.ctl.motion:
            try:
                ctx.install(motion, q)
            except REFUSALS as exc:
                events.append(self.terminate(GoalState.FAILED, Failure.REFUSED,
                                             f"{motion.describe()} refused at {angles_deg(q)}: "
                                             f"{exc}", t, q))
                return
        self.motion = motion
        self.hold_ref = SetPoint(np.array([self.targets_.get(j, float(q[j]))
                                           for j in motion.controlled]))
        self.brakes = ctx.brakes_for(motion)
        self.holding = True
        if not self.pending:
            self.settle = Settle(ctx.criterion, t, strict=False)

    def _judge(self, t: float, q: Array, qd: Array, events: list[GoalEvent]) -> None:
        ctx = self.ctx
        assert ctx is not None and self.settle is not None
        joints = sorted(self.targets_)
        errors = [self.targets_[j] - float(q[j]) for j in joints]
        fixed = [i for i, j in enumerate(joints) if j not in self.motion.controlled]
        verdict = self.settle.update(t, errors, q, qd, fixed)
        if verdict is None:
            return
        state, failure = verdict
        crit = ctx.criterion
        if state is GoalState.SUCCEEDED:
            since = self.settle.rest_since
            for j in self.motion.controlled:
                if j in self.targets_:
                    self.reach_times.setdefault(j + 1, (since if since is not None else t)
                                                - self.t_start)
            message = f"at rest at its targets{_hunting(self.settle, qd)}"
        elif state is GoalState.SETTLED_OUTSIDE:
            band = math.degrees(crit.band)
            parts = [f"joint {joints[i] + 1} {math.degrees(abs(errors[i])) - band:.4f} deg "
                     f"outside (error {math.degrees(errors[i]):+.4f} deg)"
                     for i in self.settle.outside]
            message = f"settled outside its band of +-{band:.4f} deg: " + ", ".join(parts)
            late = sorted(joints[i] + 1 for i in self.settle.outside if joints[i] in self.timed_out)
            if late:
                message += (f"; joint(s) {late} braked by the lock timeout "
                            f"({self.lock_timeout(crit):g} s after the reference ended): a "
                            f"longer one (the controller's "
                            f"{'lock_timeout_s' if self.is_step else 'move_lock_timeout_s'}) "
                            "gives the controller time to bring a joint in against dry "
                            "friction")
        else:
            speed = math.degrees(float(np.max(np.abs(qd))))
            message = (f"within its band but not at rest {crit.rest_timeout:g} s after the hold "
                       f"began: largest speed {speed:.3f} deg/s (at rest below "
                       f"{math.degrees(crit.velocity):.3f} deg/s)")
        events.append(self.terminate(state, failure, message, t, q))
