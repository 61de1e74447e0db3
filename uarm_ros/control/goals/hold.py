"""What the arm does between goals: rest (held), or the safe state.

- :class:`RestGoal`: a joint motion holding its controlled joints at set-points --
  by default the A motion of the active joints where they are, every brake engaged. It
  never ends by itself (a new goal replaces it). The runner holds the arm with it at start,
  after a goal succeeded (at the goal's targets), after a failure that leaves the arm
  controllable (where it is), and for a mode request (its motion and brakes).
- :class:`SafeGoal`: every brake engaged, zero torque (as the actuator's watchdog): after an
  uncontrollable situation (a power cut, a stale sensor, a refused motion) and on ``hold``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from uarm_ros.control.errors import ControlError
from uarm_ros.control.goals.base import REFUSALS, Array, Goal, GoalCommand, GoalContext
from uarm_ros.control.goals.events import Failure, GoalRejected, GoalState, angles_deg
from uarm_ros.control.trajectories import SetPoint
from uarm_ros.model import Motion


class RestGoal(Goal):
    """Hold ``motion``'s controlled joints (default: the A motion) at ``targets`` (0-based
    joint -> rad; the others where they are when it starts)."""

    kind = "rest"
    follows_gains = True

    def __init__(self, motion: Motion | None = None,
                 targets: Mapping[int, float] | None = None) -> None:
        super().__init__()
        self.motion = motion
        self.goal_targets = dict(targets or {})
        self.ref = SetPoint([0.0])
        self.brakes = np.zeros(0, dtype=bool)

    def initialise(self, ctx: GoalContext, t: float, q: Array, qd: Array) -> None:
        super().initialise(ctx, t, q, qd)
        m = self.motion if self.motion is not None else \
            ctx.roles.motion(controlled=ctx.roles.active)
        if ctx.ctl is None or ctx.ctl.motion != m:
            try:
                ctx.install(m, q)
            except REFUSALS as exc:
                raise GoalRejected(f"{m.describe()} refused at {angles_deg(q)}: {exc}") from None
        self.motion = m
        self.ref = SetPoint(np.array([self.goal_targets.get(j, float(q[j]))
                                      for j in m.controlled]))
        self.brakes = ctx.brakes_for(m)

    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        ctx = self.ctx
        assert ctx is not None and ctx.ctl is not None
        try:
            out = ctx.compute(t, q, qd, self.ref.sample(t))
        except ControlError as exc:
            ev = self.terminate(GoalState.FAILED, Failure.REFUSED,
                                f"holding: {ctx.ctl.motion.describe()} refused: {exc}", t, q)
            return GoalCommand(ctx.zero_tau, ctx.all_brakes, math.nan, None, 0, (ev,))
        return GoalCommand(out.tau, self.brakes, out.rho_tau, ctx.ctl.motion, 0, ())


class SafeGoal(Goal):
    """Every brake engaged, zero torque."""

    kind = "safe"

    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        ctx = self.ctx
        assert ctx is not None
        return GoalCommand(ctx.zero_tau, ctx.all_brakes, math.nan, None, 0, ())

    def mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        return None, (), self.ctx.roles.passive if self.ctx is not None else ()
