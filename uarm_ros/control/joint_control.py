"""The joint-space controller of one cycle: estimated model, motion (strategy), control
law and torque limiter (Figure 4.3: feedback linearisation (4.7) plus an outer loop).

Lifecycle::

    ctl = JointController(arm_estimate, motion, law, limiter, brake_limit=BrakeLimit(5.65))
    out = ctl.compute(t, q, qd, ref)      # every cycle: out.tau (n,), zeros at passive joints
    ctl.switch(next_motion, next_law, q=q)  # between two cycles: the next compute uses it

``switch`` does its work (pre-motion check, index plan, law reset) before it installs
the new motion with a single assignment, so the cycle that follows computes the new
motion with no gap and no allocation beyond the plan. An object is not meant to be
shared between threads (the model :class:`~uarm_ros.model.Arm` owns a work space).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.analysis.controllability import require_controllable
from uarm_ros.control.brake_limit import BrakeLimit
from uarm_ros.control.errors import ControlError
from uarm_ros.control.laws import ControlLaw, TorqueStage
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION, StrategyPlan, check_arm_fits
from uarm_ros.control.trajectories import Reference
from uarm_ros.model import Arm, Motion, Strategy

Array = NDArray[np.float64]
Precheck = Callable[[Arm, Array, Motion], object]


class ControlOutput(NamedTuple):
    """One cycle's torques and diagnostics."""

    tau: Array               # (n,) joint torques, N m, after the limiter; zeros at passive joints
    tau_a: Array             # (n_a,) the torques of (4.7) before the limiter
    u: Array                 # (n_a,) auxiliary input (4.7), rad/s^2
    s: Array | None          # (n_a,) sliding variable (4.39), rad/s; None for laws without one
    rho_tau: float           # torque coupling index (3.37) of the unlocked joints; nan for A
    condition: float         # kappa of the inverted matrices (strategies.py); nan for A
    limited: tuple[int, ...]  # active joints (1-based) whose torque the limiter cut this cycle
    strategy: Strategy
    brake_limited: bool = False  # the brake limit scaled tau_a this cycle (brake_limit.py)


class _Active(NamedTuple):
    plan: StrategyPlan
    law: ControlLaw
    controlled: NDArray[np.intp]
    locked: tuple[int, ...]


class JointController:
    """Feedback linearisation of the current motion plus a run-time chosen law and limiter.

    ``arm`` is the controller's *estimated* model (e.g. ``nominal.scaled(du)``, (B.1)).
    When a configuration ``q`` is given (here and to :meth:`switch`), the motion is
    checked at q before it is installed: first ``precheck(arm, q, motion)``, by default
    the controllability test of Theorems 4.2/4.3
    (:func:`uarm_ros.analysis.controllability.require_controllable`; pass another
    callable, or None to skip it), then the inverses of Table 4.1 against
    ``max_condition`` (the test every :meth:`compute` repeats). ``brake_limit``: the bound on
    what the torques ask of the locked joints' brakes (:class:`BrakeLimit`), applied after
    the limiter; None: none (brakes that hold anything).
    """

    def __init__(self, arm: Arm, motion: Motion, law: ControlLaw,
                 limiter: TorqueStage | None = None, *,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 precheck: Precheck | None = require_controllable, q: ArrayLike | None = None,
                 brake_limit: BrakeLimit | None = None) -> None:
        self.arm = arm
        self.limiter = limiter
        self.brake_limit = brake_limit
        self.max_condition = float(max_condition)
        self.precheck = precheck
        self.n = arm.n
        self._active_idx = np.asarray(motion.roles.active, dtype=np.intp)
        self._active = tuple(int(j) for j in motion.roles.active)
        self._active_joints = tuple(motion.roles.active_joints)
        if limiter is not None:
            limiter.check(motion.roles.n_a)
        self._state: _Active = self._prepare(motion, law, q)

    # ----------------------------------------------------------- run time
    @property
    def motion(self) -> Motion:
        return self._state.plan.motion

    @property
    def law(self) -> ControlLaw:
        return self._state.law

    @property
    def strategy(self) -> Strategy:
        return self._state.plan.strategy

    def switch(self, motion: Motion, law: ControlLaw | None = None, *,
               q: ArrayLike | None = None) -> None:
        """Make ``motion`` (with ``law``, or the current law reset) the one the next
        :meth:`compute` uses. Raises, keeping the current motion, when the motion does not
        fit the arm or the precheck refuses it at ``q``."""
        self._state = self._prepare(motion, self._state.law if law is None else law, q)

    def _prepare(self, motion: Motion, law: ControlLaw, q: ArrayLike | None) -> _Active:
        check_arm_fits(self.arm, motion)
        if motion.roles.active != tuple(self._active_idx.tolist()):
            raise ValueError(f"{motion.describe()}: its active joints {motion.roles.active_joints} "
                             f"differ from this controller's {list(self._active_joints)}")
        if law.n != motion.roles.n_a:
            raise ValueError(f"law {law!r} controls {law.n} coordinates; the "
                             f"{motion.strategy.value} motion controls {motion.roles.n_a} joints "
                             f"{motion.controlled_joints}")
        plan = StrategyPlan(motion, self.max_condition)
        if q is not None:
            q_ = np.asarray(q, dtype=float)
            if self.precheck is not None:
                self.precheck(self.arm, q_, motion)
            plan.open_loop(self.arm.inertia(q_), np.zeros(self.n), q_)
        law.reset()
        return _Active(plan, law, np.asarray(motion.controlled, dtype=np.intp),
                       tuple(int(j) for j in motion.locked))

    def compute(self, t: float, q: ArrayLike, qd: ArrayLike, ref: Reference) -> ControlOutput:
        """The joint torques of this cycle for the measured (q, qd) and the reference of the
        controlled joints (in ``motion.controlled`` order). Raises
        :class:`~uarm_ros.control.errors.NotInvertibleError` where the strategy cannot be
        computed; then no torque is returned (the caller decides what the arm does)."""
        st = self._state
        q_ = np.asarray(q, dtype=float)
        qd_ = np.asarray(qd, dtype=float)
        if ref.q.shape[0] != st.controlled.shape[0]:
            raise ValueError(f"reference for {ref.q.shape[0]} coordinates; the "
                             f"{st.plan.strategy.value} motion controls joints "
                             f"{st.plan.motion.controlled_joints}")
        arm = self.arm
        M, b = arm.inertia(q_), arm.bias(q_, qd_)
        ol = st.plan.open_loop(M, b, q_)
        u = st.law.update(t, q_.take(st.controlled), qd_.take(st.controlled), ref)
        tau_a = ol.Mbar @ u + ol.bbar                               # (4.7)
        if not math.isfinite(float(tau_a.sum())):
            raise ControlError(
                f"{st.plan.strategy.value} motion (controlled joints "
                f"{st.plan.motion.controlled_joints}): non-finite torque {tau_a.tolist()} from "
                f"q = {q_.tolist()} rad, qd = {qd_.tolist()} rad/s, u = {u.tolist()}; the "
                "measured state or the reference is not finite")
        applied = tau_a
        limited: tuple[int, ...] = ()
        if self.limiter is not None:
            applied, limited = self.limiter.limit(tau_a, self._active_joints, t)
        braked = False
        if self.brake_limit is not None and st.locked:
            applied, braked = self.brake_limit.limit(M, b, applied, self._active, st.locked)
        tau = np.zeros(self.n)
        tau[self._active_idx] = applied
        return ControlOutput(tau, tau_a, u, st.law.surface, ol.rho_tau, ol.condition, limited,
                             ol.strategy, braked)


def install(ctl: JointController | None, arm: Arm, motion: Motion, law: ControlLaw,
            limiter: TorqueStage | None, *, q: ArrayLike, max_condition: float,
            precheck: Precheck | None, brake_limit: BrakeLimit | None = None) -> JointController:
    """``motion`` with ``law`` checked at ``q`` and made the next compute's: on ``ctl``
    (:meth:`JointController.switch`), or on a new controller of ``arm`` when there is none.
    Raises, leaving ``ctl`` as it was, when the motion is refused."""
    if ctl is None:
        return JointController(arm, motion, law, limiter, max_condition=max_condition,
                               precheck=precheck, q=q, brake_limit=brake_limit)
    ctl.switch(motion, law, q=q)
    return ctl
