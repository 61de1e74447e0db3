"""A guard before every motion that leaves joints uncontrolled (section 5.2, issue 9).

Section 5.2 characterises the constrained configuration space "so that we can check for
collisions or out-of-range conditions *before commanding the manipulator to execute any
motion*". During a P or AP motion the remaining joints are not controlled: they go where the
dynamics take them. Before such a motion starts the guard predicts where, and refuses what
would leave the allowed space.

Prediction (:func:`predict_ptp`): a rollout of the same controller -- the
:class:`~uarm_ros.control.goals.PointToPoint` runner with the same gains, sequence and lock
criterion -- on the model: the controller's arm, every ``dt`` (5 ms) a control cycle and one
classical RK4 step of the model's dynamics with that torque held (unlocked passive joints
free, locked ones held; a brake engaging on a moving joint is an impulse that stops it,
the rest of the arm reacting). The rollout stops once the final A motion has brought every
active joint within 0.5 deg of its goal at under 1 deg/s (or the runner is done): from there
every joint is controlled and held. The final A motion is rolled out, not taken as the
straight segment to the goal: a VSC saturated by the torque limit overshoots (stiff gains,
P = 300, limited to 8 N m: a 180 deg motion of joint 1 overshot by 30 deg into the power cut
on the plant). The CCS surfaces of chapter 5 do not apply to these motions: (5.4) needs slow
motions (|S| small), and a VSC set-point motion runs at 30-50 deg/s.

Friction (``friction``, a :class:`~uarm_ros.model.arm.Friction` the guard assumes the arm
has; default none). It matters: a passive joint's bearing drag takes momentum out of the
passive rows of (3.7) that the controller cannot put back (it controls the passive joint, not
the momentum), so the active joint ends a P motion still turning at p / M_ua and drifts until
the brake locks. On the "uarm" plant (0.001 N m of drag) that is 3-10 deg/s at the end of each
P motion, and the active joint went up to 32 deg beyond the frictionless prediction
(tests/control/test_guard.py). With the friction assumed in the model, Coulomb friction as
F tanh(qd / 5 mrad/s), the rollout follows the plant within 4 deg on the same motions. The
simulation passes the plant's own friction (:func:`uarm_ros.simulation.run.plant_friction`);
the graph should pass the friction it assumes for the hardware.

Allowed space (:class:`AllowedSpace`): every joint inside its limits (arm.limits: the power
range of an active joint, the limiters of a passive one) less a margin (:class:`GuardMargins`:
5 deg for active joints, whose excursion is uncontrolled; 1 deg for passive ones, controlled
to their set-points), the bounds widened to the motion's own start and goal when those lie in
the margin; and, where obstacles are given, no link within ``clearance`` (1 cm) of one. The
margins cover what the model does not: encoder quantisation, stiction, a friction that is not
the one assumed. Measured (tests/control/test_guard.py): on the "uarm" plant with encoders
the active joint's excursion stayed within 4 deg of the prediction; with twice the friction
of the prediction it went up to 25 deg beyond it, so a guard for such an arm must be told
its friction (or given a margin that large).

Sequences (:func:`guarded_ptp`): the control sequences of section 4.6 in increasing cost
(4.42) are predicted one after the other and the first whose prediction reaches the goal
inside the allowed space is chosen. When none does, the planner of chapter 5 plans with the
joint limits less the margins as configuration-space bounds (fewest switches, via points);
its steps are executed from rest to rest at speeds that keep the sensitivity small
(:func:`~uarm_ros.planning.execution_steps`), so they follow the planned surfaces. When that
fails too, :class:`MotionRefused` says why, naming the joint, its limit and the predicted
excursion, and what would work: for an arm whose first joint is active, P motions do not
depend on q1 (M does not), so turning joint 1 first moves the whole excursion; when the
excursion fits the range, the refusal proposes that via point (``seq(ptp(via), ptp(goal))``).

Motors and brakes: a ptp's rollout clips the active joints' torques to ``torque_limit`` as
the limiter and the saturated motor do; a move's or a plan's steps have durations, and a step
whose inverse dynamics along its prediction needs more than the limit is refused with a
duration that works (:func:`check_torque`). An engaged brake holds ``brake_torque`` (the
FB-22's 5.65 N m, less than the motor's 15): a fast motion of the active joints swings the
braked links, whose brakes must hold the locked rows of (3.1), M_la qdd_a + b_l. A ptp's
rollout computes that every cycle and a sequence that needs more
than :data:`BRAKE_SHARE` of it is not chosen; a step's is checked along its path
(:func:`check_brakes`) and refused with a longer duration. Measured on the "uarm" plant: a
move predicted at 5.5 N m slipped 0.17 deg, one at 4.55 N m did not; stiff gains (VSC P =
300) slipped joint 2 by 63.6 deg in an A motion that the guard now replaces by a plan.

A plan's own steps (the ``plan`` command) are predicted the same way by
:func:`predict_steps`. Everything happens before the first torque: the guard only reads the
model. SI units and radians inside; joints 1-based in messages.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.errors import ControlError
from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals.criterion import RestCriterion
from uarm_ros.control.goals.sequential import PointToPoint, PTPStatus
from uarm_ros.control.optimal_sequence import ControlSequence, optimal_sequence, parse_sequence
from uarm_ros.model import Arm, JointRoles, Strategy
from uarm_ros.model.arm import Friction
from uarm_ros.planning.errors import NoPathError, PlanningError
from uarm_ros.planning.execution import ExecutionStep, execute, execution_steps, ideal_runner
from uarm_ros.planning.obstacles import (
    Obstacles,
    configurations_collide,
    link_points,
    segments_hit,
)
from uarm_ros.planning.planner import Plan, plan_path
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

DEFAULT_DT = 5e-3
"""s: the rollout's control cycle and RK4 step (the Example 4.3 paths agree with the 1 ms
MuJoCo simulation within 0.15 deg; tests/control/test_guard.py)."""
DEFAULT_MAX_TIME = 30.0
"""s of model time: a rollout that has not reached the final A motion by then is refused."""
FRICTION_SPEED = 0.005
"""rad/s: the model's Coulomb friction is F tanh(qd / FRICTION_SPEED) (smooth, so RK4 works)."""
PLAN_RESOLUTION = math.radians(10.0)
"""rad: the planner's grid in the fallback (its ends are refined exactly)."""
BRAKE_SHARE = 0.8
"""The share of an engaged brake's rated torque a predicted hold may need: the rest covers
what the model does not (du, the friction assumed, the rollout's 5 ms step)."""
_A_NEAR = math.radians(0.5)   # rad: the final A motion is rolled out until every active
_A_SLOW = math.radians(1.0)   # joint is this near its goal and this slow (rad/s), or done
_PLAN_TRIES = 3   # plans with narrower bounds when a plan's prediction leaves the space
_PLAN_SAMPLES = 50   # ideal closed-loop samples per plan step
_RUNAWAY = 2.0 * math.pi   # rad from the start: a prediction past this has run away
_A_SPEED = math.radians(20.0)   # rad/s: a plan's closing A step (execution_steps' a_speed)
_VIA_SPARE = math.radians(1.0)  # rad: a proposed via point keeps the excursion this far inside


class MotionRefused(ControlError):
    """The guard refuses a motion before it starts: ``reason`` says why (joint, limit,
    predicted excursion), ``predictions`` are what was tried, ``via`` (rad) a configuration
    that would work as a via point (``seq(ptp(via), ptp(goal))``), or None."""

    def __init__(self, reason: str, predictions: Sequence[Prediction] = (),
                 via: Array | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.predictions = tuple(predictions)
        self.via = via

    def __reduce__(self) -> tuple[type, tuple[str, tuple[()], Array | None]]:
        # across a process (the planning worker): the reason and the via point, not the
        # predictions (megabytes of samples nobody on the other side reads)
        return (MotionRefused, (self.reason, (), self.via))


@dataclass(frozen=True)
class GuardMargins:
    """How far the guard keeps a predicted path from the limits (module docstring).

    ``power_range`` (rad): from an active joint's limits; ``limits`` (rad): from a passive
    joint's; ``clearance`` (m): from the obstacles, added to their file's link radius."""

    power_range: float = math.radians(5.0)
    limits: float = math.radians(1.0)
    clearance: float = 0.01

    def __post_init__(self) -> None:
        for name in ("power_range", "limits", "clearance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"guard margin {name}: {v!r}; must be a finite number >= 0")


@dataclass(frozen=True)
class Violation:
    """Where a predicted path leaves the allowed space.

    ``kind``: "power range" (an active joint), "limits" (a passive joint) or "obstacle";
    ``joint`` 1-based (the link for an obstacle); ``limit`` the joint's own limit and
    ``allowed`` the bound the guard enforces on that side (rad, nan for an obstacle);
    ``extreme`` the predicted excursion beyond it (rad; the configuration's angle of that joint
    for an obstacle); ``t`` (s) and ``phase`` (0-based) when it first leaves; ``message``."""

    kind: Literal["power range", "limits", "obstacle"]
    joint: int
    limit: float
    allowed: float
    extreme: float
    t: float
    phase: int
    message: str

    @property
    def excess(self) -> float:
        """rad beyond the allowed bound (0 for an obstacle)."""
        if self.kind == "obstacle":
            return 0.0
        if not math.isfinite(self.extreme):          # a diverged prediction: beyond any bound
            return math.inf
        return abs(self.extreme - self.allowed)


@dataclass(frozen=True, eq=False)
class Prediction:
    """A predicted motion: ``label`` ("{3,2,1}" or "plan"), its ``sequence`` (None for a
    plan), samples ``t`` (N,) s, ``q`` (N, n) rad, ``phase`` (N,) 0-based; ``reached``: the
    model reaches the goal (else ``error`` says why); ``violation``: where it leaves the
    allowed space (None: it does not, or it was not checked yet); ``motions`` names the
    phases."""

    label: str
    sequence: ControlSequence | None
    t: Array
    q: Array
    phase: NDArray[np.intp]
    reached: bool
    error: str | None = None
    violation: Violation | None = None
    motions: tuple[str, ...] = ()       # what each phase is (Motion.describe())

    @property
    def ok(self) -> bool:
        return self.reached and self.violation is None

    def extremes(self) -> Array:
        """(n, 2) the smallest and largest predicted angle of every joint (rad)."""
        return np.stack([self.q.min(axis=0), self.q.max(axis=0)], axis=1)

    def describe(self) -> str:
        if not self.reached:
            return f"{self.label}: {self.error}"
        if self.violation is not None:
            return f"{self.label}: {self.violation.message}"
        ext = rad_to_deg(self.extremes())
        span = ", ".join(f"joint {j + 1} [{lo:+.1f}, {hi:+.1f}]" for j, (lo, hi) in enumerate(ext))
        return f"{self.label}: inside the allowed space ({span} deg)"


@dataclass(frozen=True, eq=False)
class GuardedPtp:
    """What the drivers run: ``kind`` "sequence" (the PTP runner with ``sequence``) or "plan"
    (``steps`` of ``plan``, executed from rest to rest); ``predictions`` tried, the chosen
    one last; ``message`` says which happened and why."""

    kind: Literal["sequence", "plan"]
    sequence: ControlSequence | None
    plan: Plan | None
    steps: tuple[ExecutionStep, ...]
    predictions: tuple[Prediction, ...]
    message: str

    @property
    def chosen(self) -> Prediction:
        return self.predictions[-1]


def _deg(q: ArrayLike) -> str:
    values = np.round(rad_to_deg(np.asarray(q, dtype=float).tolist()), 2).tolist()
    return "[" + ", ".join(f"{v:g}" for v in values) + "] deg"


# ------------------------------------------------------------------ the allowed space
class AllowedSpace:
    """Joint ranges (limits less the margins, widened to ``q0`` and ``q_goal``) and obstacles
    (with the clearance) that a predicted path must stay in (module docstring)."""

    def __init__(self, arm: Arm, roles: JointRoles, margins: GuardMargins | None = None,
                 obstacles: Obstacles | None = None, q0: ArrayLike | None = None,
                 q_goal: ArrayLike | None = None) -> None:
        self.arm, self.roles = arm, roles
        self.margins = m = margins if margins is not None else GuardMargins()
        n = arm.n
        self.limit = np.full((n, 2), [-math.inf, math.inf])
        if arm.limits is not None:
            for j, lim in enumerate(arm.limits):
                if lim is not None:
                    self.limit[j] = lim
        margin = np.array([m.power_range if j in roles.active else m.limits for j in range(n)])
        lo = self.limit[:, 0] + margin
        hi = self.limit[:, 1] - margin
        for q in (q0, q_goal):
            if q is not None:
                qa = np.asarray(q, dtype=float)
                lo = np.minimum(lo, qa)
                hi = np.maximum(hi, qa)
        self.bounds = np.stack([lo, hi], axis=1)
        self.obstacles = None if obstacles is None or len(obstacles) == 0 else \
            obstacles.with_radius(obstacles.link_radius + m.clearance)

    def outside_limits(self, q: ArrayLike, what: str) -> str | None:
        """Why ``q`` itself is not a configuration to move from or to (None if it is)."""
        qa = np.asarray(q, dtype=float)
        for j in range(self.arm.n):
            lo, hi = self.limit[j]
            if not lo - 1e-12 <= qa[j] <= hi + 1e-12:
                rng = "power range" if j in self.roles.active else "limits"
                return (f"{what} {_deg(qa)}: joint {j + 1} at {math.degrees(qa[j]):+.2f} deg is "
                        f"outside its {rng} [{math.degrees(lo):+g}, {math.degrees(hi):+g}] deg")
        if self.obstacles is not None and configurations_collide(self.arm, self.obstacles,
                                                                 qa[None, :])[0]:
            return f"{what} {_deg(qa)} is within {self.margins.clearance:g} m of an obstacle"
        return None

    def check(self, p: Prediction) -> Violation | None:
        """The worst violation of the path ``p`` (the largest excursion beyond a bound; an
        obstacle contact if there is none), or None."""
        q, lo, hi, motions = p.q, self.bounds[:, 0], self.bounds[:, 1], p.motions
        bad_rows = ~np.isfinite(q).all(axis=1)
        if bad_rows.any():                  # the rollout diverged: never an allowed path
            i = int(np.argmax(bad_rows))
            j = int(np.argmax(~np.isfinite(q[i])))
            ph = int(p.phase[i])
            where = f" ({motions[ph]})" if ph < len(motions) else ""
            side = 1
            return Violation("power range" if j in self.roles.active else "limits", j + 1,
                             float(self.limit[j, side]), float(self.bounds[j, side]), math.nan,
                             float(p.t[i]), ph, f"the predicted motion diverges: joint {j + 1} "
                             f"is not finite from t = {float(p.t[i]):.2f} s in phase {ph + 1}"
                             f"{where}")
        worst: Violation | None = None
        for j in range(self.arm.n):
            for side, bad in ((0, q[:, j] < lo[j] - 1e-12), (1, q[:, j] > hi[j] + 1e-12)):
                if not bad.any():
                    continue
                i = int(np.argmax(bad))
                extreme = float(q[:, j].min() if side == 0 else q[:, j].max())
                allowed = float(self.bounds[j, side])
                limit = float(self.limit[j, side])
                if worst is not None and abs(extreme - allowed) <= worst.excess:
                    continue
                active = j in self.roles.active
                kind: Literal["power range", "limits"] = "power range" if active else "limits"
                margin = self.margins.power_range if active else self.margins.limits
                ph = int(p.phase[i])
                where = f" ({motions[ph]})" if ph < len(motions) else ""
                lo_l, hi_l = (math.degrees(v) for v in self.limit[j])
                msg = (f"joint {j + 1} would reach {math.degrees(extreme):+.2f} deg in phase "
                       f"{ph + 1}{where}, {math.degrees(abs(extreme - allowed)):.2f} deg beyond "
                       f"{math.degrees(allowed):+.2f} deg: its {kind} [{lo_l:+g}, {hi_l:+g}] deg "
                       f"less the guard's {math.degrees(margin):g} deg margin")
                worst = Violation(kind, j + 1, limit, allowed, extreme, float(p.t[i]), ph, msg)
        if worst is not None or self.obstacles is None:
            return worst
        hit = configurations_collide(self.arm, self.obstacles, q)
        if not hit.any():
            return None
        i = int(np.argmax(hit))
        link = _touching_link(self.arm, self.obstacles, q[i])
        ph = int(p.phase[i])
        where = f" ({motions[ph]})" if ph < len(motions) else ""
        msg = (f"link {link} would come within {self.margins.clearance:g} m of an obstacle at "
               f"{_deg(q[i])} in phase {ph + 1}{where}")
        return Violation("obstacle", link, math.nan, math.nan, float(q[i, link - 1]),
                         float(p.t[i]), ph, msg)


def _touching_link(arm: Arm, obstacles: Obstacles, q: Array) -> int:
    """The first link (1-based) within the obstacles' radius at q."""
    pts = link_points(arm, q[None, :])[0]
    hits = segments_hit(pts[:-1], pts[1:], obstacles)
    rows = np.flatnonzero(np.any(hits, axis=1))
    return int(rows[0]) + 1 if len(rows) else 1


# ------------------------------------------------------------------ the rollout
class _Dynamics:
    """qdd of the model with the unlocked joints free and the locked ones held, plus the
    assumed friction (module docstring)."""

    def __init__(self, arm: Arm, friction: Friction | None) -> None:
        self.arm = arm
        self.n = arm.n
        if friction is None or friction.is_zero:
            self.fc = self.fv = None
        else:
            if len(friction.coulomb) != arm.n:
                raise ValueError(f"friction: {len(friction.coulomb)} joints given, the arm has "
                                 f"{arm.n}")
            self.fc = np.asarray(friction.coulomb, dtype=float)
            self.fv = np.asarray(friction.viscous, dtype=float)
        self.free = np.arange(arm.n)
        self.locked: list[int] = []
        self._grid = np.ix_(self.free, self.free)
        self._M: Array = np.zeros((0, 0))    # the last accel's M and rhs, and step's first
        self._rhs: Array = np.zeros(0)
        self._first: tuple[Array, Array, Array] = (self._M, self._rhs, self._rhs)

    def hold(self, locked: list[int], q: Array, qd: Array) -> Array:
        """Lock ``locked`` from now on; returns qd after the impulse of the newly engaged
        brakes (the generalised impulse on the locked rows that zeroes their speeds)."""
        self.free = f = np.array([j for j in range(self.n) if j not in locked], dtype=np.intp)
        self.locked = sorted(locked)
        self._grid = np.ix_(f, f)
        moving = [j for j in locked if qd[j] != 0.0]
        if not moving:
            return qd
        Minv = np.linalg.inv(self.arm.inertia(q))
        lam = np.linalg.solve(Minv[np.ix_(moving, moving)], qd[moving])
        out = qd - Minv[:, moving] @ lam
        out[locked] = 0.0
        return out

    def accel(self, q: Array, qd: Array, tau: Array) -> Array:
        arm, f = self.arm, self.free
        M = arm.inertia(q)
        rhs = tau - arm.bias(q, qd)
        if self.fc is not None and self.fv is not None:
            rhs -= self.fc * np.tanh(qd / FRICTION_SPEED) + self.fv * qd
        self._M, self._rhs = M, rhs
        a = np.zeros(self.n)
        if len(f) == 2:                      # the usual case (one active, one unlocked)
            i, j = f.tolist()
            m11, m12, m22 = M[i, i], M[i, j], M[j, j]
            r1, r2 = rhs[i], rhs[j]
            det = m11 * m22 - m12 * m12
            a[i] = (m22 * r1 - m12 * r2) / det
            a[j] = (m11 * r2 - m12 * r1) / det
        else:
            a[f] = np.linalg.solve(M[self._grid], rhs[f])
        return a

    def holding(self) -> tuple[int, float]:
        """At the start of the last :meth:`step`: the locked joint whose brake had to hold
        the most torque, and that torque (N m; (-1, 0) when none is locked): the locked
        rows of M qdd = tau - b with the free joints' qdd and the locked ones' zero."""
        locked = self.locked
        if not locked:
            return -1, 0.0
        M, rhs, a = self._first
        hold = M[locked] @ a - rhs[locked]
        i = int(np.argmax(np.abs(hold)))
        return locked[i], float(abs(hold[i]))

    def step(self, q: Array, qd: Array, tau: Array, h: float) -> tuple[Array, Array]:
        """One classical RK4 step of h with tau held."""
        acc = self.accel
        a1 = acc(q, qd, tau)
        self._first = (self._M, self._rhs, a1)
        v2 = qd + 0.5 * h * a1
        a2 = acc(q + 0.5 * h * qd, v2, tau)
        v3 = qd + 0.5 * h * a2
        a3 = acc(q + 0.5 * h * v2, v3, tau)
        v4 = qd + h * a3
        a4 = acc(q + h * v3, v4, tau)
        return (q + h / 6.0 * (qd + 2.0 * v2 + 2.0 * v3 + v4),
                qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))


def predict_ptp(arm: Arm, roles: JointRoles, q0: ArrayLike, q_goal: ArrayLike, gains: GainSet,
                *, sequence: str | Sequence[int] | ControlSequence = "auto",
                criterion: RestCriterion | None = None, friction: Friction | None = None,
                ap_active: Sequence[int] | None = None, dt: float = DEFAULT_DT,
                max_time: float = DEFAULT_MAX_TIME,
                torque_limit: ArrayLike | None = None,
                brake_torque: float | None = None) -> Prediction:
    """The rollout of the PTP motion q0 -> q_goal (rad) on the model (module docstring):
    the runner of :mod:`uarm_ros.control.goals.sequential` with these gains, sequence, criterion and
    ``ap_active`` on ``arm`` (the controller's model) with the assumed ``friction``, from
    rest; ``torque_limit`` (N m, one or one per active joint; None: none): the active joints'
    torques clipped to it, as the controller's torque limiter and the saturated motor do (a
    set-point motion has no duration to refuse: a saturated VSC is slower and swings the
    uncontrolled joints differently, and the rollout must show that); ``brake_torque`` (N m;
    None: brakes hold anything): a cycle whose engaged brake must hold more than
    :data:`BRAKE_SHARE` of it (the brake would slip: the joint moves although locked) ends
    the prediction unreached, saying so. The prediction's
    ``violation`` is not set (see :class:`AllowedSpace`)."""
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(max_time) and max_time > 0):
        raise ValueError(f"dt {dt!r} s and max_time {max_time!r} s must be finite numbers > 0")
    lim = None if torque_limit is None else _torque_limits(roles, torque_limit)
    if brake_torque is not None and not (math.isfinite(brake_torque) and brake_torque > 0):
        raise ValueError(f"brake_torque: {brake_torque!r} N m; must be a finite number > 0 "
                         "(None: brakes hold anything)")
    hold_lim = None if brake_torque is None else BRAKE_SHARE * brake_torque
    final_a = False                     # the final A motion has begun
    q = np.array(q0, dtype=float)
    q0_ = q.copy()
    goal = np.asarray(q_goal, dtype=float)
    runner = PointToPoint(arm, roles, goal, gains, sequence=sequence, q0=q, criterion=criterion,
                          ap_active=ap_active)
    assert runner.sequence is not None
    seq = runner.sequence
    label = seq.label()
    last = len(runner.motions) - 1
    dyn = _Dynamics(arm, friction)
    passive = list(roles.passive)
    active = list(roles.active)
    qd = np.zeros(arm.n)
    ts, qs, phases = [0.0], [q.copy()], [0]
    locked: list[int] | None = None
    t = 0.0
    reached, error = False, None
    steps = int(math.ceil(max_time / dt))
    for k in range(steps + 1):
        t = k * dt
        cmd = runner.update(t, q, qd)
        if runner.status is PTPStatus.FAILED:
            error = f"the controller refused the motion on the model: {runner.error}"
            break
        if final_a and (runner.status is PTPStatus.DONE or k == steps or (
                np.all(np.abs(goal[active] - q[active]) <= _A_NEAR) and
                np.all(np.abs(qd[active]) <= _A_SLOW))):
            break
        if not final_a and cmd.strategy is Strategy.A and cmd.phase == last:
            final_a = reached = True
        if k == steps:
            error = (f"the model has not reached the final A motion after {max_time:g} s "
                     f"(phase {cmd.phase + 1} of {last + 1}): the motion does not converge")
            break
        now = [j for b, j in zip(cmd.brakes.tolist(), passive, strict=True) if b]
        if now != locked:
            qd = dyn.hold(now, q, qd)
            locked = now
        tau = cmd.tau
        if lim is not None:
            tau = tau.copy()
            tau[active] = np.clip(tau[active], -lim, lim)
        q1, qd1 = dyn.step(q, qd, tau, dt)
        if hold_lim is not None and now:
            j, need = dyn.holding()
            if need > hold_lim:
                assert brake_torque is not None
                reached = False
                error = (f"joint {j + 1}'s brake would slip: holding it needs {need:.3g} N m "
                         f"at t = {t:.3f} s (phase {cmd.phase + 1}, "
                         f"{runner.motions[cmd.phase].describe()}), beyond "
                         f"{BRAKE_SHARE:.0%} of the {brake_torque:.3g} N m it holds: the "
                         "controller's gains ask more torque than the locked joints can take")
                break
        q, qd = q1, qd1
        turned = np.abs(q - q0_) > _RUNAWAY
        if turned.any() or not np.all(np.isfinite(qd)):
            j = int(np.argmax(turned)) if turned.any() else int(np.argmax(~np.isfinite(qd)))
            error = (f"the predicted motion runs away: joint {j + 1} turns more than a full "
                     f"turn from its start by t = {t + dt:.2f} s (phase {cmd.phase + 1}, "
                     f"{runner.motions[cmd.phase].describe()})")
            break
        ts.append(t + dt)
        qs.append(q.copy())
        phases.append(cmd.phase)
    if reached:                         # the path ends at the goal (the last bit is the hold)
        end = qs[-1].copy()
        end[active] = goal[active]
        ts.append(ts[-1] + dt)
        qs.append(end)
        phases.append(last)
    return Prediction(label, seq, np.array(ts), np.array(qs), np.array(phases, dtype=np.intp),
                      reached, error, motions=tuple(m.describe() for m in runner.motions))


def predict_steps(arm: Arm, steps: Sequence[ExecutionStep], q0: ArrayLike,
                  friction: Friction | None = None) -> Prediction:
    """The prediction of execution steps (a plan's, :func:`~uarm_ros.planning.execution_steps`)
    from rest at q0: the ideal closed loop (:func:`~uarm_ros.planning.ideal_runner`: the
    controlled joints on their quintics, the rest by the dynamics) on the model with the
    assumed friction, which takes the passive rows' momentum that the surfaces of (5.4) keep.
    ``phase`` is the step index; check it with :meth:`AllowedSpace.check`."""
    runner = ideal_runner(_with_friction(arm, friction), samples_per_step=_PLAN_SAMPLES)
    ex = execute(steps, runner, np.asarray(q0, dtype=float))
    return Prediction("plan", None, ex.t, ex.q, ex.step_index, ex.completed, ex.error,
                      motions=tuple(f"step {k + 1}: {st.motion.describe()}"
                                    for k, st in enumerate(steps)))


def _joint_torques(arm: Arm, p: Prediction, friction: Friction | None) -> Array:
    """(N, n) N m: tau = M(q) qdd + b(q, qd) of (3.1) along a steps prediction's samples
    (the arm with the assumed friction), qd and qdd by central differences within each step
    (the arm is at rest between steps): the motors' torques at the active joints, the
    brakes' at the locked ones, zero at the free passive ones."""
    model = _with_friction(arm, friction)
    out = np.zeros((len(p.t), arm.n))
    for k in np.unique(p.phase):
        idx = np.flatnonzero(p.phase == k)
        t = p.t[idx]
        if len(idx) < 3 or not np.all(np.diff(t) > 0):
            continue
        qd = np.gradient(p.q[idx], t, axis=0)
        qdd = np.gradient(qd, t, axis=0)
        for i, j in enumerate(idx):
            out[j] = model.inertia(p.q[j]) @ qdd[i] + model.bias(p.q[j], qd[i])
    return out


def required_torque(arm: Arm, roles: JointRoles, p: Prediction,
                    friction: Friction | None = None) -> Array:
    """(N, n_a) N m: the active joints' torques a steps prediction needs (the inverse
    dynamics along it, :func:`_joint_torques`)."""
    return _joint_torques(arm, p, friction)[:, list(roles.active)]


def check_brakes(arm: Arm, roles: JointRoles, steps: Sequence[ExecutionStep], p: Prediction,
                 brake_torque: float, friction: Friction | None = None,
                 what: str = "the motion") -> None:
    """MotionRefused when a step's engaged brake must hold more than :data:`BRAKE_SHARE`
    of ``brake_torque`` (N m) along the predicted steps: it would slip (a fast move of an
    active joint swings the braked links hard). Longer durations need less (1/s^2)."""
    tau = _joint_torques(arm, p, friction)
    worst: tuple[float, int, int] | None = None
    for k, st in enumerate(steps):
        locked = [j for j in roles.passive if j not in st.motion.unlocked]
        rows = np.flatnonzero(p.phase == k)
        if not locked or rows.size == 0:
            continue
        hold = np.abs(tau[np.ix_(rows, np.array(locked, dtype=np.intp))])
        r, c = np.unravel_index(int(np.argmax(hold)), hold.shape)
        if worst is None or hold[r, c] > worst[0]:
            worst = (float(hold[r, c]), int(rows[r]), locked[int(c)])
    limit = BRAKE_SHARE * brake_torque
    if worst is None or worst[0] <= limit:
        return
    need, row, j = worst
    step = steps[int(p.phase[row])]
    slower = math.sqrt(need / limit)
    raise MotionRefused(
        f"{what}: joint {j + 1}'s brake would slip: holding it needs {need:.3g} N m (t = "
        f"{p.t[row]:.3f} s), beyond {BRAKE_SHARE:.0%} of the {brake_torque:.3g} N m it holds; "
        f"a duration of about {step.duration * slower * 1.1:.3g} s instead of "
        f"{step.duration:.3g} s keeps within it", (p,))


def _torque_limits(roles: JointRoles, torque_limit: ArrayLike) -> Array:
    """One torque limit per active joint (N m) from one for all or one each; ValueError
    when one is not > 0 or the count does not match."""
    raw = np.asarray(torque_limit, dtype=float)
    if raw.ndim > 1 or (raw.ndim == 1 and raw.size not in (1, roles.n_a)) or \
            not np.all(raw > 0):
        raise ValueError(f"torque_limit: {raw.tolist()} N m; one number > 0 for every active "
                         f"joint, or one each ({roles.n_a})")
    return np.broadcast_to(raw.reshape(-1) if raw.ndim else raw, (roles.n_a,)).astype(float)


def check_torque(arm: Arm, roles: JointRoles, steps: Sequence[ExecutionStep], p: Prediction,
                 torque_limit: ArrayLike, friction: Friction | None = None,
                 what: str = "the motion") -> None:
    """MotionRefused when the predicted steps need more than ``torque_limit`` (N m: one for
    every active joint, or one each) at an active joint: the reference is faster than the
    motor can drive it (the ideal prediction tracks it exactly; the controller would saturate
    and the joints end far from their targets). The refusal proposes a duration: without
    gravity and friction the same path taken s times slower needs 1/s^2 the torque."""
    lim = _torque_limits(roles, torque_limit)
    tau = required_torque(arm, roles, p, friction)
    if tau.size == 0:
        return
    peak = np.max(np.abs(tau), axis=0)
    i = int(np.argmax(peak / lim))
    if peak[i] <= lim[i]:
        return
    k = int(np.argmax(np.abs(tau[:, i])))
    step = steps[int(p.phase[k])]
    slower = math.sqrt(peak[i] / lim[i])
    raise MotionRefused(
        f"{what}: too fast for the motor: the model needs {peak[i]:.3g} N m at joint "
        f"{roles.active[i] + 1} (t = {p.t[k]:.3f} s), beyond its torque limit {lim[i]:.3g} N m; "
        f"a duration of about {step.duration * slower * 1.1:.3g} s instead of "
        f"{step.duration:.3g} s keeps within it", (p,))


# ------------------------------------------------------------------ the guard
def _sequences(arm: Arm, roles: JointRoles, q0: Array, q_goal: Array,
               sequence: str | Sequence[int] | ControlSequence) -> list[ControlSequence]:
    if isinstance(sequence, ControlSequence):
        return [sequence]
    if isinstance(sequence, str) and sequence == "auto":
        opt = optimal_sequence(arm, roles, q0, q_goal)
        return list(opt.alternatives) if opt.complete else [opt.best]
    return [parse_sequence(roles, sequence)]


def _via(arm: Arm, roles: JointRoles, space: AllowedSpace, predictions: Sequence[Prediction],
         q0: Array) -> Array | None:
    """A via point that shifts joint 1 so that a prediction's excursion fits (module
    docstring): P motions do not depend on q1, so their joint-1 path moves with it."""
    if 0 not in roles.active or arm.gravity != 0.0:
        return None
    lo, hi = space.limit[0] + space.margins.power_range * np.array([1.0, -1.0])
    best: tuple[float, Array] | None = None
    for p in predictions:
        if not p.reached or p.violation is None or p.violation.joint != 1:
            continue
        others = [j for j in range(arm.n) if j != 0]
        if np.any(p.q[:, others] < space.bounds[others, 0] - 1e-12) or \
                np.any(p.q[:, others] > space.bounds[others, 1] + 1e-12):
            continue
        q1 = p.q[:, 0]
        # the P phases move with q1; the final A segment ends at the goal whatever the start
        body = q1[p.phase < p.phase.max()] if np.any(p.phase < p.phase.max()) else q1
        low, high = float(body.min()), float(body.max())
        if high - low + _VIA_SPARE > hi - lo:
            continue
        shift = lo - low + _VIA_SPARE if low < lo else hi - high - _VIA_SPARE
        via = q0.copy()
        via[0] += shift
        if not lo <= via[0] <= hi:
            continue
        if best is None or abs(shift) < best[0]:
            best = (abs(shift), via)
    return None if best is None else best[1]


def guarded_ptp(arm: Arm, roles: JointRoles, q0: ArrayLike, q_goal: ArrayLike,
                gains: GainSet, *, sequence: str | Sequence[int] | ControlSequence = "auto",
                criterion: RestCriterion | None = None, margins: GuardMargins | None = None,
                obstacles: Obstacles | None = None, friction: Friction | None = None,
                ap_active: Sequence[int] | None = None, plan: bool = True,
                plan_resolution: float = PLAN_RESOLUTION, dt: float = DEFAULT_DT,
                max_time: float = DEFAULT_MAX_TIME,
                torque_limit: ArrayLike | None = None,
                brake_torque: float | None = None) -> GuardedPtp:
    """What to run for the PTP motion q0 -> q_goal (rad), or :class:`MotionRefused` before
    anything moves (module docstring). ``arm`` is the controller's model, its ``limits`` the
    ranges to keep (None: none); ``sequence`` "auto" tries every control sequence by cost
    (4.42) and falls back to a plan; a given sequence is the only one tried (refused, naming
    the sequences that would do, when it leaves the space); ``plan``: False refuses instead
    of planning; ``torque_limit`` (N m; None: none): the rollouts clip the active joints'
    torques to it (:func:`predict_ptp`) and a plan's steps that would need more are
    refused (:func:`check_torque`); ``brake_torque`` (N m; None: brakes hold anything): a
    sequence whose engaged brakes would slip is not chosen (:func:`predict_ptp`), nor a plan
    whose would (:func:`check_brakes`)."""
    if roles.n != arm.n:
        raise ValueError(f"roles {roles.label()} are for {roles.n} joints, the arm has {arm.n}")
    q0_ = np.asarray(q0, dtype=float)
    goal = np.asarray(q_goal, dtype=float)
    for name, v in (("q0", q0_), ("q_goal", goal)):
        if v.shape != (arm.n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: expected {arm.n} finite joint angles in rad, got "
                             f"{np.asarray(v).tolist()}")
    space = AllowedSpace(arm, roles, margins, obstacles, q0_, goal)
    for q, what in ((q0_, "the start"), (goal, "the goal")):
        why = space.outside_limits(q, what)
        if why is not None:
            raise MotionRefused(why)
    def judged(seq: ControlSequence) -> Prediction:
        p = predict_ptp(arm, roles, q0_, goal, gains, sequence=seq, criterion=criterion,
                        friction=friction, ap_active=ap_active, dt=dt, max_time=max_time,
                        torque_limit=torque_limit, brake_torque=brake_torque)
        return dataclasses.replace(p, violation=space.check(p)) if p.reached else p

    candidates = _sequences(arm, roles, q0_, goal, sequence)     # SequenceError: a bad one
    tried: list[Prediction] = []
    for seq in candidates:
        p = judged(seq)
        tried.append(p)
        if p.ok:
            first = tried[0].label
            why = "" if len(tried) == 1 else \
                f" (not the cheapest {first}: " + "; ".join(x.describe() for x in tried[:-1]) + ")"
            return GuardedPtp("sequence", seq, None, (), tuple(tried),
                              f"sequence {p.label}{why}")
    failures = "; ".join(x.describe() for x in tried)
    auto = isinstance(sequence, str) and sequence == "auto"
    if not auto:            # the caller chose this sequence: say what else would do
        others = [c for c in _sequences(arm, roles, q0_, goal, "auto")
                  if c.groups != candidates[0].groups]
        fine = [p.label for p in map(judged, others) if p.ok]
        hint = f"; sequence {', '.join(fine)} would stay inside" if fine else \
            "; no other sequence would either (ptp without a sequence falls back to a plan)"
        raise MotionRefused(f"the sequence asked for leaves the allowed space: {failures}{hint}",
                            tried, _via(arm, roles, space, tried, q0_))
    if not plan:
        raise MotionRefused(f"no control sequence stays inside the allowed space: {failures}",
                            tried, _via(arm, roles, space, tried, q0_))
    try:
        planned, steps, pp = _plan(arm, roles, space, q0_, goal, obstacles, plan_resolution,
                                   friction)
    except PlanningError as exc:
        via = _via(arm, roles, space, tried, q0_)
        hint = "" if via is None else (
            f"; what would work: turn joint 1 first, e.g. seq(ptp({_args(via)}), "
            f"ptp({_args(goal)}))")
        raise MotionRefused(f"no control sequence stays inside the allowed space ({failures}) "
                            f"and the planner found no path inside it either: {exc}{hint}",
                            tried, via) from None
    tried.append(pp)
    if torque_limit is not None:
        check_torque(arm, roles, steps, pp, torque_limit, friction, "the plan")
    if brake_torque is not None:
        check_brakes(arm, roles, steps, pp, brake_torque, friction, "the plan")
    moves = "-".join(planned.strategies)
    return GuardedPtp("plan", None, planned, steps, tuple(tried),
                      f"plan {moves} ({planned.switches} switches, {len(steps)} steps): no "
                      f"control sequence stays inside the allowed space: {failures}")


def _args(q: Array) -> str:
    return ", ".join(f"{v:g}" for v in np.round(rad_to_deg(q), 1).tolist())


def _with_friction(arm: Arm, friction: Friction | None) -> Arm:
    if friction is None or friction.is_zero:
        return arm
    own = arm.friction if arm.friction is not None else Friction.none(arm.n)
    return arm.replace(friction=Friction(
        viscous=tuple(a + b for a, b in zip(own.viscous, friction.viscous, strict=True)),
        coulomb=tuple(a + b for a, b in zip(own.coulomb, friction.coulomb, strict=True))))


def _closing_step_sized(planned: Plan, steps: tuple[ExecutionStep, ...], p: Prediction
                        ) -> tuple[ExecutionStep, ...]:
    """The closing A step that :func:`~uarm_ros.planning.execution_steps` adds after a final
    P motion (planned displacement zero: it removes the active joints' drift) made to last
    long enough for the drift the prediction expects, at ``_A_SPEED``: 0.2 s for 20 deg would
    ask the motor for its 15 N m and make the brakes slip."""
    if not steps or not planned.segments or planned.segments[-1].strategy is Strategy.A:
        return steps
    last = steps[-1]
    c = list(last.motion.controlled)
    start = p.q[np.flatnonzero(p.phase == len(steps) - 1)[0]]
    drift = float(np.max(np.abs(start[c] - last.q_c_target)))
    return steps[:-1] + (dataclasses.replace(last, duration=max(last.duration,
                                                                drift / _A_SPEED)),)


def _plan(arm: Arm, roles: JointRoles, space: AllowedSpace, q0: Array, goal: Array,
          obstacles: Obstacles | None, resolution: float, friction: Friction | None
          ) -> tuple[Plan, tuple[ExecutionStep, ...], Prediction]:
    """The planner of chapter 5 inside the allowed ranges, its steps, and their prediction
    (:func:`predict_steps`: 0.5-1 deg of joint-1 drift per 10 deg P step on the "uarm" plant,
    which the frictionless surfaces do not have).
    A prediction that leaves the allowed space narrows the planner's bounds by its excess
    (plus 1 deg) and plans again, at most ``_PLAN_TRIES`` times."""
    bounds = space.bounds.copy()
    margin = space.margins.clearance if obstacles is not None and len(obstacles) else 0.0
    for _ in range(_PLAN_TRIES):
        limits = tuple((float(lo), float(hi)) if math.isfinite(lo) and math.isfinite(hi)
                       else None for lo, hi in bounds)
        planned = plan_path(arm.replace(limits=limits), roles, q0, goal, obstacles,
                            resolution=resolution, margin=margin, progress=False)
        planned = dataclasses.replace(planned, arm=arm)
        steps = execution_steps(planned)
        p = predict_steps(arm, steps, q0, friction)
        p = dataclasses.replace(p, violation=space.check(p))
        if p.ok:
            return planned, _closing_step_sized(planned, steps, p), p
        v = p.violation
        if v is None or v.kind == "obstacle":
            raise NoPathError(f"the plan's predicted execution: {p.describe()}")
        j, side = v.joint - 1, 0 if v.extreme < v.allowed else 1
        narrow = v.excess + math.radians(1.0)
        bounds[j, side] += narrow if side == 0 else -narrow
        if bounds[j, 0] >= bounds[j, 1] or not bounds[j, 0] <= q0[j] <= bounds[j, 1] \
                or not bounds[j, 0] <= goal[j] <= bounds[j, 1]:
            raise NoPathError(f"the plan's predicted execution leaves the allowed space and "
                              f"narrowing the planner's bounds leaves no room: {v.message}")
    raise NoPathError(f"the plan's predicted execution still leaves the allowed space after "
                      f"{_PLAN_TRIES} narrower plans: {p.describe()}")


# ------------------------------------------------------------------ steps and worker jobs
def guard_steps(arm: Arm, roles: JointRoles, steps: Sequence[ExecutionStep], q0: ArrayLike, *,
                friction: Friction | None = None, margins: GuardMargins | None = None,
                obstacles: Obstacles | None = None, what: str = "the motion",
                torque_limit: ArrayLike | None = None,
                brake_torque: float | None = None) -> Prediction:
    """The guard of execution steps (a ``move`` of a passive joint, a plan's steps) from rest
    at q0 (rad): their prediction (:func:`predict_steps`) checked against the allowed space
    widened to q0 and the last step's end, and (``torque_limit`` given, N m) against the
    motors' torque (:func:`check_torque`) and (``brake_torque`` given, N m) the brakes'
    (:func:`check_brakes`); :class:`MotionRefused` (naming the joint, its limit and the
    predicted excursion or torque) when it fails one or does not complete."""
    if not steps:
        raise ValueError(f"{what}: no steps to guard")
    q0_ = np.asarray(q0, dtype=float)
    space = AllowedSpace(arm, roles, margins, obstacles, q0_, steps[-1].end_q)
    why = space.outside_limits(q0_, "the start")
    if why is not None:
        raise MotionRefused(why)
    p = predict_steps(arm, steps, q0_, friction)
    if not p.reached:
        raise MotionRefused(f"{what}: the model does not complete it: {p.error}", (p,))
    p = dataclasses.replace(p, violation=space.check(p))
    if p.violation is not None:
        raise MotionRefused(f"{what}: {p.violation.message}", (p,))
    if torque_limit is not None:
        check_torque(arm, roles, steps, p, torque_limit, friction, what)
    if brake_torque is not None:
        check_brakes(arm, roles, steps, p, brake_torque, friction, what)
    return p


@dataclass(frozen=True)
class GuardRequest:
    """A guard job for the planning worker (:mod:`uarm_ros.planning.worker`, which calls
    :meth:`run` in its own process): ``kind`` "ptp" (:func:`guarded_ptp` q0 -> q_goal with
    ``sequence``) or "steps" (:func:`guard_steps` of ``steps``). ``arm`` carries the limits
    to keep (:func:`uarm_ros.simulation.guarded.guarded_limits`), ``friction`` the one the
    arm is assumed to have. :meth:`run` returns what the guard decided -- a
    :class:`GuardedPtp`, the checked :class:`Prediction` of the steps, or the
    :class:`MotionRefused` (returned, not raised, so that its reason and via point cross
    the process boundary whole)."""

    kind: Literal["ptp", "steps"]
    arm: Arm
    roles: JointRoles
    q0: Array
    gains: GainSet | None = None
    q_goal: Array | None = None
    sequence: str | tuple[int, ...] = "auto"
    steps: tuple[ExecutionStep, ...] = ()
    criterion: RestCriterion | None = None
    margins: GuardMargins | None = None
    obstacles: Obstacles | None = None
    friction: Friction | None = None
    what: str = "the motion"
    torque_limit: tuple[float, ...] | None = None   # N m per active joint (None: none)
    brake_torque: float | None = None               # N m an engaged brake holds (None: any)

    def run(self, progress: object = None) -> GuardedPtp | Prediction | MotionRefused:
        try:
            if self.kind == "ptp":
                if self.gains is None or self.q_goal is None:
                    raise ValueError("a ptp guard request needs gains and q_goal")
                g = guarded_ptp(self.arm, self.roles, self.q0, self.q_goal, self.gains,
                                sequence=self.sequence, criterion=self.criterion,
                                margins=self.margins, obstacles=self.obstacles,
                                friction=self.friction, torque_limit=self.torque_limit,
                                brake_torque=self.brake_torque)
                # the samples of the rejected candidates stay here: their descriptions
                # are in the message
                return dataclasses.replace(g, predictions=(g.chosen,))
            return guard_steps(self.arm, self.roles, self.steps, self.q0,
                               friction=self.friction, margins=self.margins,
                               obstacles=self.obstacles, what=self.what,
                               torque_limit=self.torque_limit, brake_torque=self.brake_torque)
        except MotionRefused as exc:
            return exc
