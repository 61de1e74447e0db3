"""The Cartesian goal (section 4.7): a tip coordinate tracks a reference, every passive joint
not unlocked by the motion braked.

The reference is a sinusoid of its own (Example 4.5: it succeeds at the end of its
``duration``) or one another module publishes (an
:class:`~uarm_ros.control.goals.external.ExternalReference` in set-point form: it succeeds
``criterion.settle`` s after that reference ended). Its result gives the final and the
largest tracking error. The controller is the VSC of the gains' first P entry (Example 4.5's
units: m, m/s, m/s^2); a singular start refuses the goal before anything moves.
"""

from __future__ import annotations

import math

import numpy as np

from uarm_ros.control.cartesian import CartesianController, CartesianMotion
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import VSCGains
from uarm_ros.control.goals.base import Array, Goal, GoalCommand, GoalContext, frozen
from uarm_ros.control.goals.events import Failure, GoalEvent, GoalRejected, GoalState
from uarm_ros.control.goals.external import ExternalReference
from uarm_ros.control.laws import VariableStructureController
from uarm_ros.control.trajectories import Reference, SetPoint, Sinusoid, Trajectory
from uarm_ros.model import Arm


class CartesianGoal(Goal):
    """Track ``reference`` (or the sinusoid ``amplitude`` (m), ``period`` (s), ``center`` (m;
    None: where the tip is) for ``duration`` s) with the Cartesian ``motion``; ``kinematics``:
    the arm whose tip is measured (the calibrated nominal one), else the controller's model."""

    kind = "cartesian"

    def __init__(self, motion: CartesianMotion, *, reference: ExternalReference | None = None,
                 amplitude: float | None = None, period: float | None = None,
                 center: float | None = None, duration: float = 0.0,
                 kinematics: Arm | None = None, id: int | None = None) -> None:
        super().__init__(id=id)
        if (reference is None) == (amplitude is None):
            raise ValueError("cartesian goal: give a reference or a sinusoid, not both")
        self.motion = motion
        self.reference = reference
        self.sinusoid = (amplitude, period, center)
        self.duration = float(duration)
        self.kinematics = kinematics
        self.coord = motion.coordinates[0]
        self.own: Trajectory | None = None
        self.hold_ref: Trajectory = SetPoint([0.0])
        self.end_at: float | None = None
        self.max_error = 0.0
        self.last_error = 0.0
        self.ctl: CartesianController | None = None
        self.brakes = np.zeros(0, dtype=bool)

    def initialise(self, ctx: GoalContext, t: float, q: Array, qd: Array) -> None:
        super().initialise(ctx, t, q, qd)
        try:
            g = ctx.gains.gains_for("P", phase=1)
        except GainsError:
            g = None
        if not isinstance(g, VSCGains):
            raise GoalRejected("Cartesian control uses the VSC gains of the P entry (Example "
                               "4.5; m, m/s and m/s^2 units); select controller(vsc) and set "
                               "them")
        law = VariableStructureController(g.gamma, g.p, g.eps, n=1)
        try:
            self.ctl = CartesianController(ctx.arm, self.motion, law, ctx.limiter,
                                           kinematics=self.kinematics,
                                           brake_limit=ctx.brake_limit)
            self.ctl.open_loop(q, qd)          # refused here (singular) rather than at a cycle
        except (ControlError, GainsError, ValueError) as exc:
            raise GoalRejected(str(exc)) from None
        arm = self.kinematics if self.kinematics is not None else ctx.arm
        x0 = float(arm.tip(q)[self.coord])
        self.hold_ref = SetPoint([x0])
        amplitude, period, center = self.sinusoid
        if amplitude is not None:
            assert period is not None
            self.own = Sinusoid([x0 if center is None else center], amplitude, period,
                                t_start=t)
            self.end_at = t + self.duration
        elif self.reference is not None:
            self.reference.begin(t, np.array([x0]))
        self.brakes = frozen(np.array([j not in self.motion.unlocked for j in ctx.roles.passive],
                                      dtype=bool))

    def describe(self) -> str:
        what = f"a sinusoid of {self.duration:g} s" if self.own is not None else \
            (self.reference.describe() if self.reference is not None else "")
        return f"{self.motion.describe()} follows {what}"

    def mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        roles = self.motion.roles
        return "cartesian", (), tuple(j for j in roles.passive if j not in self.motion.unlocked)

    def _ref(self, t: float) -> Reference:
        if self.own is not None:
            return self.own.sample(t)
        r = self.reference.sample(t) if self.reference is not None else None
        return r if r is not None else self.hold_ref.sample(t)

    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        ctx, ctl = self.ctx, self.ctl
        assert ctx is not None and ctl is not None
        events: list[GoalEvent] = []
        if self.state is GoalState.RUNNING and self.reference is not None:
            why = self.reference.failure(t)
            if why is not None:
                events.append(self.terminate(GoalState.FAILED, Failure.TRAJECTORY, why, t, q))
            elif self.end_at is None and self.reference.finished_at() is not None:
                self.end_at = self.reference.finished_at() + ctx.criterion.settle  # type: ignore[operator]
        ref = self._ref(t)
        try:
            out = ctl.compute(t, q, qd, ref)
        except ControlError as exc:
            if self.state is GoalState.RUNNING:
                events.append(self.terminate(GoalState.FAILED, Failure.REFUSED,
                                             f"{self.motion.describe()} refused: {exc}", t, q))
            return GoalCommand(ctx.zero_tau, ctx.all_brakes, math.nan, None, 0, tuple(events))
        err = float(ref.q[0] - out.x[0])
        self.last_error = err
        self.max_error = max(self.max_error, abs(err))
        if self.state is GoalState.RUNNING and self.end_at is not None and \
                t >= self.end_at - 1e-12:
            name = ("x", "y")[self.coord]
            events.append(self.terminate(
                GoalState.SUCCEEDED, None, f"{name} error at the end {1e3 * err:+.3f} mm, "
                f"largest {1e3 * self.max_error:.3f} mm", t, q))
        return GoalCommand(out.tau, self.brakes, math.nan, None, 0, tuple(events))
