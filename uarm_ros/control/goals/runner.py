"""The goal runner: the one supervision every driver calls once per control cycle (the
simulation loop, plan execution, the controller node), ros2_control's manager in small.

It holds the current goal (a hold when there is none), starts and replaces goals, and every
cycle (:meth:`GoalRunner.update`):

1. *staleness*: measurements older than ``stale_after`` s fail the running goal (STALE)
   and command the safe state until fresh ones arrive; the first fresh cycle holds the arm
   where it is (a new goal can then start; none can while stale);
   *lateness*: a cycle on fresh measurements more than ``max_gap`` s after the previous
   one (the driver itself was stalled: a frozen process, a host that stopped it; meanwhile
   the actuator's watchdog has braked the arm and a supervisor may have given the goal up)
   fails the running goal (LATE) and holds the arm where it is: a goal never resumes after
   its controller stood still (stale measurements say more, and fail it as STALE);
2. *power range*: an active joint measured outside ``power_range`` (the UARM's hardware cuts
   its motor there, section 4.8.1) fails the goal (POWER_CUT) and commands the safe state;
3. *slips*: the one :class:`~uarm_ros.control.goals.slips.SlipMonitor`, driven by the brake
   commands, reports a braked joint that moves (``on_slip="fail"``: the goal fails, SLIP);
4. the goal's ``update``; a goal that ended is followed by a hold: at its targets after it
   succeeded or settled outside (the arm goes on holding), where the arm is after a failure
   it can be held from (stall, timeout, slip, not at rest, cancel: every passive joint
   braked, the active joints held, not coasting), or the safe state (zero torque, every
   brake engaged) after an uncontrollable one (power cut, stale sensor, refused motion).

A goal refused by its ``initialise`` is REJECTED and replaces nothing: the running goal
goes on and no torque of the refused one is ever applied. What happened is in
:attr:`GoalRunner.log` (goal, event) for the driver to publish (:meth:`GoalRunner.take`).
"""

from __future__ import annotations

import math
from typing import Literal, TypeGuard

import numpy as np
from numpy.typing import ArrayLike

from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals.base import REFUSALS, Array, Goal, GoalCommand, GoalContext
from uarm_ros.control.goals.events import (
    EventKind,
    Failure,
    GoalEvent,
    GoalRejected,
    GoalState,
)
from uarm_ros.control.goals.hold import RestGoal, SafeGoal
from uarm_ros.model import Motion

Report = tuple[Goal | None, GoalEvent]


def _running(goal: Goal | None) -> TypeGuard[Goal]:
    """A goal of the user's running now (not the runner's own hold or safe state)."""
    return goal is not None and goal.state is GoalState.RUNNING and \
        not isinstance(goal, RestGoal | SafeGoal)


class GoalRunner:
    """Runs goals on ``ctx`` (module docstring). ``power_range``: (n_a, 2) rad per active joint
    (roles.active order) or None; ``on_slip``: "report" or "fail"; ``stale_after`` (s):
    the oldest measurement the arm is controlled on (inf: no limit); ``max_gap`` (s): the
    longest time between two cycles a goal survives (inf: no limit)."""

    def __init__(self, ctx: GoalContext, *, power_range: ArrayLike | None = None,
                 on_slip: Literal["report", "fail"] = "report",
                 stale_after: float = math.inf, max_gap: float = math.inf) -> None:
        if on_slip not in ("report", "fail"):
            raise ValueError(f"on_slip: {on_slip!r}; allowed: 'report' or 'fail'")
        if not stale_after > 0:
            raise ValueError(f"stale_after: {stale_after!r} s; must be > 0 (inf for no limit)")
        if not max_gap > 0:
            raise ValueError(f"max_gap: {max_gap!r} s; must be > 0 (inf for no limit)")
        self.ctx = ctx
        self.on_slip = on_slip
        self.stale_after = float(stale_after)
        self.max_gap = float(max_gap)
        self._t_last: float | None = None   # the previous cycle's time
        self.stale_hint = ""                # said after a stale state's reason (which source)
        self._active = np.asarray(ctx.roles.active, dtype=np.intp)
        self.power_range: Array | None = None
        if power_range is not None:
            pr = np.asarray(power_range, dtype=float)
            if pr.shape != (ctx.roles.n_a, 2):
                raise ValueError(f"power_range: shape {pr.shape}; expected ({ctx.roles.n_a}, 2), "
                                 "one [low, high] per active joint")
            self.power_range = pr
        self.goal: Goal | None = None
        self.stale = False
        self.log: list[Report] = []

    # ------------------------------------------------------------ what drivers call
    def take(self) -> list[Report]:
        """The (goal, event) reports since the last call (goal None: the runner's own)."""
        out, self.log = self.log, []
        return out

    def start(self, goal: Goal, t: float, q: Array, qd: Array) -> bool:
        """Start ``goal`` now (this cycle computes it). False when it was rejected (its
        REJECTED event says why); the running goal then goes on."""
        if self.stale:
            return self._reject(goal, t, q, "the joint state is stale: the arm is held on its "
                                "brakes until fresh measurements arrive")
        try:
            goal.initialise(self.ctx, t, q, qd)
        except GoalRejected as exc:
            return self._reject(goal, t, q, str(exc))
        except REFUSALS as exc:
            return self._reject(goal, t, q, f"refused: {exc}")
        old = self.goal
        if _running(old):
            self._report(old, old.terminate(GoalState.FAILED, Failure.REPLACED,
                                            f"replaced by goal {goal.id}", t, q))
        self._install(goal)
        self._report(goal, GoalEvent(EventKind.START, t, 0, None, math.nan, goal.describe()))
        return True

    def _reject(self, goal: Goal, t: float, q: Array, why: str) -> bool:
        goal.ctx = self.ctx
        if math.isnan(goal.t_start):
            goal.t_start = t
        goal.state = GoalState.IDLE
        goal.result = None
        self._report(goal, goal.terminate(GoalState.REJECTED, Failure.REFUSED, why, t, q))
        return False

    def cancel(self, goal_id: int, reason: str, t: float, q: Array) -> bool:
        """Stop the running goal ``goal_id`` (it fails, CANCELLED) and hold where the arm is;
        False when it is not the running one."""
        g = self.goal
        if not _running(g) or g.id != goal_id:
            return False
        self.fault(Failure.CANCELLED, reason, t, q, qd=None)
        return True

    def hold(self, reason: str, t: float, q: Array) -> None:
        """``abort()``: the running goal fails (CANCELLED); every brake engaged, zero torque."""
        self.fault(Failure.CANCELLED, reason, t, q, qd=None, safe=True)

    def rest(self, motion: Motion, reason: str, t: float, q: Array, qd: Array) -> None:
        """Hold with ``motion`` (its brakes; a mode request): replaces the running goal (it
        fails with ``reason``). Raises GoalRejected when the motion is refused at ``q``."""
        hold = RestGoal(motion)
        hold.initialise(self.ctx, t, q, qd)
        g = self.goal
        if _running(g):
            self._report(g, g.terminate(GoalState.FAILED, Failure.REPLACED, reason, t, q))
        self._install(hold)

    def change_gains(self, gains: GainSet, q: Array) -> None:
        """New gains from the next motion on, and at once for a running follow or hold goal's
        motion (the control object switched at run time). Raises one of the REFUSALS,
        keeping the old gains, when the running motion cannot take them."""
        ctx = self.ctx
        old = ctx.gains
        ctx.gains = gains
        g = self.goal
        if g is not None and g.follows_gains and ctx.ctl is not None:
            try:
                ctx.install(ctx.ctl.motion, q)
            except REFUSALS:
                ctx.gains = old
                raise

    def fault(self, failure: Failure, message: str, t: float, q: Array,
              qd: Array | None = None, *, safe: bool | None = None,
              kind: EventKind = EventKind.ABORTED) -> None:
        """The running goal fails with ``failure`` (a fault of the driver: the plant stopped,
        a power cut, a cancel); then the safe state (``failure.safe``, or ``safe``) or a hold
        where the arm is. With no goal of the user's running, the runner reports an event of
        ``kind`` itself (unless it is in the safe state already)."""
        g = self.goal
        if _running(g):
            self._report(g, g.terminate(GoalState.FAILED, failure, message, t, q))
        elif not isinstance(g, SafeGoal):
            self._report(None, GoalEvent(kind, t, 0, None, math.nan, message))
        go_safe = failure.safe if safe is None else safe
        if go_safe:
            self._safe(t, q)
        else:
            self._rest_here(t, q, np.zeros_like(q) if qd is None else qd)

    # ------------------------------------------------------------ the cycle
    def update(self, t: float, q: Array, qd: Array, slipped: ArrayLike | None = None,
               age: float = 0.0) -> GoalCommand:
        """One control cycle (module docstring): measured ``q``, ``qd`` (n,) at ``t``, the
        plant's slip flags (n_p,) or None, the age (s) of the measurement."""
        ctx = self.ctx
        gap = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        if age > self.stale_after:
            if not self.stale:
                why = (f"joint state {age:.3f} s old, limit {self.stale_after:.3f} s: holding "
                       f"on the brakes{self.stale_hint}")
                self.fault(Failure.STALE, why, t, q, kind=EventKind.STALE)
                self.stale = True
            return GoalCommand(ctx.zero_tau, ctx.all_brakes, math.nan, None, 0, ())
        if self.stale:
            self.stale = False
            self._report(None, GoalEvent(EventKind.FRESH, t, 0, None, age,
                                         "fresh joint state again: holding where it is"))
            self._rest_here(t, q, qd)
        if gap > self.max_gap and _running(self.goal):
            self.fault(Failure.LATE, f"the controller did not run for {gap:.3f} s (limit "
                       f"{self.max_gap:.3f} s between cycles): the goal cannot go on from "
                       "a stand-still it did not command; holding the arm where it is",
                       t, q, qd)
        if self.goal is None:
            self._rest_here(t, q, qd)
        goal = self.goal
        assert goal is not None
        if self.power_range is not None and not isinstance(goal, SafeGoal):
            self._check_power(t, q)
            goal = self.goal
            assert goal is not None
        for ev in ctx.slips.check(t, q, slipped, goal.phase):
            self._report(goal, ev)
            if self.on_slip == "fail" and _running(goal):
                self.fault(Failure.SLIP, ev.message, t, q, qd)
                goal = self.goal
                assert goal is not None
        cmd = goal.update(t, q, qd)
        if _running(goal):
            ctx.stalls.observe(t, cmd.motion, q, goal.targets())
        for ev in cmd.events:
            self._report(goal, ev)
        if goal.terminal:
            self._follow_up(goal, t, q, qd)
        ctx.slips.follow(cmd.brakes, q)
        return cmd

    def _check_power(self, t: float, q: Array) -> None:
        pr = self.power_range
        assert pr is not None
        qa = q[self._active]
        out = (qa < pr[:, 0] - 1e-9) | (qa > pr[:, 1] + 1e-9)
        if not out.any():
            return
        i = int(np.argmax(out))
        j = int(self._active[i])
        lo, hi = np.degrees(pr[i])
        self.fault(Failure.POWER_CUT, f"joint {j + 1} at {math.degrees(qa[i]):+.3f} deg left its "
                   f"power range [{lo:g}, {hi:g}] deg: the motor is off and the arm coasts; "
                   "every brake engaged", t, q)

    # ------------------------------------------------------------ what follows a goal
    def _follow_up(self, goal: Goal, t: float, q: Array, qd: Array) -> None:
        res = goal.result
        assert res is not None
        if res.state in (GoalState.SUCCEEDED, GoalState.SETTLED_OUTSIDE):
            hold = RestGoal(goal.hold_motion(), goal.targets())
            try:
                hold.initialise(self.ctx, t, q, qd)
            except GoalRejected:
                self._safe(t, q)
                return
            self._install(hold)
        elif res.failure is not None and res.failure.safe:
            self._safe(t, q)
        else:
            self._rest_here(t, q, qd)

    def _rest_here(self, t: float, q: Array, qd: Array) -> None:
        hold = RestGoal()
        try:
            hold.initialise(self.ctx, t, q, qd)
        except GoalRejected as exc:
            self._report(None, GoalEvent(EventKind.REFUSED, t, 0, None, math.nan,
                                         f"{exc}; safe state"))
            self._safe(t, q)
            return
        self._install(hold)

    def _safe(self, t: float, q: Array) -> None:
        safe = SafeGoal()
        safe.initialise(self.ctx, t, q, q)
        self._install(safe)

    def _install(self, goal: Goal) -> None:
        self.goal = goal
        self.ctx.slips.restart()

    def _report(self, goal: Goal | None, event: GoalEvent) -> None:
        self.log.append((goal, event))

    @property
    def running(self) -> Goal | None:
        """The user's goal running now (None: at rest, in the safe state, or judged)."""
        return self.goal if _running(self.goal) else None

