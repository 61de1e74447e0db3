"""The kinetic-energy sensitivity S of (5.1)/(5.3), ideal P motions, and the map of Figure 5.1.

S = d(qd^T M qd)/dq_p (5.1), one entry per passive joint (N m). For an unlocked
joint u with no torque and no gravity, Lagrange's equation reads
d/dt (M_u qd) = S_u / 2 (plus friction): (5.2) holds with a constant k exactly
while S_u = 0, and k drifts by the integral of S_u / 2 otherwise. For 2 links with
joint 2 passive, S = -2 m2 l1 lc2 sin q2 (qd1^2 + qd1 qd2) (5.3).

An *ideal* P (or AP) motion is a perfectly tracked one: q_c follows the fifth-order
polynomial from rest to rest exactly (section 5.2; the same polynomial as
``uarm_ros.control.trajectories.QuinticTrajectory``), the locked joints stay put and
the remaining joints obey the unlocked rows of (3.7),

    qdd_r = -M_ur^-1 (M_uc qdd_c + b_u),

which is the exact dynamics of such a motion whatever controller achieves it. It is
integrated by classical RK4 in time (``steps`` per motion, 200 by default; error
below 1e-9 rad against scipy's DOP853 at rtol 1e-12 in the tests).

Scaling law (tested): without friction and gravity, slowing an ideal P motion down
by a factor leaves its path unchanged and divides its velocities by that factor,
so max |S| scales exactly with the square of the average speed. :func:`fastest_speed`
uses it for frictionless arms and bisection otherwise (or for a user simulator).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.trajectories import Trajectory, quintic_profile
from uarm_ros.model import Arm, Motion
from uarm_ros.planning.errors import PlanningError, SingularGainError
from uarm_ros.planning.inertia_field import InertiaField
from uarm_ros.planning.surfaces import require_gravity_free

Array = NDArray[np.float64]

_FD_STEP = 1e-6   # rad, central differences of M in :func:`kinetic_energy_sensitivity`


# ------------------------------------------------------------------ S itself
def kinetic_energy_sensitivity(arm: Arm, q: ArrayLike, qd: ArrayLike,
                               joints: Sequence[int]) -> Array:
    """S = d(qd^T M qd)/dq_j of (5.1) for the 0-based ``joints`` (usually the passive ones), N m.

    Central differences of ``arm.inertia`` (step 1e-6 rad; truncation error ~1e-12 relative).
    """
    qa = np.asarray(q, dtype=float)
    qda = np.asarray(qd, dtype=float)
    if qa.shape != (arm.n,) or qda.shape != (arm.n,):
        raise ValueError(f"q and qd: expected {arm.n} values each, got {qa.shape} and {qda.shape}")
    out = np.empty(len(joints))
    for k, j in enumerate(joints):
        if not 0 <= int(j) < arm.n:
            raise ValueError(f"joints: {j} is not a 0-based joint index of a {arm.n}-joint arm")
        e = np.zeros(arm.n)
        e[int(j)] = _FD_STEP
        dm = (arm.inertia(qa + e) - arm.inertia(qa - e)) / (2 * _FD_STEP)
        out[k] = float(qda @ dm @ qda)
    return out


def sensitivity_many(arm: Arm, Q: ArrayLike, QD: ArrayLike, joints: Sequence[int]) -> Array:
    """S of (5.1) at each row of Q, QD ((N, n) each): (N, len(joints)); analytic dM/dq."""
    grad = InertiaField.of(arm).kinetic_gradient(Q, QD)
    return grad[:, np.asarray(joints, dtype=np.intp)]


# ------------------------------------------------------------------ ideal P motions
@dataclass(frozen=True, eq=False)
class MotionSamples:
    """A simulated motion: times (N,) s, configurations and velocities (N, n) rad, rad/s."""

    t: Array
    q: Array
    qd: Array


class PMotionSimulator(Protocol):
    """Anything that runs one P/AP motion from rest at ``q0`` with q_c on a fifth-order
    polynomial to ``q_c_target`` (rad, in ``motion.controlled`` order) in ``duration`` s and
    returns its samples (the control engineer's closed-loop runner plugs in here)."""

    def __call__(self, arm: Arm, motion: Motion, q0: Array, q_c_target: Array,
                 duration: float) -> MotionSamples: ...


quintic = quintic_profile   # the rest-to-rest profile of the control core, on arrays of tau


def _friction_u(arm: Arm, u: NDArray[np.intp], qd_u: Array) -> Array:
    assert arm.friction is not None
    if arm.friction.is_zero:
        return np.zeros_like(qd_u)
    v = np.asarray(arm.friction.viscous)[u]
    c = np.asarray(arm.friction.coulomb)[u]
    return v * qd_u + c * np.sign(qd_u)


def simulate_ideal_batch(arm: Arm, motion: Motion, Q0: ArrayLike, D: ArrayLike,
                         durations: ArrayLike, steps: int = 200) -> tuple[Array, Array, Array]:
    """Ideal P/AP motions (module docstring) for B rows at once: from rest at Q0 (B, n), q_c
    displaced by D (B, n_a) in ``durations`` (B,) s. Returns t (B, steps + 1), q and qd
    (B, steps + 1, n). Raises :class:`SingularGainError` where M_ur is singular."""
    require_gravity_free(arm)
    field = InertiaField.of(arm)
    Q0a = np.atleast_2d(np.asarray(Q0, dtype=float))
    Da = np.atleast_2d(np.asarray(D, dtype=float))
    T = np.broadcast_to(np.asarray(durations, dtype=float), (len(Q0a),)).copy()
    if np.any(~(T > 0)):
        raise ValueError(f"durations: {T.tolist()}; every duration must be > 0 s")
    if steps < 2:
        raise ValueError(f"steps: {steps}; at least 2")
    B, n = Q0a.shape
    c = np.asarray(motion.controlled, dtype=np.intp)
    r = np.asarray(motion.remaining, dtype=np.intp)
    u = np.asarray(motion.unlocked, dtype=np.intp)
    tau = np.linspace(0.0, 1.0, steps + 1)
    t = T[:, None] * tau[None, :]
    q = np.repeat(Q0a[:, None, :], steps + 1, axis=1)
    qd = np.zeros_like(q)
    p, dp, _ = quintic(tau)
    q[:, :, c] = Q0a[:, None, c] + p[None, :, None] * Da[:, None, :]
    qd[:, :, c] = (dp[None, :, None] * Da[:, None, :]) / T[:, None, None]
    if len(r) == 0:
        return t, q, qd

    Dc = Da
    T2 = (T * T)[:, None]
    Tc = T[:, None]
    friction = not (arm.friction is None or arm.friction.is_zero)

    def accel(pk: float, dpk: float, ddpk: float, qr: Array, qdr: Array) -> Array:
        Q = Q0a.copy()
        QD = np.zeros_like(Q)
        Q[:, c] += pk * Dc
        QD[:, c] = dpk * Dc / Tc
        Q[:, r] = qr
        QD[:, r] = qdr
        M = field.inertia(Q)
        m_ur = M[:, u[:, None], r[None, :]]
        m_uc = M[:, u[:, None], c[None, :]]
        b_u = field.coriolis_vector(Q, QD)[:, u]
        if friction:
            b_u = b_u + _friction_u(arm, u, QD[:, u])
        rhs = np.einsum("nuc,nc->nu", m_uc, ddpk * Dc / T2) + b_u
        det = np.abs(np.linalg.det(m_ur))
        if np.any(det < 1e-12):
            bad = Q[np.argmin(det)]
            raise SingularGainError(
                f"M_ur is singular at q = {np.round(np.degrees(bad), 3).tolist()} deg during the "
                f"ideal {motion.describe()}"
            )
        return -np.linalg.solve(m_ur, rhs[..., None])[..., 0]

    # RK4 in tau: d/dtau (q_r, qd_r) = T (qd_r, qdd_r); the profile at every stage once
    h = 1.0 / steps
    pm, dpm, ddpm = quintic(tau[:-1] + 0.5 * h)
    _, _, ddp = quintic(tau)
    qr = Q0a[:, r].copy()
    vr = np.zeros_like(qr)
    for k in range(steps):
        a1 = accel(p[k], dp[k], ddp[k], qr, vr)
        x2, v2 = qr + 0.5 * h * Tc * vr, vr + 0.5 * h * Tc * a1
        a2 = accel(pm[k], dpm[k], ddpm[k], x2, v2)
        x3, v3 = qr + 0.5 * h * Tc * v2, vr + 0.5 * h * Tc * a2
        a3 = accel(pm[k], dpm[k], ddpm[k], x3, v3)
        x4, v4 = qr + h * Tc * v3, vr + h * Tc * a3
        a4 = accel(p[k + 1], dp[k + 1], ddp[k + 1], x4, v4)
        qr = qr + h * Tc / 6.0 * (vr + 2 * v2 + 2 * v3 + v4)
        vr = vr + h * Tc / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        q[:, k + 1, r] = qr
        qd[:, k + 1, r] = vr
    return t, q, qd


def simulate_ideal_p_motion(arm: Arm, motion: Motion, q0: ArrayLike, q_c_target: ArrayLike,
                            duration: float, steps: int = 200) -> MotionSamples:
    """One ideal P/AP motion (module docstring); a :class:`PMotionSimulator`."""
    q0a = np.asarray(q0, dtype=float)
    d = np.asarray(q_c_target, dtype=float).reshape(-1) - q0a[list(motion.controlled)]
    t, q, qd = simulate_ideal_batch(arm, motion, q0a[None, :], d[None, :], [duration], steps)
    return MotionSamples(t=t[0], q=q[0], qd=qd[0])


def simulate_ideal_reference(arm: Arm, motion: Motion, q0: ArrayLike, reference: Trajectory,
                             steps: int = 200) -> MotionSamples:
    """One ideal motion whose controlled joints follow ``reference`` exactly (any trajectory
    object: a cubic spline through via points, a linear interpolation, ...; its coordinates
    are q_c in ``motion.controlled`` order, absolute, rad) from ``reference.t_start`` to
    ``t_end``, from rest at ``q0`` for the remaining joints: the unlocked rows of (3.7) as in
    :func:`simulate_ideal_batch` (which is this for the rest-to-rest quintic), RK4 in time.
    Samples from t = 0 at the reference's start. A motion with no remaining joint (an A
    motion) is the reference itself."""
    require_gravity_free(arm)
    if steps < 2:
        raise ValueError(f"steps: {steps}; at least 2")
    c = np.asarray(motion.controlled, dtype=np.intp)
    r = np.asarray(motion.remaining, dtype=np.intp)
    u = np.asarray(motion.unlocked, dtype=np.intp)
    if reference.dim != len(c):
        raise ValueError(f"reference: {reference.dim} coordinates for the {len(c)} controlled "
                         f"joints {motion.controlled_joints}")
    t0, t1 = float(reference.t_start), float(reference.t_end)
    if not t1 > t0:
        raise ValueError(f"reference: from {t0} s to {t1} s; it must last > 0 s")
    field = InertiaField.of(arm)
    friction = not (arm.friction is None or arm.friction.is_zero)
    base = np.asarray(q0, dtype=float).copy()
    ts = np.linspace(t0, t1, steps + 1)
    h = (t1 - t0) / steps
    q = np.repeat(base[None, :], steps + 1, axis=0)
    qd = np.zeros_like(q)

    def ref(t: float) -> tuple[Array, Array, Array]:
        s = reference.sample(t)
        return (np.asarray(s.q, dtype=float), np.asarray(s.qd, dtype=float),
                np.asarray(s.qdd, dtype=float))

    def accel(t: float, qr: Array, vr: Array) -> Array:
        qc, vc, ac = ref(t)
        Q, QD = base.copy(), np.zeros_like(base)
        Q[c], QD[c], Q[r], QD[r] = qc, vc, qr, vr
        M = field.inertia(Q[None, :])[0]
        b_u = field.coriolis_vector(Q[None, :], QD[None, :])[0][u]
        if friction:
            b_u = b_u + _friction_u(arm, u, QD[u])
        m_ur = M[np.ix_(u, r)]
        if abs(float(np.linalg.det(m_ur))) < 1e-12:
            raise SingularGainError(f"M_ur is singular at q = "
                                    f"{np.round(np.degrees(Q), 3).tolist()} deg during the ideal "
                                    f"{motion.describe()}")
        return -np.linalg.solve(m_ur, M[np.ix_(u, c)] @ ac + b_u)

    for k, t in enumerate(ts):
        qc, vc, _ = ref(float(t))
        q[k, c], qd[k, c] = qc, vc
    if len(r) == 0:
        return MotionSamples(t=ts - t0, q=q, qd=qd)
    qr, vr = base[r].copy(), np.zeros(len(r))
    for k in range(steps):
        t = float(ts[k])
        a1 = accel(t, qr, vr)
        x2, v2 = qr + 0.5 * h * vr, vr + 0.5 * h * a1
        a2 = accel(t + 0.5 * h, x2, v2)
        x3, v3 = qr + 0.5 * h * v2, vr + 0.5 * h * a2
        a3 = accel(t + 0.5 * h, x3, v3)
        x4, v4 = qr + h * v3, vr + h * a3
        a4 = accel(t + h, x4, v4)
        qr = qr + h / 6.0 * (vr + 2 * v2 + 2 * v3 + v4)
        vr = vr + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        q[k + 1, r] = qr
        qd[k + 1, r] = vr
    return MotionSamples(t=ts - t0, q=q, qd=qd)


# ------------------------------------------------------------------ Figure 5.1
def _direction(motion: Motion, direction: ArrayLike | None) -> Array:
    n_a = len(motion.controlled)
    d = np.ones(n_a) if direction is None else np.asarray(direction, dtype=float).reshape(-1)
    if d.shape != (n_a,) or not np.any(d):
        raise ValueError(f"direction: expected {n_a} numbers, not all zero")
    return d / np.max(np.abs(d))


def _max_abs_s_ideal(arm: Arm, motion: Motion, q0: Array, disp: Array, speeds: Array,
                     d: Array, steps: int) -> Array:
    """max |S_u| of ideal motions for flat arrays of displacements and speeds (B,), from q0
    ((n,) or one row per motion (B, n)) along direction d."""
    D = disp[:, None] * d[None, :]
    T = np.abs(disp) / speeds
    Q0 = np.broadcast_to(q0, (len(disp), len(q0) if q0.ndim == 1 else q0.shape[1]))
    _, q, qd = simulate_ideal_batch(arm, motion, Q0, D, T, steps)
    B, N, n = q.shape
    S = sensitivity_many(arm, q.reshape(-1, n), qd.reshape(-1, n), motion.unlocked)
    return np.max(np.abs(S).reshape(B, N, -1), axis=(1, 2)) if S.size else np.zeros(B)


@dataclass(frozen=True, eq=False)
class SensitivityMap:
    """Figure 5.1: ``max_abs_s[i, j]`` (N m) for ``displacements[i]`` (rad) of the controlled
    joints at average speed ``speeds[j]`` (rad/s), from rest at ``q0``."""

    motion: Motion
    q0: Array
    displacements: Array
    speeds: Array
    max_abs_s: Array


def max_sensitivity(arm: Arm, motion: Motion, q0: ArrayLike, displacement: float, speed: float,
                    *, simulate: PMotionSimulator | None = None, direction: ArrayLike | None = None,
                    steps: int = 200) -> float:
    """max |S| over the unlocked joints along one P/AP motion of ``displacement`` (rad; each
    controlled joint moves ``displacement * direction``) at average ``speed`` (rad/s)."""
    if not (math.isfinite(displacement) and displacement != 0):
        raise ValueError(f"displacement: {displacement} rad; must be a nonzero number")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: {speed} rad/s; must be > 0")
    q0a = np.asarray(q0, dtype=float)
    d = _direction(motion, direction)
    if simulate is None:
        return float(_max_abs_s_ideal(arm, motion, q0a, np.array([displacement]),
                                      np.array([speed]), d, steps)[0])
    target = q0a[list(motion.controlled)] + displacement * d
    samples = simulate(arm, motion, q0a, target, abs(displacement) / speed)
    S = sensitivity_many(arm, samples.q, samples.qd, motion.unlocked)
    return float(np.max(np.abs(S))) if S.size else 0.0


def sensitivity_map(arm: Arm, motion: Motion, q0: ArrayLike, displacements: ArrayLike,
                    speeds: ArrayLike, *, simulate: PMotionSimulator | None = None,
                    direction: ArrayLike | None = None, steps: int = 200) -> SensitivityMap:
    """The map of Figure 5.1 (max |S| along P/AP motions vs displacement and average speed).

    ``simulate`` None: the ideal closed-loop motion, all cells in one vectorised batch;
    otherwise the given simulator runs each cell.
    """
    q0a = np.asarray(q0, dtype=float)
    disp = np.asarray(displacements, dtype=float).reshape(-1)
    spd = np.asarray(speeds, dtype=float).reshape(-1)
    if np.any(disp == 0) or not np.all(np.isfinite(disp)):
        raise ValueError("displacements: every displacement must be a nonzero number (rad)")
    if np.any(~(spd > 0)):
        raise ValueError("speeds: every average speed must be > 0 (rad/s)")
    d = _direction(motion, direction)
    if simulate is None:
        DD, SS = np.meshgrid(disp, spd, indexing="ij")
        vals = _max_abs_s_ideal(arm, motion, q0a, DD.ravel(), SS.ravel(), d, steps)
        grid = vals.reshape(len(disp), len(spd))
    else:
        grid = np.array([[max_sensitivity(arm, motion, q0a, float(x), float(v), simulate=simulate,
                                          direction=d) for v in spd] for x in disp])
    return SensitivityMap(motion=motion, q0=q0a, displacements=disp, speeds=spd, max_abs_s=grid)


def fastest_speed(arm: Arm, motion: Motion, q0: ArrayLike, displacement: float,
                  threshold: float = 1e-3, *, simulate: PMotionSimulator | None = None,
                  direction: ArrayLike | None = None, bounds: tuple[float, float] = (1e-3, 100.0),
                  steps: int = 200) -> float:
    """The largest average speed (rad/s) at which a P/AP motion of ``displacement`` from rest at
    ``q0`` keeps max |S| <= ``threshold`` (N m) (section 5.2, Figure 5.1), within ``bounds``.

    Frictionless arm and the ideal motion: the exact square law (module docstring);
    otherwise bisection on the speed (relative tolerance 1e-4, assuming max |S| grows
    with speed). Returns ``bounds[1]`` when even that speed keeps S below the threshold;
    raises :class:`PlanningError` when even ``bounds[0]`` does not.
    """
    if not (math.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold: {threshold} N m; must be > 0")
    lo, hi = bounds
    if not 0 < lo < hi:
        raise ValueError(f"bounds: {bounds}; need 0 < lower < upper (rad/s)")
    assert arm.friction is not None
    if simulate is None and arm.friction.is_zero:
        s_ref = max_sensitivity(arm, motion, q0, displacement, 1.0, direction=direction,
                                steps=steps)
        if s_ref <= 0:
            return hi
        v = math.sqrt(threshold / s_ref)
        if v < lo:
            raise PlanningError(f"even {lo} rad/s gives max |S| = {s_ref * lo * lo:.3g} N m > "
                                f"threshold {threshold} N m; lower bounds[0]")
        return float(min(v, hi))

    def f(v: float) -> float:
        return max_sensitivity(arm, motion, q0, displacement, v, simulate=simulate,
                               direction=direction, steps=steps)

    if f(hi) <= threshold:
        return hi
    if f(lo) > threshold:
        raise PlanningError(f"even {lo} rad/s exceeds the threshold {threshold} N m; lower "
                            "bounds[0]")
    a, b = math.log(lo), math.log(hi)
    while b - a > 1e-4:
        m = 0.5 * (a + b)
        if f(math.exp(m)) <= threshold:
            a = m
        else:
            b = m
    return math.exp(a)
