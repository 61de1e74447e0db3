"""The velocity gain G_rc of (5.4) and the A, P and AP surfaces of the CCS (section 5.2).

A motion that starts from rest and keeps the sensitivity S of (5.1) small obeys
(5.2) with k = 0, so the remaining coordinates follow the controlled ones through

    qd_r = -M_ur^# M_uc qd_c = G_rc(q) qd_c                                  (5.4)

(M_ur is square, n_u x n_u, so ``#`` is an inverse here). The locked passive
joints stay put. An A motion has no q_r: its surface is q_p = const. A P or AP
surface is the set swept by integrating (5.4) as q_c moves. For one actuator it is
a curve through the configuration; for n_a > 1 (5.4) is generally not integrable
(the text, section 5.4), so it is described by paths: straight displacements of
q_c from the configuration, each integrated by :func:`surface_path`.

Integration: (5.4) in the fraction s of the controlled displacement, q_c exact,
q_r by scipy's DOP853 (rtol 1e-11, atol 1e-12); a path is sampled so that one
sample to the next moves every joint by about ``step`` at most (default 0.25 deg).
Against a quadrature of (5.5) the end agrees to 1e-10 rad (tests/planning).
:func:`surface_curve` (whole curves, for figures) and the planner's rays take
classical RK4 steps of at most ``step`` resp. one cell in every joint.

The text assumes horizontal arms or gravity-free settings (section 5.2): every
function here refuses an arm with gravity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from uarm_ros.model import Arm, Motion
from uarm_ros.planning.errors import PlanningAssumptionError, SingularGainError
from uarm_ros.planning.inertia_field import InertiaField, MotionCoefficients
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

DEFAULT_STEP = math.radians(0.25)
"""Largest joint change of one RK4 step of the surface integration (rad)."""

SINGULAR_TOL = 1e-9
"""|det M_ur| below this (relative to max |M|) counts as singular."""


def require_gravity_free(arm: Arm) -> None:
    """Refuse an arm with gravity: (5.1)-(5.4) assume horizontal or gravity-free arms (5.2)."""
    if arm.gravity != 0.0:
        raise PlanningAssumptionError(
            f"arm {arm.name!r} has gravity {arm.gravity} m/s^2: the CCS surfaces of (5.4) assume "
            "horizontal arms or gravity-free settings (section 5.2); use an arm with gravity: 0"
        )


def _fmt_deg(q: Array) -> str:
    return "[" + ", ".join(f"{v:.2f}" for v in rad_to_deg(q)) + "] deg"


def velocity_gain(arm: Arm, motion: Motion, q: ArrayLike) -> Array:
    """G_rc(q) = -M_ur^# M_uc, the velocity gain of (5.4): qd_r = G_rc qd_c; (n_r, n_a).

    Rows follow ``motion.remaining``, columns ``motion.controlled``; an A motion has no rows.
    """
    require_gravity_free(arm)
    qa = np.asarray(q, dtype=float)
    M = arm.inertia(qa)
    blocks = motion.blocks(M, np.zeros(arm.n))
    if not motion.remaining:
        return np.zeros((0, len(motion.controlled)))
    det = abs(float(np.linalg.det(blocks.M_ur)))
    if det <= SINGULAR_TOL * float(np.max(np.abs(M))) ** len(motion.remaining):
        raise SingularGainError(
            f"M_ur is singular at q = {_fmt_deg(qa)} for the {motion.describe()}: "
            f"G_rc of (5.4) is undefined there (|det M_ur| = {det:.3g})"
        )
    return np.asarray(-np.linalg.solve(blocks.M_ur, blocks.M_uc), dtype=np.float64)


class GainStepper:
    """Vectorised evaluation of (5.4) for many configurations of one motion.

    ``rate(Q, D)`` is dq/ds when q_c moves along D (per row): q_c' = D, q_r' = G_rc D, the
    locked joints still; ``step`` is one classical RK4 step of it (the planner's rays).
    """

    def __init__(self, arm: Arm, motion: Motion) -> None:
        require_gravity_free(arm)
        self.motion = motion
        self.field = InertiaField.of(arm)
        self.blocks: MotionCoefficients = self.field.motion_blocks(motion)
        self.c = np.asarray(motion.controlled, dtype=np.intp)
        self.r = np.asarray(motion.remaining, dtype=np.intp)
        self.n = arm.n
        self._spanT = self.field.span.T.copy()
        b = self.blocks
        self._ur0, self._urk = b.ur[0].copy(), b.ur[1:].copy()
        self._uc0, self._uck = b.uc[0].copy(), b.uc[1:].copy()
        scale = float(np.max(np.abs(self.field.coef[0]))) + float(
            np.sum(np.max(np.abs(self.field.coef[1:]), axis=(1, 2)))
        )
        self.det_tol = SINGULAR_TOL * scale ** max(len(self.r), 1)

    @property
    def integrates(self) -> bool:
        """False for an A motion: nothing but q_c moves, no integration needed."""
        return len(self.r) > 0

    def rate(self, Q: Array, D: Array) -> tuple[Array, NDArray[np.bool_]]:
        """dq/ds for q_c moving along D (N, n_a): (N, n) and a per-row 'regular' flag."""
        out = np.zeros_like(Q)
        out[:, self.c] = D
        if len(self.r) == 0:
            return out, np.ones(len(Q), dtype=bool)
        cos = np.cos(Q @ self._spanT)
        n_u = len(self.r)
        m_ur = self._ur0 + cos @ self._urk
        m_uc = self._uc0 + cos @ self._uck
        if n_u == 1:
            det = np.abs(m_ur[:, 0])
            ok = det > self.det_tol
            with np.errstate(divide="ignore", invalid="ignore"):
                out[:, self.r[0]] = -np.einsum("nc,nc->n", m_uc, D) / m_ur[:, 0]
        else:
            a = m_ur.reshape(-1, n_u, n_u)
            det = np.abs(np.linalg.det(a))
            ok = det > self.det_tol
            rhs = np.einsum("nuc,nc->nu", m_uc.reshape(-1, n_u, len(self.c)), D)
            sol = np.zeros((len(Q), n_u))
            if np.any(ok):
                sol[ok] = -np.linalg.solve(a[ok], rhs[ok][..., None])[..., 0]
            out[:, self.r] = sol
        out[~ok] = 0.0
        return out, ok

    def step(self, Q: Array, D: Array, h: Array | float,
             k1: tuple[Array, NDArray[np.bool_]] | None = None) -> tuple[Array, NDArray[np.bool_]]:
        """One RK4 step of length h (scalar or per row) along D: (new Q, regular).
        ``k1``: ``rate(Q, D)`` if already computed."""
        hh = np.asarray(h, dtype=float)
        if hh.ndim:
            hh = hh[:, None]
        r1, ok1 = self.rate(Q, D) if k1 is None else k1
        if len(self.r) == 0:
            return Q + hh * r1, ok1
        r2, ok2 = self.rate(Q + (0.5 * hh) * r1, D)
        r3, ok3 = self.rate(Q + (0.5 * hh) * r2, D)
        r4, ok4 = self.rate(Q + hh * r3, D)
        return Q + (hh / 6.0) * (r1 + 2.0 * r2 + 2.0 * r3 + r4), ok1 & ok2 & ok3 & ok4

    def midpoint_step(self, Q: Array, D: Array, h: float,
                      k1: tuple[Array, NDArray[np.bool_]] | None = None,
                      ) -> tuple[Array, NDArray[np.bool_]]:
        """One explicit midpoint (RK2) step of length h along D: the planner's rays, whose
        drift (~1e-3 rad over a whole surface at 1 deg cells) is far below a cell and is
        removed by the exact re-integration of the plan."""
        r1, ok1 = self.rate(Q, D) if k1 is None else k1
        if len(self.r) == 0:
            return Q + h * r1, ok1
        r2, ok2 = self.rate(Q + (0.5 * h) * r1, D)
        return Q + h * r2, ok1 & ok2

    def integrate(self, Q0: Array, D: Array, s_eval: Array) -> Array:
        """Configurations at the fractions ``s_eval`` of the displacements D from Q0:
        (B, len(s_eval), n). DOP853 with rtol 1e-11 on q_r (exact q_c, still locked joints).
        Raises :class:`SingularGainError` where M_ur becomes singular."""
        B = len(Q0)
        s = np.asarray(s_eval, dtype=float)
        out = Q0[:, None, :] + s[None, :, None] * 0.0
        out[:, :, self.c] = Q0[:, None, self.c] + s[None, :, None] * D[:, None, :]
        if len(self.r) == 0:
            return out
        nr = len(self.r)
        base = Q0.copy()

        def rhs(si: float, y: Array) -> Array:
            q = base.copy()
            q[:, self.c] += si * D
            q[:, self.r] = y.reshape(B, nr)
            rate, ok = self.rate(q, D)
            if not np.all(ok):
                bad = q[~ok][0]
                raise SingularGainError(
                    f"M_ur becomes singular near q = {_fmt_deg(bad)} on the {self.motion.describe()}"
                    ": G_rc of (5.4) is undefined there"
                )
            return rate[:, self.r].reshape(-1)

        sol = solve_ivp(rhs, (0.0, 1.0), Q0[:, self.r].reshape(-1), method="DOP853",
                        rtol=1e-11, atol=1e-12, dense_output=True)
        if not sol.success:
            raise SingularGainError(f"integration of (5.4) failed on the {self.motion.describe()}: "
                                    f"{sol.message}")
        y = sol.sol(s).T.reshape(len(s), B, nr)
        out[:, :, self.r] = np.transpose(y, (1, 0, 2))
        return out


@dataclass(frozen=True, eq=False)
class SurfacePath:
    """Samples of one motion's surface: q[0] is the start, q[-1] the end; (N, n) rad."""

    motion: Motion
    q: Array
    end_reason: Literal["target", "limit", "singular"] = "target"

    @property
    def start(self) -> Array:
        return self.q[0]

    @property
    def end(self) -> Array:
        return self.q[-1]

    @property
    def length(self) -> float:
        """Length in joint space (rad, Euclidean)."""
        return float(np.sum(np.linalg.norm(np.diff(self.q, axis=0), axis=1)))


def _steps_for(stepper: GainStepper, q0: Array, dqc: Array, step: float) -> int:
    rate, ok = stepper.rate(q0[None, :], dqc[None, :])
    spread = float(np.max(np.abs(rate))) if ok[0] else float(np.max(np.abs(dqc)))
    return max(1, math.ceil(spread / step))


def surface_path(arm: Arm, motion: Motion, q0: ArrayLike, q_c_end: ArrayLike, *,
                 step: float = DEFAULT_STEP) -> SurfacePath:
    """The configurations of ``motion`` from ``q0`` as q_c moves straight to ``q_c_end`` (rad).

    Integrates (5.4) (module docstring). Raises :class:`SingularGainError`
    where M_ur becomes singular on the way.
    """
    stepper = GainStepper(arm, motion)
    q = np.asarray(q0, dtype=float).copy()
    target = np.asarray(q_c_end, dtype=float).reshape(-1)
    if q.shape != (arm.n,):
        raise ValueError(f"q0: expected {arm.n} joint angles, got shape {q.shape}")
    if target.shape != (len(motion.controlled),):
        raise ValueError(
            f"q_c_end: expected {len(motion.controlled)} values (one per controlled joint "
            f"{motion.controlled_joints}), got {target.size}"
        )
    if not step > 0:
        raise ValueError(f"step: {step} rad; must be > 0")
    dqc = target - q[stepper.c]
    n_steps = _steps_for(stepper, q, dqc, step)
    samples = stepper.integrate(q[None, :], dqc[None, :], np.linspace(0.0, 1.0, n_steps + 1))[0]
    samples[-1, stepper.c] = target     # exact by construction (round-off otherwise)
    return SurfacePath(motion=motion, q=samples)


def surface_curve(arm: Arm, motion: Motion, q: ArrayLike, *, axis: int = 0,
                  limits: ArrayLike | None = None, step: float = DEFAULT_STEP) -> SurfacePath:
    """The surface of ``motion`` through ``q`` as controlled joint ``motion.controlled[axis]``
    moves both ways (the others held) until a joint limit (``limits`` (n, 2) rad, default the
    arm's) or a singular M_ur; samples ordered along the curve, through ``q``.

    For one actuator this is the whole A or P surface through ``q`` (Figure 5.2's lines).
    """
    stepper = GainStepper(arm, motion)
    q0 = np.asarray(q, dtype=float)
    lim = arm.joint_limits() if limits is None else np.asarray(limits, dtype=float)
    if not 0 <= axis < len(motion.controlled):
        raise ValueError(f"axis: {axis}; the motion controls {len(motion.controlled)} joints")
    if np.any(q0 < lim[:, 0]) or np.any(q0 > lim[:, 1]):
        raise ValueError(f"q = {_fmt_deg(q0)} lies outside the joint limits")
    halves = []
    reasons = []
    for sign in (-1.0, 1.0):
        d = np.zeros(len(motion.controlled))
        d[axis] = sign
        pts = [q0]
        Q = q0[None, :]
        reason: Literal["limit", "singular"] = "limit"
        for _ in range(1_000_000):
            rate, ok = stepper.rate(Q, d[None, :])
            if not ok[0]:
                reason = "singular"
                break
            h = step / max(1.0, float(np.max(np.abs(rate))))
            Qn, ok = stepper.step(Q, d[None, :], h)
            if not ok[0]:
                reason = "singular"
                break
            out = (Qn[0] < lim[:, 0]) | (Qn[0] > lim[:, 1])
            if np.any(out):
                # stop on the boundary: the fraction of the step that reaches it (linear)
                prev = Q[0]
                frac = 1.0
                for j in np.flatnonzero(out):
                    bound = lim[j, 0] if Qn[0, j] < lim[j, 0] else lim[j, 1]
                    frac = min(frac, (bound - prev[j]) / (Qn[0, j] - prev[j]))
                pts.append(prev + frac * (Qn[0] - prev))
                break
            pts.append(Qn[0])
            Q = Qn
        halves.append(np.array(pts))
        reasons.append(reason)
    curve = np.vstack([halves[0][::-1], halves[1][1:]])
    end_reason: Literal["target", "limit", "singular"] = (
        "singular" if "singular" in reasons else "limit"
    )
    return SurfacePath(motion=motion, q=curve, end_reason=end_reason)
