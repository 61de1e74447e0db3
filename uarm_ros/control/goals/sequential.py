"""Sequential point-to-point control (sections 4.1 and 4.6, Figures 4.1 and 4.9): the state
machine of the phases, called once per control cycle by a
:class:`~uarm_ros.control.goals.PtpGoal` (which adds the settle window, the verdict and the
timeout) or directly.

The PTP problem: from q(t0) drive every joint to q^d. The passive joints are driven first,
in the groups of a control sequence (P motions of n_a passive joints, then at most one AP
motion for the k2 < n_a that remain), each passive joint locked by its brake as soon as it
reaches its set-point; the last phase is the A motion of the active joints with every brake
engaged: P-A, AP-A or P...P-(AP)-A. Each phase starts from the state the last one left.

Lifecycle::

    ptp = PointToPoint(arm_est, roles, q_goal, gains, sequence="auto", q0=q0)
    while True:                                           # every control cycle
        cmd = ptp.update(t, q, qd)                        # measured state in
        plant.step(cmd.tau[roles.active], cmd.brakes)     # torques and brakes out
        if ptp.status is not PTPStatus.RUNNING: ...       # DONE (keeps holding) or FAILED

One runner per PTP motion (its laws, locks and events are that motion's); not thread-safe.
The current phase's reference (for the trajectory topic) is :attr:`PointToPoint.reference`.

``update`` never raises for what the arm does (a refused motion): it reports it in
``cmd.events`` and ``ptp.events`` and, on a refusal, turns to FAILED and commands the safe
state (zero torque, every brake engaged). It raises ``ValueError`` only for calls that are
wrong in themselves (shapes, time going back). Slips of the engaged brakes are watched by
the one slip monitor (:mod:`uarm_ros.control.goals.slips`) of whoever drives the runner.

Definitions (the text gives none; these reproduce Tables 4.5-4.14, tests/simulation/test_tables.py)
- Lock criterion (:meth:`RestCriterion.locks <uarm_ros.control.goals.RestCriterion.locks>`):
  a joint "reaches its set-point" at the first cycle at which |q^d_j - q_j| <= ``lock_tol``
  (default 0.02 deg) and |qd_j| <= ``lock_velocity`` (default: no bound).
  docs/errata.md#lock-criterion: the tables' steady-state errors of the passive joints are
  0.0200, 0.0199, 0.0202, -0.0199 deg: a joint frozen where its error first came within
  0.02 deg (the ideal brake holds it there), so 0.02 deg is the default.
- Reach time of a passive joint: the time ``t`` of the cycle whose measured state met the
  criterion, i.e. the cycle in which its brake is commanded on. Of an active joint: the first
  cycle of the final A motion at which it meets the criterion (an active joint controlled in an
  AP phase is not "reached" until the A motion, which controls it to the end). ``done`` (status
  DONE) is the cycle at which every joint has reached; the runner keeps commanding the A motion
  afterwards (Appendix B runs 0.3 s more; the goal judges the arm then).
- Groups of more than one passive joint (n_a > 1): each joint of the group is locked when it
  reaches; the rest of the group is then controlled by the rest motion of
  :func:`~uarm_ros.control.goals.rest_motion` (the remaining passive joints plus the
  lowest-numbered active joints, gains ``AP`` of the file) until all are locked.
- Wrapped joints (``wrap``, off by default): the measured angle of each listed joint is taken
  modulo one turn into [-pi, pi) before anything else (locks, errors, the controller; M and b
  are periodic in every angle), as a continuous-rotation joint's absolute encoder would give
  it. The text's simulator evidently did this for joint 1: its Tables 4.7 and 4.14 are
  reproduced only so (tests/simulation/test_tables.py); the UARM's joints, with their
  +-120 deg limits, never need it.

Joints are 0-based inside, 1-based in events and messages. SI units and radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from enum import StrEnum
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from uarm_ros.analysis.controllability import NotControllableError, require_controllable
from uarm_ros.control.brake_limit import BrakeLimit
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals.base import Array, BoolArray
from uarm_ros.control.goals.base import frozen as _ro
from uarm_ros.control.goals.criterion import RestCriterion
from uarm_ros.control.goals.events import EventKind, GoalEvent
from uarm_ros.control.goals.rest_motion import rest_motion
from uarm_ros.control.joint_control import ControlOutput, JointController, Precheck, install
from uarm_ros.control.laws import ControlLaw, TorqueStage
from uarm_ros.control.optimal_sequence import (
    ControlSequence,
    optimal_sequence,
    parse_sequence,
    phase_motions,
)
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION
from uarm_ros.control.trajectories import SetPoint, Trajectory
from uarm_ros.model import Arm, JointRoles, Motion, Strategy

Profile = Callable[[Motion, float, Array, Array], Trajectory]
"""``profile(motion, t0, q_start_c, q_goal_c) -> Trajectory`` of a phase's controlled joints."""


class PTPStatus(StrEnum):
    """Where the runner is: IDLE before the first cycle, RUNNING, DONE (every joint reached;
    it goes on holding), FAILED (a motion was refused or the caller aborted; safe state)."""

    IDLE = "idle"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


class PTPCommand(NamedTuple):
    """One cycle's output.

    ``tau`` (n,) joint torques (N m), zeros at the passive joints; ``brakes`` (n_p,) engaged
    flags in ``roles.passive`` order (read-only, replaced when one changes); ``motion`` the
    motion computed this cycle; ``phase`` its 0-based index in the sequence; ``rho_tau`` the
    torque coupling index (3.37) of the motion (nan for A and in the safe state); ``status``;
    ``events`` what happened this cycle; ``output`` the controller's full output (None in the
    safe state)."""

    tau: Array
    brakes: BoolArray
    motion: Motion
    strategy: Strategy
    phase: int
    rho_tau: float
    status: PTPStatus
    events: tuple[GoalEvent, ...]
    output: ControlOutput | None


def setpoint_profile(motion: Motion, t0: float, q_start: Array, q_goal: Array) -> Trajectory:
    """The default reference of a phase: the set-point q^d of its controlled joints (the text's)."""
    return SetPoint(q_goal, t_start=t0)


def wrap_angles(q: Array, joints: ArrayLike) -> Array:
    """A copy of q with the angles of ``joints`` (0-based) taken modulo 2 pi into [-pi, pi)."""
    out = np.array(q, dtype=float)
    idx = np.asarray(joints, dtype=np.intp)
    out[idx] = np.mod(out[idx] + math.pi, 2.0 * math.pi) - math.pi
    return out


class PointToPoint:
    """The P...P-(AP)-A point-to-point runner (see the module docstring).

    ``arm``: the controller's estimated model (``nominal.scaled(du)``, (B.1)); ``roles``: which
    joints are active; ``q_goal`` (n,) rad; ``gains``: the gains file (P1, P2... per P phase,
    AP, A; its ``torque_limit`` makes the limiter unless ``limiter`` is given);
    ``sequence``: "auto" (the optimal sequence of section 4.6 for q0 -> q_goal; needs ``q0``
    or is computed at the first cycle from the measured q), a string/list of 1-based joints
    such as "2,3,1", or a :class:`ControlSequence`; ``criterion``: when a joint has reached
    (its ``lock_tol`` and ``lock_velocity``); ``ap_active``: the active joints (0-based) an
    AP phase controls (default the lowest); ``precheck``: the controllability test run before
    each P/AP motion (Theorems 4.2/4.3; None to skip); ``profile``: the reference of each
    phase (default the set-point); ``controller``: a joint controller to switch (a goal
    runner's, so that the first phase costs no cycle; default: the runner makes its own);
    ``brake_limit``: the controller's bound on what it asks of the engaged brakes (a controller
    of its own gets it; a given ``controller`` keeps its own).
    """

    def __init__(self, arm: Arm, roles: JointRoles, q_goal: ArrayLike, gains: GainSet, *,
                 sequence: str | Sequence[int] | ControlSequence = "auto",
                 q0: ArrayLike | None = None,
                 criterion: RestCriterion | None = None,
                 limiter: TorqueStage | None | Literal["gains"] = "gains",
                 ap_active: Sequence[int] | None = None,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 precheck: Precheck | None = require_controllable,
                 wrap: Sequence[int] = (),
                 profile: Profile | None = None,
                 controller: JointController | None = None,
                 brake_limit: BrakeLimit | None = None) -> None:
        if roles.n != arm.n:
            raise ValueError(f"roles {roles.label()} are for {roles.n} joints, the model "
                             f"{arm.name!r} has {arm.n}")
        self.criterion = criterion if criterion is not None else RestCriterion()
        # the breakaway's dead band follows the lock tolerance (Breakaway.within)
        self.arm, self.roles, self.gains = arm, roles, gains.within(self.criterion.lock_tol)
        self.n = n = arm.n
        self.q_goal = _ro(self._vector(q_goal, "q_goal"))
        self.q0 = None if q0 is None else _ro(self._vector(q0, "q0"))
        bad = [j for j in wrap if not (isinstance(j, int | np.integer) and 0 <= j < n)]
        if bad:
            raise ValueError(f"wrap: {list(wrap)}; expected 0-based joint indices in 0..{n - 1}")
        self.wrap = tuple(sorted({int(j) for j in wrap}))
        self._wrap_idx = np.asarray(self.wrap, dtype=np.intp)
        self.limiter = gains.limiter(roles.n_a) if limiter == "gains" else limiter
        self.brake_limit = brake_limit
        self.ap_active = None if ap_active is None else tuple(int(i) for i in ap_active)
        self.max_condition = max_condition
        self.precheck = precheck
        self.profile: Profile = profile if profile is not None else setpoint_profile
        self._sequence_spec = sequence
        self.sequence: ControlSequence | None = None
        self.motions: tuple[Motion, ...] = ()
        self._laws: tuple[ControlLaw, ...] = ()
        if not (isinstance(sequence, str) and sequence == "auto") or self.q0 is not None:
            self._plan(self.q0 if self.q0 is not None else self.q_goal)

        self.status = PTPStatus.IDLE
        self.phase = 0
        self.events: list[GoalEvent] = []
        self.reach_times: dict[int, float] = {}          # 0-based joint -> t (s)
        self.reach_errors: dict[int, float] = {}         # 0-based joint -> q^d - q at reach
        self.error: str | None = None                    # the FAILED reason
        self.ctl: JointController | None = controller
        self._passive = list(roles.passive)
        self._pos = {j: k for k, j in enumerate(self._passive)}   # joint -> brake index
        self._engaged = [False] * roles.n_p
        self._brakes = _ro(np.zeros(roles.n_p, dtype=bool))
        self._pending: list[int] = []       # passive joints of the phase not yet locked
        self._to_reach: list[int] = []      # active joints not yet reached (A phase)
        self._ref: Trajectory | None = None
        self._goal = self.q_goal.tolist()
        self._t_last = -math.inf
        self._safe_tau = _ro(np.zeros(n))

    # ------------------------------------------------------------------ setup
    def _vector(self, x: ArrayLike, name: str) -> Array:
        v = np.array(x, dtype=float)
        if v.shape != (self.n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: expected {self.n} finite joint angles in rad, got "
                             f"{np.asarray(x).tolist()}")
        return v

    def _plan(self, q0: Array) -> None:
        """The sequence, its motions and laws (validated here, before the first cycle)."""
        spec = self._sequence_spec
        if isinstance(spec, ControlSequence):
            seq = spec
        elif isinstance(spec, str) and spec == "auto":
            seq = optimal_sequence(self.arm, self.roles, q0, self.q_goal).best
        else:
            seq = parse_sequence(self.roles, spec)
        motions = phase_motions(self.roles, seq, self.ap_active)
        laws = self.gains.laws(motions)
        if any(st is Strategy.P and len(g) > 1
               for g, st in zip(seq.groups, seq.strategies, strict=True)):
            self.gains.key(Strategy.AP)   # a group locked joint by joint needs AP gains
        self.sequence, self.motions, self._laws = seq, motions, laws

    @property
    def started(self) -> bool:
        return self.status is not PTPStatus.IDLE

    @property
    def done(self) -> bool:
        """Every joint has reached its set-point (the runner goes on holding)."""
        return self.status is PTPStatus.DONE

    @property
    def failed(self) -> bool:
        return self.status is PTPStatus.FAILED

    @property
    def brakes(self) -> BoolArray:
        return self._brakes

    @property
    def motion(self) -> Motion | None:
        """The motion the last cycle computed (None before the first)."""
        return None if self.ctl is None else self.ctl.motion

    @property
    def reference(self) -> Trajectory | None:
        """The reference of the current motion's controlled joints (``motion.controlled``
        order; None before the first cycle)."""
        return self._ref

    def start(self, t: float, q: ArrayLike) -> tuple[GoalEvent, ...]:
        """Begin at time ``t`` from the measured configuration ``q`` (the first :meth:`update`
        does it when not called). Returns the events of the start (PHASE_START, or REFUSED)."""
        if self.started:
            raise ValueError(f"start: the runner is already {self.status.value}")
        events: list[GoalEvent] = []
        q_ = self._vector(q, "q")
        self._start(float(t), wrap_angles(q_, self._wrap_idx) if self.wrap else q_, events)
        return self._emit(events)

    def _start(self, t: float, q: Array, events: list[GoalEvent]) -> None:
        self._t_last = t
        if self.sequence is None:
            self._plan(q)
        self.status = PTPStatus.RUNNING
        self._engaged = [True] * self.roles.n_p     # every brake holds until its phase
        self._begin(0, t, q, q.tolist(), events)

    # ------------------------------------------------------------------ phases
    def _begin(self, k: int, t: float, q: Array, ql: list[float], events: list[GoalEvent]) -> None:
        """Start phase k at (t, q): lock the group's joints already there, skip a phase with
        nothing left, switch the controller (which checks the motion at q)."""
        while True:
            self.phase = k
            motion = self.motions[k]
            law = self._laws[k]
            pending = [j for j in motion.unlocked if not self._is_reached(j, ql, None)]
            for j in motion.unlocked:
                if j not in pending:               # already at its set-point: lock it now
                    self._record_reach(j, t, ql, events, EventKind.LOCK)
            if motion.strategy is not Strategy.A and not pending:
                events.append(GoalEvent(EventKind.PHASE_END, t, k, None, math.nan,
                                        f"{motion.describe()}: nothing to do, its joints are at "
                                        "their set-points"))
                k += 1
                continue
            if pending and len(pending) < len(motion.unlocked):
                motion = rest_motion(motion, pending, self.ap_active)
                law = self.gains.law(motion)
            break
        self._install(motion, law, t, q, events)
        if self.status is PTPStatus.FAILED:
            return
        self._pending = list(motion.unlocked)
        if motion.strategy is Strategy.A:
            self._to_reach = [j for j in self.roles.active if j not in self.reach_times]

    def _install(self, motion: Motion, law: ControlLaw, t: float, q: Array,
                 events: list[GoalEvent]) -> None:
        for j in motion.unlocked:
            self._engaged[self._pos[j]] = False
        for j in motion.locked:
            self._engaged[self._pos[j]] = True
        self._brakes = _ro(np.array(self._engaged, dtype=bool))
        try:
            self.ctl = install(self.ctl, self.arm, motion, law, self.limiter, q=q,
                               max_condition=self.max_condition, precheck=self.precheck,
                               brake_limit=self.brake_limit)
        except (ControlError, NotControllableError, GainsError) as exc:
            self._fail(EventKind.REFUSED, t, f"{motion.describe()} refused: {exc}", events)
            return
        c = list(motion.controlled)
        self._ref = self.profile(motion, t, q[c], self.q_goal[c])
        events.append(GoalEvent(EventKind.PHASE_START, t, self.phase, None, math.nan,
                                f"{motion.describe()} starts"))

    def _is_reached(self, j: int, ql: list[float], qdl: list[float] | None) -> bool:
        return self.criterion.locks(self._goal[j] - ql[j], 0.0 if qdl is None else qdl[j])

    def _record_reach(self, j: int, t: float, ql: list[float], events: list[GoalEvent],
                      kind: EventKind) -> None:
        e = self._goal[j] - ql[j]
        self.reach_times[j] = t
        self.reach_errors[j] = e
        what = "locked" if kind is EventKind.LOCK else "reached"
        events.append(GoalEvent(kind, t, self.phase, j + 1, e,
                                f"joint {j + 1} {what}: error {math.degrees(e):+.4f} deg"))
        if kind is EventKind.LOCK:
            self._engaged[self._pos[j]] = True

    def _fail(self, kind: EventKind, t: float, message: str, events: list[GoalEvent]) -> None:
        self.status = PTPStatus.FAILED
        self.error = message
        events.append(GoalEvent(kind, t, self.phase, None, math.nan, message))
        self._engaged = [True] * self.roles.n_p
        self._brakes = _ro(np.ones(self.roles.n_p, dtype=bool))

    def abort(self, t: float, reason: str = "aborted by the caller") -> tuple[GoalEvent, ...]:
        """Stop now: FAILED, safe state from the next cycle on."""
        events: list[GoalEvent] = []
        if self.status is not PTPStatus.FAILED:
            self._fail(EventKind.ABORTED, float(t), reason, events)
        return self._emit(events)

    def _emit(self, events: list[GoalEvent]) -> tuple[GoalEvent, ...]:
        if not events:
            return ()
        self.events.extend(events)
        return tuple(events)

    # ------------------------------------------------------------------ the cycle
    def update(self, t: float, q: ArrayLike, qd: ArrayLike) -> PTPCommand:
        """One control cycle at time ``t`` with the measured ``q``, ``qd`` (n,). Returns the
        command."""
        t = float(t)
        if t < self._t_last:
            raise ValueError(f"t: {t} s is before the previous cycle at {self._t_last} s")
        q_ = np.asarray(q, dtype=float)
        qd_ = np.asarray(qd, dtype=float)
        if q_.shape != (self.n,) or qd_.shape != (self.n,):
            raise ValueError(f"q, qd: expected {self.n} values each, got shapes {q_.shape}, "
                             f"{qd_.shape}")
        if self.wrap:
            q_ = wrap_angles(q_, self._wrap_idx)
        events: list[GoalEvent] = []
        if self.status is PTPStatus.IDLE:
            self._start(t, self._vector(q_, "q"), events)
        self._t_last = t
        if self.status is PTPStatus.FAILED:
            return self._safe(events)
        ql = q_.tolist()
        if self._pending:
            qdl = qd_.tolist()
            newly = [j for j in self._pending if self._is_reached(j, ql, qdl)]
            if newly:
                for j in newly:
                    self._record_reach(j, t, ql, events, EventKind.LOCK)
                    self._pending.remove(j)
                self._brakes = _ro(np.array(self._engaged, dtype=bool))
                motion = self.motions[self.phase]
                if not self._pending:
                    events.append(GoalEvent(EventKind.PHASE_END, t, self.phase, None,
                                            math.nan, f"{motion.describe()} ends"))
                    self._begin(self.phase + 1, t, q_, ql, events)
                else:                               # part of a group locked: the rest by AP
                    rest = rest_motion(motion, self._pending, self.ap_active)
                    self._install(rest, self.gains.law(rest), t, q_, events)
                if self.status is PTPStatus.FAILED:
                    return self._safe(events)
        if self._to_reach:
            qdl = qd_.tolist()
            for j in [j for j in self._to_reach if self._is_reached(j, ql, qdl)]:
                self._record_reach(j, t, ql, events, EventKind.REACHED)
                self._to_reach.remove(j)
            if not self._to_reach and self.status is PTPStatus.RUNNING and \
                    len(self.reach_times) == self.n:
                self.status = PTPStatus.DONE
                events.append(GoalEvent(EventKind.DONE, t, self.phase, None, math.nan,
                                        "every joint has reached its set-point"))
        ctl = self.ctl
        assert ctl is not None and self._ref is not None
        try:
            out = ctl.compute(t, q_, qd_, self._ref.sample(t))
        except ControlError as exc:
            self._fail(EventKind.REFUSED, t, f"{ctl.motion.describe()} refused: {exc}", events)
            return self._safe(events)
        return PTPCommand(out.tau, self._brakes, ctl.motion, out.strategy, self.phase,
                          out.rho_tau, self.status, self._emit(events), out)

    def _safe(self, events: list[GoalEvent]) -> PTPCommand:
        motion = self.motion if self.motion is not None else self.motions[self.phase]
        return PTPCommand(self._safe_tau, self._brakes, motion, motion.strategy, self.phase,
                          math.nan, self.status, self._emit(events), None)
