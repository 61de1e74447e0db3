"""Sequential point-to-point control (sections 4.1 and 4.6, Figures 4.1 and 4.9) as a state
machine called once per control cycle, by the simulation loop and by the ROS controller node.

The PTP problem: from q(t0) drive every joint to q^d. The passive joints are driven first,
in the groups of a control sequence (P motions of n_a passive joints, then at most one AP
motion for the k2 < n_a that remain), each passive joint locked by its brake as soon as it
reaches its set-point; the last phase is the A motion of the active joints with every brake
engaged: P-A, AP-A or P...P-(AP)-A. Each phase starts from the state the last one left.

Lifecycle::

    ptp = PointToPoint(arm_est, roles, q_goal, gains, sequence="auto", q0=q0)
    while True:                                           # every control cycle
        cmd = ptp.update(t, q, qd, slipped=plant_state.slipped)   # measured state in
        plant.step(cmd.tau[roles.active], cmd.brakes)     # torques and brakes out
        if ptp.status is not PTPStatus.RUNNING: ...       # DONE (keeps holding) or FAILED

One runner per PTP motion (its laws, locks and events are that motion's); not thread-safe.
The current phase's reference (for the trajectory topic) is :attr:`PointToPoint.reference`.

``update`` never raises for what the arm does (a refused motion, a slip): it reports it in
``cmd.events`` and ``ptp.events`` and, on a refusal, turns to FAILED and commands the safe
state (zero torque, every brake engaged). It raises ``ValueError`` only for calls that are
wrong in themselves (shapes, time going back).

Definitions (the text gives none; these reproduce Tables 4.5-4.14, tests/simulation/test_tables.py)
- Lock criterion (:class:`LockCriterion`): a joint "reaches its set-point" at the first cycle
  at which |q^d_j - q_j| <= ``tol`` (default 0.02 deg) and, if a bound is set, |qd_j| <=
  ``velocity``. SEED-NOTES: the tables' steady-state errors of the passive joints are 0.0200,
  0.0199, 0.0202, -0.0199 deg: a joint frozen where its error first came within 0.02 deg (the
  ideal brake holds it there), so 0.02 deg is the default.
- Reach time of a passive joint: the time ``t`` of the cycle whose measured state met the
  criterion, i.e. the cycle in which its brake is commanded on. Of an active joint: the first
  cycle of the final A motion at which it meets the criterion (an active joint controlled in an
  AP phase is not "reached" until the A motion, which controls it to the end). ``done`` (status
  DONE) is the cycle at which every joint has reached; the runner keeps commanding the A motion
  afterwards (Appendix B runs 0.3 s more).
- Steady-state error (reported by the caller from the final state): q^d - q, signed, as the
  tables print it (Table 4.5: +0.0200 deg for joint 2, which stopped short of 90 deg).
- Groups of more than one passive joint (n_a > 1): each joint of the group is locked when it
  reaches; the rest of the group is then controlled by an AP motion (the remaining passive
  joints plus the lowest-numbered active joints, gains ``AP`` of the file) until all are locked.
- Wrapped joints (``wrap``, off by default): the measured angle of each listed joint is taken
  modulo one turn into [-pi, pi) before anything else (locks, errors, the controller; M and b
  are periodic in every angle), as a continuous-rotation joint's absolute encoder would give
  it. The text's simulator evidently did this for joint 1: its Tables 4.7 and 4.14 are
  reproduced only so (tests/simulation/test_tables.py); the UARM's joints, with their
  +-120 deg limits, never need it.
- Slip: an engaged joint whose measured angle moved more than ``slip_threshold`` from where its
  brake engaged, or one the caller flags (the plant's ``PlantState.slipped``), gives one SLIP
  event per engagement. ``on_slip="report"`` goes on (the result is then known to be wrong:
  :attr:`PointToPoint.slipped`), ``"fail"`` turns to FAILED.

Joints are 0-based inside, 1-based in events and messages. SI units and radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.analysis.controllability import NotControllableError, require_controllable
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import GainSet
from uarm_ros.control.joint_control import ControlOutput, JointController, Precheck
from uarm_ros.control.laws import ControlLaw, TorqueLimiter
from uarm_ros.control.optimal_sequence import (
    ControlSequence,
    optimal_sequence,
    parse_sequence,
    phase_motions,
)
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION
from uarm_ros.control.trajectories import SetPoint, Trajectory
from uarm_ros.model import Arm, JointRoles, Motion, Strategy

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DEFAULT_LOCK_TOL = math.radians(0.02)
"""0.02 deg in rad: the criterion the tables of chapter 4 are consistent with (SEED-NOTES)."""
DEFAULT_SLIP_THRESHOLD = 0.003
"""rad: about two encoder counts (4096/rev), the plant's own slip threshold."""

Profile = Callable[[Motion, float, Array, Array], Trajectory]
"""``profile(motion, t0, q_start_c, q_goal_c) -> Trajectory`` of a phase's controlled joints."""


class PTPStatus(StrEnum):
    """Where the runner is: IDLE before the first cycle, RUNNING, DONE (every joint reached;
    it goes on holding), FAILED (a motion was refused or the caller aborted; safe state)."""

    IDLE = "idle"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


class PTPEventKind(StrEnum):
    PHASE_START = "phase_start"     # a phase (motion) begins; joint None
    PHASE_END = "phase_end"         # its passive joints are all locked
    LOCK = "lock"                   # a passive joint reached its set-point: brake engaged
    REACHED = "reached"             # an active joint reached its set-point (A phase)
    DONE = "done"                   # every joint reached
    REFUSED = "refused"             # a motion could not be computed/controlled: FAILED
    SLIP = "slip"                   # an engaged joint moved (measured or flagged)
    ABORTED = "aborted"             # the caller aborted the run: FAILED


@dataclass(frozen=True)
class PTPEvent:
    """One event: ``t`` (s), ``phase`` (0-based index into the sequence), ``joint`` (1-based
    or None), ``value`` (LOCK/REACHED: the error q^d - q in rad; SLIP: the displacement in
    rad; else nan) and a message a user can read."""

    kind: PTPEventKind
    t: float
    phase: int
    joint: int | None
    value: float
    message: str

    def __str__(self) -> str:
        return f"t={self.t:.4f} s phase {self.phase + 1}: {self.message}"


@dataclass(frozen=True)
class LockCriterion:
    """A joint has reached its set-point when |q^d - q| <= ``tol`` (rad) and |qd| <=
    ``velocity`` (rad/s; inf: no bound)."""

    tol: float = DEFAULT_LOCK_TOL
    velocity: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"lock tolerance: {self.tol!r} rad; must be a finite number > 0")
        if not self.velocity > 0:
            raise ValueError(f"lock velocity bound: {self.velocity!r} rad/s; must be > 0 "
                             "(inf for none)")

    def holds(self, error: float, velocity: float) -> bool:
        return abs(error) <= self.tol and abs(velocity) <= self.velocity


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
    events: tuple[PTPEvent, ...]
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


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class PointToPoint:
    """The P...P-(AP)-A point-to-point runner (see the module docstring).

    ``arm``: the controller's estimated model (``nominal.scaled(du)``, (B.1)); ``roles``: which
    joints are active; ``q_goal`` (n,) rad; ``gains``: the gains file (P1, P2... per P phase,
    AP, A; its ``torque_limit`` makes the limiter unless ``limiter`` is given);
    ``sequence``: "auto" (the optimal sequence of section 4.6 for q0 -> q_goal; needs ``q0``
    or is computed at the first cycle from the measured q), a string/list of 1-based joints
    such as "2,3,1", or a :class:`ControlSequence`; ``criterion``: when a joint has reached;
    ``ap_active``: the active joints (0-based) an AP phase controls (default the lowest);
    ``precheck``: the controllability test run before each P/AP motion (Theorems 4.2/4.3;
    None to skip); ``profile``: the reference of each phase (default the set-point).
    """

    def __init__(self, arm: Arm, roles: JointRoles, q_goal: ArrayLike, gains: GainSet, *,
                 sequence: str | Sequence[int] | ControlSequence = "auto",
                 q0: ArrayLike | None = None,
                 criterion: LockCriterion | None = None,
                 limiter: TorqueLimiter | None | Literal["gains"] = "gains",
                 ap_active: Sequence[int] | None = None,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 precheck: Precheck | None = require_controllable,
                 slip_threshold: float = DEFAULT_SLIP_THRESHOLD,
                 on_slip: Literal["report", "fail"] = "report",
                 wrap: Sequence[int] = (),
                 profile: Profile | None = None) -> None:
        if roles.n != arm.n:
            raise ValueError(f"roles {roles.label()} are for {roles.n} joints, the model "
                             f"{arm.name!r} has {arm.n}")
        self.arm, self.roles, self.gains = arm, roles, gains
        self.n = n = arm.n
        self.q_goal = _ro(self._vector(q_goal, "q_goal"))
        self.q0 = None if q0 is None else _ro(self._vector(q0, "q0"))
        self.criterion = criterion if criterion is not None else LockCriterion()
        if not (math.isfinite(slip_threshold) and slip_threshold > 0):
            raise ValueError(f"slip_threshold: {slip_threshold!r} rad; must be a finite number > 0")
        if on_slip not in ("report", "fail"):
            raise ValueError(f"on_slip: {on_slip!r}; allowed: 'report' or 'fail'")
        bad = [j for j in wrap if not (isinstance(j, int | np.integer) and 0 <= j < n)]
        if bad:
            raise ValueError(f"wrap: {list(wrap)}; expected 0-based joint indices in 0..{n - 1}")
        self.wrap = tuple(sorted({int(j) for j in wrap}))
        self._wrap_idx = np.asarray(self.wrap, dtype=np.intp)
        self.slip_threshold = float(slip_threshold)
        self.on_slip = on_slip
        self.limiter = gains.limiter(roles.n_a) if limiter == "gains" else limiter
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
        self.events: list[PTPEvent] = []
        self.reach_times: dict[int, float] = {}          # 0-based joint -> t (s)
        self.reach_errors: dict[int, float] = {}         # 0-based joint -> q^d - q at reach
        self.error: str | None = None                    # the FAILED reason
        self.ctl: JointController | None = None
        self._passive = list(roles.passive)
        self._pos = {j: k for k, j in enumerate(self._passive)}   # joint -> brake index
        self._engaged = [False] * roles.n_p
        self._brakes = _ro(np.zeros(roles.n_p, dtype=bool))
        self._q_lock = [0.0] * roles.n_p
        self._slip_seen = [False] * roles.n_p     # slipped at some time in this run
        self._slip_armed = [False] * roles.n_p    # engaged and not yet slipped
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
    def slipped(self) -> tuple[int, ...]:
        """Passive joints (1-based) whose brake slipped during this run."""
        return tuple(self._passive[k] + 1 for k, s in enumerate(self._slip_seen) if s)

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

    def start(self, t: float, q: ArrayLike) -> tuple[PTPEvent, ...]:
        """Begin at time ``t`` from the measured configuration ``q`` (the first :meth:`update`
        does it when not called). Returns the events of the start (PHASE_START, or REFUSED)."""
        if self.started:
            raise ValueError(f"start: the runner is already {self.status.value}")
        events: list[PTPEvent] = []
        self._start(float(t), self._vector(q, "q"), events)
        return self._emit(events)

    def _start(self, t: float, q: Array, events: list[PTPEvent]) -> None:
        self._t_last = t
        if self.sequence is None:
            self._plan(q)
        self.status = PTPStatus.RUNNING
        ql = q.tolist()
        for k, j in enumerate(self._passive):       # every brake holds until its phase
            self._engage(k, ql[j])
        self._begin(0, t, q, ql, events)

    def _engage(self, k: int, q_now: float) -> None:
        self._engaged[k] = True
        self._q_lock[k] = q_now
        self._slip_armed[k] = True

    # ------------------------------------------------------------------ phases
    def _begin(self, k: int, t: float, q: Array, ql: list[float], events: list[PTPEvent]) -> None:
        """Start phase k at (t, q): lock the group's joints already there, skip a phase with
        nothing left, switch the controller (which checks the motion at q)."""
        while True:
            self.phase = k
            motion = self.motions[k]
            law = self._laws[k]
            pending = [j for j in motion.unlocked if not self._is_reached(j, ql, None)]
            for j in motion.unlocked:
                if j not in pending:               # already at its set-point: lock it now
                    self._record_reach(j, t, ql, events, PTPEventKind.LOCK)
            if motion.strategy is not Strategy.A and not pending:
                events.append(PTPEvent(PTPEventKind.PHASE_END, t, k, None, math.nan,
                                       f"{motion.describe()}: nothing to do, its joints are at "
                                       "their set-points"))
                k += 1
                continue
            if pending and len(pending) < len(motion.unlocked):
                motion, law = self._rest_of_group(pending)
            break
        self._install(motion, law, t, q, ql, events)
        if self.status is PTPStatus.FAILED:
            return
        self._pending = list(motion.unlocked)
        if motion.strategy is Strategy.A:
            self._to_reach = [j for j in self.roles.active if j not in self.reach_times]

    def _rest_of_group(self, pending: list[int]) -> tuple[Motion, ControlLaw]:
        """The AP motion controlling the passive joints of a group not yet locked."""
        k = self.roles.n_a - len(pending)
        ap = self.ap_active
        extra = ap if ap is not None and len(ap) == k else tuple(self.roles.active[:k])
        motion = self.roles.motion(controlled=extra + tuple(pending))
        return motion, self.gains.law(motion)

    def _install(self, motion: Motion, law: ControlLaw, t: float, q: Array, ql: list[float],
                 events: list[PTPEvent]) -> None:
        for j in motion.unlocked:
            self._engaged[self._pos[j]] = False
        for j in motion.locked:
            k = self._pos[j]
            if not self._engaged[k]:
                self._engage(k, ql[j])
        self._brakes = _ro(np.array(self._engaged, dtype=bool))
        try:
            if self.ctl is None:
                self.ctl = JointController(self.arm, motion, law, self.limiter,
                                           max_condition=self.max_condition,
                                           precheck=self.precheck, q=q)
            else:
                self.ctl.switch(motion, law, q=q)
        except (ControlError, NotControllableError, GainsError) as exc:
            self._fail(PTPEventKind.REFUSED, t, f"{motion.describe()} refused: {exc}", events)
            return
        c = list(motion.controlled)
        goal = self.q_goal[c]
        self._ref = self.profile(motion, t, q[c], goal)
        events.append(PTPEvent(PTPEventKind.PHASE_START, t, self.phase, None, math.nan,
                               f"{motion.describe()} starts"))

    def _is_reached(self, j: int, ql: list[float], qdl: list[float] | None) -> bool:
        e = self._goal[j] - ql[j]
        return self.criterion.holds(e, 0.0 if qdl is None else qdl[j])

    def _record_reach(self, j: int, t: float, ql: list[float], events: list[PTPEvent],
                      kind: PTPEventKind) -> None:
        e = self._goal[j] - ql[j]
        self.reach_times[j] = t
        self.reach_errors[j] = e
        what = "locked" if kind is PTPEventKind.LOCK else "reached"
        events.append(PTPEvent(kind, t, self.phase, j + 1, e,
                               f"joint {j + 1} {what}: error {math.degrees(e):+.4f} deg"))
        if kind is PTPEventKind.LOCK:
            self._engage(self._pos[j], ql[j])

    def _fail(self, kind: PTPEventKind, t: float, message: str, events: list[PTPEvent]) -> None:
        self.status = PTPStatus.FAILED
        self.error = message
        events.append(PTPEvent(kind, t, self.phase, None, math.nan, message))
        self._engaged = [True] * self.roles.n_p
        self._brakes = _ro(np.ones(self.roles.n_p, dtype=bool))

    def abort(self, t: float, reason: str = "aborted by the caller") -> tuple[PTPEvent, ...]:
        """Stop now: FAILED, safe state from the next cycle on."""
        events: list[PTPEvent] = []
        if self.status is not PTPStatus.FAILED:
            self._fail(PTPEventKind.ABORTED, float(t), reason, events)
        return self._emit(events)

    def _emit(self, events: list[PTPEvent]) -> tuple[PTPEvent, ...]:
        if not events:
            return ()
        self.events.extend(events)
        return tuple(events)

    # ------------------------------------------------------------------ the cycle
    def update(self, t: float, q: ArrayLike, qd: ArrayLike,
               slipped: ArrayLike | None = None) -> PTPCommand:
        """One control cycle at time ``t`` with the measured ``q``, ``qd`` (n,) and, optionally,
        the plant's slip flags (n_p,) in ``roles.passive`` order. Returns the command."""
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
        events: list[PTPEvent] = []
        if self.status is PTPStatus.IDLE:
            self._start(t, self._vector(q_, "q"), events)
        self._t_last = t
        if self.status is PTPStatus.FAILED:
            return self._safe(events)
        ql = q_.tolist()
        self._check_slip(t, ql, slipped, events)
        if self.status is PTPStatus.FAILED:
            return self._safe(events)
        if self._pending:
            qdl = qd_.tolist()
            newly = [j for j in self._pending if self._is_reached(j, ql, qdl)]
            if newly:
                for j in newly:
                    self._record_reach(j, t, ql, events, PTPEventKind.LOCK)
                    self._pending.remove(j)
                self._brakes = _ro(np.array(self._engaged, dtype=bool))
                motion = self.motions[self.phase]
                if not self._pending:
                    events.append(PTPEvent(PTPEventKind.PHASE_END, t, self.phase, None,
                                           math.nan, f"{motion.describe()} ends"))
                    self._begin(self.phase + 1, t, q_, ql, events)
                else:                               # part of a group locked: the rest by AP
                    rest, law = self._rest_of_group(self._pending)
                    self._install(rest, law, t, q_, ql, events)
                if self.status is PTPStatus.FAILED:
                    return self._safe(events)
        if self._to_reach:
            qdl = qd_.tolist()
            for j in [j for j in self._to_reach if self._is_reached(j, ql, qdl)]:
                self._record_reach(j, t, ql, events, PTPEventKind.REACHED)
                self._to_reach.remove(j)
            if not self._to_reach and self.status is PTPStatus.RUNNING and \
                    len(self.reach_times) == self.n:
                self.status = PTPStatus.DONE
                events.append(PTPEvent(PTPEventKind.DONE, t, self.phase, None, math.nan,
                                       "every joint has reached its set-point"))
        ctl = self.ctl
        assert ctl is not None and self._ref is not None
        try:
            out = ctl.compute(t, q_, qd_, self._ref.sample(t))
        except ControlError as exc:
            self._fail(PTPEventKind.REFUSED, t, f"{ctl.motion.describe()} refused: {exc}", events)
            return self._safe(events)
        return PTPCommand(out.tau, self._brakes, ctl.motion, out.strategy, self.phase,
                          out.rho_tau, self.status, self._emit(events), out)

    def _check_slip(self, t: float, ql: list[float], slipped: ArrayLike | None,
                    events: list[PTPEvent]) -> None:
        flags = None
        if slipped is not None:
            flags = slipped.tolist() if isinstance(slipped, np.ndarray) else list(slipped)  # type: ignore[arg-type]
            if len(flags) != self.roles.n_p:
                raise ValueError(f"slipped: expected {self.roles.n_p} flag(s), one per passive "
                                 f"joint {self.roles.passive_joints}, got {flags}")
        threshold = self.slip_threshold
        for k, j in enumerate(self._passive):
            if not (self._engaged[k] and self._slip_armed[k]):
                continue
            disp = ql[j] - self._q_lock[k]
            if abs(disp) > threshold or (flags is not None and flags[k]):
                self._slip_seen[k] = True
                self._slip_armed[k] = False
                how = "measured" if abs(disp) > threshold else "reported by the plant"
                msg = (f"joint {j + 1} slipped: its brake is engaged but it moved "
                       f"{math.degrees(disp):+.4f} deg ({how}); the brake cannot hold the "
                       "load of this motion")
                events.append(PTPEvent(PTPEventKind.SLIP, t, self.phase, j + 1, disp, msg))
                if self.on_slip == "fail":
                    self._fail(PTPEventKind.REFUSED, t, msg, events)
                    return

    def _safe(self, events: list[PTPEvent]) -> PTPCommand:
        motion = self.motion if self.motion is not None else self.motions[self.phase]
        return PTPCommand(self._safe_tau, self._brakes, motion, motion.strategy, self.phase,
                          math.nan, self.status, self._emit(events), None)
