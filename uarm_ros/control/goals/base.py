"""The goal lifecycle and what goals share: the control context and one cycle's command.

Lifecycle (the way py_trees behaviours and ros2_control controllers are written; a
:class:`~uarm_ros.control.goals.GoalRunner` drives it, one goal at a time)::

    goal = PtpGoal(q_goal, id=7)          # built: its own arguments checked (ValueError)
    goal.initialise(ctx, t, q, qd)        # at its first cycle, from the measured state: plans
                                          #   and installs its first motion; raises
                                          #   GoalRejected to refuse before anything moves
    cmd = goal.update(t, q, qd)           # every control cycle: this cycle's command; the goal
                                          #   judges itself and turns terminal (its verdict)
    goal.terminate(state, failure, why, t, q)   # by the goal (its verdict) or from outside
                                          #   (replaced, cancelled, a fault): the result is kept

``update`` always returns a command to apply, also in the cycle in which the goal turned
terminal; afterwards the runner stops calling it and holds the arm (see the runner). It never
raises for what the arm does; it raises ValueError only for calls wrong in themselves
(shapes, time going back).

:class:`GoalContext` is what a goal controls with: the estimated model, the joint roles, the
gains, the torque limiter, the rest criterion, the controllability precheck, and the one
:class:`~uarm_ros.control.JointController` every joint-space goal switches (so a new motion
costs no cycle). Joints 0-based, SI units.
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from uarm_ros.analysis.controllability import NotControllableError
from uarm_ros.control.brake_limit import BrakeLimit
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals.criterion import RestCriterion
from uarm_ros.control.goals.events import (
    EventKind,
    Failure,
    GoalEvent,
    GoalResult,
    GoalState,
    angles_deg,
)
from uarm_ros.control.goals.slips import DEFAULT_SLIP_THRESHOLD, SlipMonitor
from uarm_ros.control.goals.stalls import StallWatch
from uarm_ros.control.joint_control import ControlOutput, JointController, Precheck, install
from uarm_ros.control.laws import ControlLaw, TorqueStage
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION
from uarm_ros.control.trajectories import Reference
from uarm_ros.model import Arm, JointRoles, JointRolesError, Motion, Strategy

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

REFUSALS = (ControlError, NotControllableError, GainsError, JointRolesError, ValueError)
"""What installing a motion raises when the motion is refused (the reason in the message)."""


class GoalCommand(NamedTuple):
    """One cycle's output: ``tau`` (n,) joint torques (N m; zeros at passive joints),
    ``brakes`` (n_p,) engaged flags in ``roles.passive`` order (read-only; a new array when
    one changes), ``rho_tau`` the torque coupling index (3.37) of the motion (nan for A and
    the safe state), ``motion`` the joint motion computed (None: safe state, Cartesian),
    ``phase`` the 0-based phase or step, ``events`` what happened this cycle."""

    tau: Array
    brakes: BoolArray
    rho_tau: float
    motion: Motion | None
    phase: int
    events: tuple[GoalEvent, ...]


def frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class GoalContext:
    """What goals control with (module docstring). ``gains`` may be replaced between cycles
    (the controller node's run-time gains); ``law_for`` makes a fresh law of the current
    gains (the first P entry for a lone P motion, as ``P1`` is the first P phase);
    ``slips`` is the one slip monitor (the runner drives it from the brake commands),
    ``stalls`` the one stall watch (the runner drives it with the goal's set-points; a goal
    that fails names the joints that stalled); ``brake_limit`` the bound on what a cycle asks of
    the engaged brakes (:class:`~uarm_ros.control.brake_limit.BrakeLimit`; None: brakes
    that hold anything) in every joint motion it installs."""

    def __init__(self, arm: Arm, roles: JointRoles, gains: GainSet, *,
                 criterion: RestCriterion | None = None,
                 limiter: TorqueStage | None = None,
                 precheck: Precheck | None = None,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 slip_threshold: float = DEFAULT_SLIP_THRESHOLD,
                 brake_limit: BrakeLimit | None = None) -> None:
        if roles.n != arm.n:
            raise ValueError(f"roles {roles.label()} are for {roles.n} joints, the model "
                             f"{arm.name!r} has {arm.n}")
        self.arm, self.roles, self.gains = arm, roles, gains
        self.criterion = criterion if criterion is not None else RestCriterion()
        self.limiter = limiter
        self.brake_limit = brake_limit
        self.precheck = precheck
        self.max_condition = max_condition
        self.ctl: JointController | None = None
        self.slips = SlipMonitor(roles.passive, slip_threshold)
        self.stalls = StallWatch(roles.n_a)
        n, n_p = arm.n, roles.n_p
        self.zero_tau: Array = frozen(np.zeros(n))
        self.all_brakes: BoolArray = frozen(np.ones(n_p, dtype=bool))
        self._brakes: dict[tuple[int, ...], BoolArray] = {}

    def law_for(self, motion: Motion) -> ControlLaw:
        """A fresh law of the current gains for ``motion``, the breakaway's dead band no
        wider than the lock tolerance (:meth:`GainSet.within`)."""
        gains = self.gains.within(self.criterion.lock_tol)
        return gains.law(motion, phase=1 if motion.strategy is Strategy.P else None)

    def install(self, motion: Motion, q: Array, law: ControlLaw | None = None) -> None:
        """Make ``motion`` the joint controller's from the next compute (checked at ``q``:
        raises one of :data:`REFUSALS` when refused, keeping the current motion)."""
        self.ctl = install(self.ctl, self.arm, motion, self.law_for(motion) if law is None else law,
                           self.limiter, q=q, max_condition=self.max_condition,
                           precheck=self.precheck, brake_limit=self.brake_limit)

    def compute(self, t: float, q: Array, qd: Array, ref: Reference) -> ControlOutput:
        assert self.ctl is not None
        return self.ctl.compute(t, q, qd, ref)

    def brakes_for(self, motion: Motion) -> BoolArray:
        """The brake flags (passive order) of a motion: engaged where it keeps joints locked."""
        key = motion.unlocked
        hit = self._brakes.get(key)
        if hit is None:
            hit = self._brakes[key] = frozen(np.array(
                [j not in motion.unlocked for j in self.roles.passive], dtype=bool))
        return hit


class Goal:
    """The base of every goal (module docstring). Subclasses implement :meth:`initialise`
    and :meth:`update`, and set ``kind`` (the controller goal kinds: ptp, follow, cartesian;
    rest and safe for the runner's own)."""

    kind: ClassVar[str] = "goal"
    follows_gains: ClassVar[bool] = False
    """True: a change of the control object applies to the running motion at once."""

    def __init__(self, *, id: int | None = None) -> None:
        self.id = id
        self.state = GoalState.IDLE
        self.result: GoalResult | None = None
        self.ctx: GoalContext | None = None
        self.t_start = math.nan
        self.reach_times: dict[int, float] = {}    # 1-based joint -> s after the start
        self.phase = 0

    # ------------------------------------------------------------ lifecycle
    def initialise(self, ctx: GoalContext, t: float, q: Array, qd: Array) -> None:
        """Start at (t, q, qd); raise GoalRejected to refuse before anything moves."""
        self.ctx = ctx
        self.t_start = t
        self.state = GoalState.RUNNING
        if ctx.brake_limit is not None:
            ctx.brake_limit.mark()

    def update(self, t: float, q: Array, qd: Array) -> GoalCommand:
        raise NotImplementedError

    def terminate(self, state: GoalState, failure: Failure | None, message: str, t: float,
                  q: Array) -> GoalEvent:
        """End the goal with its verdict (or the reason it was stopped); the result is kept
        (with the joints whose brake slipped during the goal, and what the brake limit
        scaled) and the verdict event returned. A second call changes nothing."""
        if self.result is not None:
            return GoalEvent(EventKind(self.result.state.value), t, self.phase, None,
                             math.nan, self.result.message)
        if failure is not None and failure not in (Failure.CANCELLED, Failure.REPLACED) \
                and state is GoalState.FAILED:
            stalls = [] if self.ctx is None else \
                self.ctx.stalls.describe(self.ctx.criterion.resolution)
            if stalls:
                message = f"{message}; " + "; ".join(stalls)
            message = f"{message}; stopped at {angles_deg(q)}"
        self.state = state
        slipped = self.ctx.slips.slipped if self.ctx is not None else ()
        if slipped and failure is not Failure.SLIP:
            message = (f"{message}; the brake of joint(s) {list(slipped)} slipped during the "
                       "goal: the load on it exceeded what it holds")
        scaled = "" if self.ctx is None or self.ctx.brake_limit is None else \
            self.ctx.brake_limit.describe()
        if scaled:
            message = f"{message}; {scaled}"
        self.result = GoalResult(state, failure, message, self.t_start, t,
                                 dict(self.reach_times), self.targets(), slipped,
                                 tuple(float(v) for v in q))
        self.on_terminate(t, q)
        return GoalEvent(EventKind(state.value), t, self.phase, None, math.nan, message)

    def on_terminate(self, t: float, q: Array) -> None:
        """What a goal stops when it ends (its own runner, a trajectory)."""

    # ------------------------------------------------------------ what drivers read
    def targets(self) -> dict[int, float]:
        """0-based joint -> rad: the set-points the final errors are measured against."""
        return {}

    def hold_motion(self) -> Motion | None:
        """The motion that holds the arm at the targets after success (None: the A motion
        where the arm is)."""
        return None

    def describe(self) -> str:
        """The message of the goal's start (``running``)."""
        return f"{self.kind} started"

    def progress(self, event: GoalEvent) -> str:
        """The text a progress status gives for ``event``."""
        return event.message

    def mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        """(strategy, controlled, locked) of the motion running now, for the mode topic."""
        ctl = self.ctx.ctl if self.ctx is not None else None
        if ctl is None:
            return None, None, None
        m = ctl.motion
        return m.strategy.value, m.controlled, m.locked

    @property
    def terminal(self) -> bool:
        return self.state.terminal
