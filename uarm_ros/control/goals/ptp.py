"""The point-to-point goal: the sequential runner of :mod:`uarm_ros.control.goals.sequential`
plus its settle window, its verdict and its timeout (sections 4.1, 4.6; Appendix B).

From a control sequence (``PtpGoal(q_goal, sequence=...)``) the goal runs the runner's
phases; from a list of steps (:meth:`PtpGoal.from_steps`: each a motion and a quintic to
its target, as chapter 5's plans are executed) it runs one follow goal per step, each to
rest. Either way, cycle by cycle:

1. *initialise* (at its first cycle, from the measured state): the targets within the
   arm's joint limits, the sequence planned (the optimal one of section 4.6 for "auto"),
   the optional ``check`` (a pre-start guard: it may raise GoalRejected), the first motion
   checked and installed. Any refusal rejects the goal before anything moves.
2. *running*: the phases (or steps); it fails when a motion is refused mid-run (safe state),
   or when not every joint has reached its set-point ``timeout`` s after the start (a stall:
   dry friction can hold a joint a count or two away; the arm is then held where it is).
3. *settle window*: from the cycle at which every joint reached, the runner goes on
   holding for ``criterion.settle`` s (Appendix B's 0.3 s); then the goal is judged on the
   measured state (:class:`~uarm_ros.control.goals.Settle`, strict): **succeeded** when
   every joint is within its band (``criterion.band``) and the arm at rest; **settled
   outside** when a joint is outside its band then (it reached, then left it); while within
   but still moving it waits for rest, up to ``criterion.rest_timeout`` (then **failed**,
   not at rest).

Reach times are from the goal's start; the message of the verdict names every joint outside
its band with its reach time and how far outside it ended.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from uarm_ros.control.errors import GainsError, SequenceError
from uarm_ros.control.goals.base import REFUSALS, Array, Goal, GoalCommand, GoalContext
from uarm_ros.control.goals.criterion import Settle
from uarm_ros.control.goals.criterion import hunting_note as _hunting
from uarm_ros.control.goals.events import (
    Failure,
    GoalEvent,
    GoalRejected,
    GoalResult,
    GoalState,
    angles_deg,
    errors_deg,
)
from uarm_ros.control.goals.follow import FollowGoal, StepLike
from uarm_ros.control.goals.sequential import (
    PointToPoint,
    Profile,
    PTPStatus,
    wrap_angles,
)
from uarm_ros.control.optimal_sequence import ControlSequence
from uarm_ros.model import Motion

Check = Callable[[PointToPoint, Array], None]
"""``check(runner, q0)``: a guard run before anything moves; raise GoalRejected to refuse."""


class PtpGoal(Goal):
    """Drive every joint to ``q_goal`` (n,) rad (module docstring). ``sequence``: "auto",
    1-based joints such as "2,3,1" or a ControlSequence; ``timeout`` (s): fail when not every
    joint reached by then; ``wrap``, ``ap_active``, ``profile``: the runner's; ``check``: a
    pre-start guard."""

    kind = "ptp"

    def __init__(self, q_goal: ArrayLike, *,
                 sequence: str | Sequence[int] | ControlSequence = "auto",
                 timeout: float = math.inf, wrap: Sequence[int] = (),
                 ap_active: Sequence[int] | None = None, profile: Profile | None = None,
                 check: Check | None = None, id: int | None = None) -> None:
        super().__init__(id=id)
        goal = np.array(q_goal, dtype=float)
        if goal.ndim != 1 or not np.all(np.isfinite(goal)):
            raise ValueError(f"q_goal: {np.asarray(q_goal).tolist()}; expected finite joint "
                             "angles in rad")
        if not timeout > 0:
            raise ValueError(f"timeout: {timeout!r} s; must be > 0 (inf for none)")
        self.q_goal = goal
        self.sequence_spec = sequence
        self.timeout = float(timeout)
        self.wrap = tuple(wrap)
        self.ap_active = ap_active
        self.profile = profile
        self.check = check
        self.runner: PointToPoint | None = None
        self.settle: Settle | None = None
        self._pending: tuple[GoalEvent, ...] = ()
        self._wrap_idx = np.asarray(self.wrap, dtype=np.intp)

    @classmethod
    def from_steps(cls, steps: Sequence[StepLike], *, timeout: float = math.inf,
                   id: int | None = None) -> StepsGoal:
        """The goal that executes ``steps`` one after the other, each a follow goal to rest
        (module docstring); it ends where the last step ends."""
        return StepsGoal(steps, timeout=timeout, id=id)

    # ------------------------------------------------------------ lifecycle
    def initialise(self, ctx: GoalContext, t: float, q: Array, qd: Array) -> None:
        super().initialise(ctx, t, q, qd)
        n = ctx.arm.n
        if self.q_goal.shape != (n,):
            raise GoalRejected(f"target: {self.q_goal.size} angles for the {n}-joint arm")
        lim = ctx.arm.joint_limits(default=(-math.inf, math.inf))
        for j in range(n):
            if not lim[j, 0] - 1e-9 <= self.q_goal[j] <= lim[j, 1] + 1e-9:
                raise GoalRejected(
                    f"joint {j + 1} target {math.degrees(self.q_goal[j]):.3f} deg is outside "
                    f"its limits [{math.degrees(lim[j, 0]):.1f}, {math.degrees(lim[j, 1]):.1f}] "
                    "deg")
        try:
            runner = PointToPoint(ctx.arm, ctx.roles, self.q_goal, ctx.gains,
                                  sequence=self.sequence_spec, q0=self._seen(q),
                                  criterion=ctx.criterion, limiter=ctx.limiter,
                                  ap_active=self.ap_active, max_condition=ctx.max_condition,
                                  precheck=ctx.precheck, wrap=self.wrap, profile=self.profile,
                                  controller=ctx.ctl, brake_limit=ctx.brake_limit)
        except (SequenceError, GainsError, ValueError) as exc:
            raise GoalRejected(str(exc)) from None
        if self.check is not None:
            self.check(runner, q)
        events = runner.start(t, q)
        if runner.failed:
            raise GoalRejected(runner.error or "refused")
        ctx.ctl = runner.ctl
        self.runner = runner
        self._pending = events

    def _seen(self, q: Array) -> Array:
        return wrap_angles(q, self._wrap_idx) if self.wrap else q

    def describe(self) -> str:
        assert self.runner is not None and self.runner.sequence is not None
        order = [j for g in self.runner.sequence.joints for j in g]
        return f"ptp to {angles_deg(self.q_goal)}, sequence {order}"

    def progress(self, event: GoalEvent) -> str:
        return f"t={event.t - self.t_start:.3f} s phase {event.phase + 1}: {event.message}"

    def targets(self) -> dict[int, float]:
        return {j: float(v) for j, v in enumerate(self.q_goal)}

    def hold_motion(self) -> Motion | None:
        return self.ctx.roles.motion(controlled=self.ctx.roles.active) if self.ctx else None

    def on_terminate(self, t: float, q: Array) -> None:
        if self.runner is not None and self.runner.status is not PTPStatus.FAILED:
            self.runner.abort(t, self.result.message if self.result else "stopped")

    # ------------------------------------------------------------ the cycle
    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        r = self.runner
        assert r is not None and self.ctx is not None
        cmd = r.update(t, q, qd)
        events = cmd.events
        if self._pending:
            events, self._pending = (*self._pending, *events), ()
        if events:
            for j, tr in r.reach_times.items():
                self.reach_times.setdefault(j + 1, tr - self.t_start)
        self.phase = cmd.phase
        if self.state is GoalState.RUNNING:
            verdict = self._judge(t, q, qd, r)
            if verdict is not None:
                events = (*events, verdict)
        return GoalCommand(cmd.tau, cmd.brakes, cmd.rho_tau, cmd.motion, cmd.phase, events)

    def _judge(self, t: float, q: Array, qd: Array, r: PointToPoint) -> GoalEvent | None:
        if r.failed:
            return self.terminate(GoalState.FAILED, Failure.REFUSED, r.error or "refused", t, q)
        crit = r.criterion
        if r.done:
            if self.settle is None:
                self.settle = Settle(crit, t + crit.settle, strict=crit.strict)
            qs = self._seen(q)
            errors = (self.q_goal - qs).tolist()
            assert self.ctx is not None           # braked once done: they cannot come back
            verdict = self.settle.update(t, errors, qs, qd, fixed=self.ctx.roles.passive)
            if verdict is None:
                return None
            state, failure = verdict
            return self.terminate(state, failure, self._message(state, errors, qd, r, t), t, q)
        if t - self.t_start >= self.timeout - 1e-12:
            errs = {j + 1: float(self.q_goal[j] - v) for j, v in enumerate(self._seen(q))
                    if j not in r.reach_times}
            return self.terminate(
                GoalState.FAILED, Failure.TIMEOUT,
                f"not every joint reached its set-point within {self.timeout:g} s: joints "
                f"{sorted(errs)} short by {errors_deg(errs)} (tolerance "
                f"{math.degrees(crit.lock_tol):.4f} deg): stalled (dry friction against the last "
                "counts?)", t, q)
        return None

    def _came_back(self, t: float) -> str:
        """What a success adds when a joint was outside its band at the end of the settle
        window and the controller brought it back (a non-strict criterion)."""
        s = self.settle
        if s is None or not s.came_back or s.first_judged is None:
            return ""
        joints = ", ".join(str(i + 1) for i in s.came_back)
        return (f"; joint(s) {joints} outside the band at the end of the settle window, back "
                f"in it {t - s.first_judged:.3f} s later")

    def _message(self, state: GoalState, errors: list[float], qd: Array,
                 r: PointToPoint, t: float) -> str:
        crit = r.criterion
        times = ", ".join(f"{j}: {v:.3f}" for j, v in sorted(self.reach_times.items()))
        if state is GoalState.SUCCEEDED:
            return f"every joint reached its set-point and is at rest{_hunting(self.settle, qd)}" \
                   f": times to set-point {{{times}}} s{self._came_back(t)}"
        if state is GoalState.SETTLED_OUTSIDE:
            assert self.settle is not None
            band = math.degrees(crit.band)
            parts = []
            for j in self.settle.outside:
                e = math.degrees(errors[j])
                parts.append(f"joint {j + 1} reached at {self.reach_times.get(j + 1, math.nan):.3f}"
                             f" s (error {math.degrees(r.reach_errors.get(j, math.nan)):+.4f} "
                             f"deg), then left its band by {abs(e) - band:.4f} deg (error "
                             f"{e:+.4f} deg, band +-{band:.4f} deg)")
            when = f"at the end of the {crit.settle:g} s settle window" if self.settle.strict \
                else f"{crit.rest_timeout:g} s after the {crit.settle:g} s settle window"
            return f"settled outside its band {when}: " + "; ".join(parts)
        speed = math.degrees(float(np.max(np.abs(qd))))
        return (f"every joint reached its set-point and is within its band, but not at rest "
                f"{crit.rest_timeout:g} s after the settle window: largest speed "
                f"{speed:.3f} deg/s (at rest below {math.degrees(crit.velocity):.3f} deg/s)")


class StepsGoal(Goal):
    """A point-to-point goal made of steps (:meth:`PtpGoal.from_steps`): one follow goal per
    step, the next from where the last came to rest. It fails as soon as a step fails (but a
    step that came to rest outside its band, or hunting within it, is reported and the
    next one goes on, as a plan's execution does); its verdict is the last step's; its
    targets are the last step's planned end configuration."""

    kind = "ptp"
    follows_gains = False

    def __init__(self, steps: Sequence[StepLike], *, timeout: float = math.inf,
                 id: int | None = None) -> None:
        super().__init__(id=id)
        if not steps:
            raise ValueError("steps: none given; a goal made of steps needs at least one")
        self.steps = tuple(steps)
        self.timeout = float(timeout)
        self.index = 0
        self.current: FollowGoal | None = None
        self.step_results: list[GoalResult] = []

    def initialise(self, ctx: GoalContext, t: float, q: Array, qd: Array) -> None:
        super().initialise(ctx, t, q, qd)
        self._start_step(0, t, q, qd)

    def _start_step(self, i: int, t: float, q: Array, qd: Array) -> None:
        assert self.ctx is not None
        self.index = self.phase = i
        step = self.steps[i]
        goal = FollowGoal.step(step)
        try:
            goal.initialise(self.ctx, t, q, qd)
        except REFUSALS as exc:
            raise GoalRejected(f"step {i + 1}/{len(self.steps)}: {exc}") from None
        self.current = goal

    def describe(self) -> str:
        return f"{len(self.steps)} step(s) to {angles_deg(self.steps[-1].end_q)}"

    def targets(self) -> dict[int, float]:
        return {j: float(v) for j, v in enumerate(self.steps[-1].end_q)}

    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        cur = self.current
        assert cur is not None and self.ctx is not None
        cmd = cur.update(t, q, qd)
        events = [dataclasses.replace(e, phase=self.index) for e in cmd.events]
        if self.state is not GoalState.RUNNING:
            return cmd._replace(phase=self.index, events=tuple(events))
        if cur.terminal:
            res = cur.result
            assert res is not None
            self.step_results.append(res)
            ok = res.state is GoalState.SUCCEEDED or res.state is GoalState.SETTLED_OUTSIDE \
                or res.failure is Failure.NOT_AT_REST
            if not ok:
                events.append(self.terminate(GoalState.FAILED, res.failure,
                                             f"step {self.index + 1}/{len(self.steps)}: "
                                             f"{res.message}", t, q))
            elif self.index + 1 < len(self.steps):
                try:
                    self._start_step(self.index + 1, t, q, qd)
                except GoalRejected as exc:
                    events.append(self.terminate(GoalState.FAILED, Failure.REFUSED, str(exc),
                                                 t, q))
            else:
                events.append(self.terminate(res.state, res.failure, res.message, t, q))
        elif t - self.t_start >= self.timeout - 1e-12:
            events.append(self.terminate(GoalState.FAILED, Failure.TIMEOUT,
                                         f"not at the end of its {len(self.steps)} step(s) "
                                         f"within {self.timeout:g} s (step {self.index + 1})",
                                         t, q))
        return cmd._replace(phase=self.index, events=tuple(events))

