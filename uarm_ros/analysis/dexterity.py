"""Dexterity of underactuated arms (chapter 2) and the optimal locking angles (2.2).

Three measures of what an arm loses when some joints are passive and locked:

- workspace: area V_Ip of the reachable workspace and the relative loss (2.4)-(2.7);
- reachability: distance of given Cartesian points to the nearest workspace boundary,
  d_Ip (2.9), and the relative loss (2.10), with the ranges of locking angles that reach
  every point (section 2.3);
- manipulability: w (2.11) and w_Ip (2.13) with the passive columns of J deleted (2.12),
  the relative loss (2.14) and its average over the active joints (2.3)/(2.24).

Joints are 0-based here (1-based in messages), angles in radians, lengths in metres.
``passive`` is any set of 1..n-1 joints; it is sorted, and ``q_lock`` follows its order.

How the workspace is computed (see :mod:`uarm_ros.analysis.effective_chain`): with the
passive joints locked the arm is a chain of effective segments between consecutive active
joints. When every active joint is free over [-pi, pi] the workspace is an annulus in
closed form (Table 2.1 generalised to any n and n_p). With joint limits the area and the
boundary are numerical: exact two-segment geometry when two joints are active, a polar
raster (``raster`` cells, default 400 x 1440) for three or more.

Conventions that the text leaves open, chosen here:

- reachability: where some point is not reachable, d_Ip is taken as 0 and the loss as 1
  (this is what makes Figure 2.5 discontinuous and Figure 2.4 continuous, as the text
  says); a disk-shaped workspace (inner radius 0) has only its outer circle as boundary.
- manipulability: configurations where the full arm is singular (w(q) <= 1e-12 reach^2, a
  set of measure zero) are left out of the average (2.3); the midpoint grid over a free
  joint never holds its 0 or +-pi, so in practice nothing is left out there. w does not
  depend on q1, so an active joint 1 is not averaged over (exact, and a factor N cheaper).
- a measure that does not depend on the locking angles (workspace or manipulability with
  joint 1 passive) gives ``indifferent=True``; ties are broken towards the angle closest
  to 0 (the extended joint), then towards the larger angle: an arm with symmetric limits
  has mirror-image optima +-q* (e.g. the UARM's workspace with joint 2 passive), and the
  positive one is reported.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from uarm_ros.analysis.effective_chain import (
    DEFAULT_RASTER,
    EffectiveChain,
    Workspace,
    annulus_radii,
    annulus_signed_distance,
    effective_segments,
)
from uarm_ros.model import Arm
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]
Measure = Literal["workspace", "reachability", "manipulability"]
MEASURES: tuple[str, ...] = ("workspace", "reachability", "manipulability")

_SINGULAR = 1e-12        # w(q) <= this * reach^2 is a singular configuration
_REACH_TOL = 1e-12       # a point is reached if its signed distance >= -this * reach
_FLAT = 1e-9             # a loss curve flatter than this is "indifferent"
_AVG_BUDGET = 50_000     # configurations per locking vector in the average (2.3), by default
_CHUNK = 2_000_000       # configurations held in memory at once


class DexterityError(ValueError):
    """A dexterity question that cannot be answered as asked; the message says why."""


class NotFaultTolerantError(DexterityError):
    """Some points cannot be reached for any locking angle (section 2.3, [38])."""

    def __init__(self, message: str, points: Sequence[int]) -> None:
        super().__init__(message)
        self.points = tuple(points)   # 0-based indices into the points given


@dataclass(frozen=True, eq=False)
class DexterityResult:
    """The optimal locking angles of the passive joints for one measure (2.2).

    ``grid`` holds the scanned angles per passive joint and ``loss`` the loss on that grid
    (shape ``tuple(len(g) for g in grid)``); both are empty/None when n_p > 2 (random
    multi-start search). ``reachable`` lists the [lo, hi] ranges (rad) of the one passive
    joint's locking angle that reach every point; ``reachable_mask`` marks them on the grid.
    """

    measure: str
    passive: tuple[int, ...]
    optimal_lock: Array
    loss_at_optimum: float
    grid: tuple[Array, ...]
    loss: Array | None
    indifferent: bool
    method: str
    points: Array | None = None
    reachable: tuple[tuple[float, float], ...] | None = None
    reachable_mask: NDArray[np.bool_] | None = None
    average_grid: int | None = None


# ---------------------------------------------------------------- validation
def _one_based(idx: Sequence[int]) -> list[int]:
    return [int(i) + 1 for i in idx]


def _passive(arm: Arm, passive: Sequence[int], allow_empty: bool = False) -> tuple[int, ...]:
    try:
        idx = [int(j) for j in passive]
    except (TypeError, ValueError):
        raise DexterityError(
            f"passive: {passive!r}; give a sequence of 0-based joint indices 0..{arm.n - 1}"
        ) from None
    if not idx and not allow_empty:
        raise DexterityError(
            f"passive: no passive joint given; give 1..{arm.n - 1} of the 0-based joints "
            f"0..{arm.n - 1}"
        )
    bad = [j for j in idx if not 0 <= j < arm.n]
    if bad:
        raise DexterityError(
            f"passive: joint index {bad[0]} out of range; 0-based indices are 0..{arm.n - 1} "
            f"(joints 1..{arm.n}) for this {arm.n}-link arm"
        )
    if len(set(idx)) != len(idx):
        raise DexterityError(f"passive: {idx} lists a joint twice")
    if len(idx) == arm.n:
        raise DexterityError(
            f"passive: all {arm.n} joints are passive; at least one joint must be active"
        )
    return tuple(idx)


def _roles(arm: Arm, passive: Sequence[int], q_lock: ArrayLike
           ) -> tuple[tuple[int, ...], Array]:
    """Sorted passive joints and their locking angles, checked against the joint limits."""
    p = _passive(arm, passive)
    q = np.asarray(q_lock, dtype=float).reshape(-1)
    if q.size != len(p):
        raise DexterityError(
            f"q_lock: {q.size} angle(s) for {len(p)} passive joint(s) {_one_based(p)}; "
            "give one locking angle (rad) per passive joint, in the order of passive"
        )
    if not np.all(np.isfinite(q)):
        raise DexterityError(f"q_lock: {q.tolist()} must be finite (rad)")
    order = np.argsort(p)
    p_sorted = tuple(p[i] for i in order)
    q_sorted = q[order]
    _check_in_limits(arm, p_sorted, q_sorted[None, :])
    return p_sorted, q_sorted


def _check_in_limits(arm: Arm, passive: tuple[int, ...], q_lock: Array) -> None:
    lim = arm.joint_limits()[list(passive)]
    for k, j in enumerate(passive):
        lo, hi = lim[k]
        bad = (q_lock[:, k] < lo - 1e-12) | (q_lock[:, k] > hi + 1e-12)
        if np.any(bad):
            v = float(q_lock[np.argmax(bad), k])
            raise DexterityError(
                f"q_lock: joint {j + 1} locked at {float(rad_to_deg(v)):.6g} deg, outside its "
                f"limits [{float(rad_to_deg(lo)):.6g}, {float(rad_to_deg(hi)):.6g}] deg"
            )


def _points(points: ArrayLike | None) -> Array:
    if points is None:
        raise DexterityError("points: reachability needs the Cartesian points, shape (P, 2), m")
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1 and pts.size == 2:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise DexterityError(f"points: shape {pts.shape}; expected (P, 2): x, y in metres")
    if pts.shape[0] == 0:
        raise DexterityError("points: no points given; reachability needs at least one (x, y)")
    if not np.all(np.isfinite(pts)):
        raise DexterityError("points: every coordinate must be finite (m)")
    return pts


def _describe(pts: Array, which: Iterable[Any]) -> str:
    return ", ".join(f"{i + 1} ({pts[i, 0]:.6g}, {pts[i, 1]:.6g})" for i in which)


# ----------------------------------------------------------------- workspace
def _active(arm: Arm, passive: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(j for j in range(arm.n) if j not in passive)


def _active_free(arm: Arm, passive: tuple[int, ...]) -> bool:
    lim = arm.joint_limits()[list(_active(arm, passive))]
    return bool(np.all(lim[:, 1] - lim[:, 0] >= 2 * np.pi - 1e-12))


def effective_chain(arm: Arm, passive: Sequence[int], q_lock: ArrayLike) -> EffectiveChain:
    """The arm with ``passive`` locked at ``q_lock`` as a chain of effective segments
    (Table 2.1, (2.8)): base point, segment lengths and active-joint ranges."""
    p, q = _roles(arm, passive, q_lock)
    return EffectiveChain.of_arm(arm.lengths, arm.joint_limits(), p, q)


def workspace(arm: Arm, passive: Sequence[int], q_lock: ArrayLike, *,
              raster: tuple[int, int] = DEFAULT_RASTER) -> Workspace:
    """The reachable workspace of the arm with ``passive`` locked at ``q_lock``."""
    return Workspace(effective_chain(arm, passive, q_lock), raster)


@lru_cache(maxsize=32)
def _full_workspace_cached(lengths: tuple[float, ...], limits: tuple[tuple[float, float], ...],
                           raster: tuple[int, int]) -> Workspace:
    chain = EffectiveChain.of_arm(np.array(lengths), np.array(limits), (), np.zeros(0))
    return Workspace(chain, raster)


def full_workspace(arm: Arm, *, raster: tuple[int, int] = DEFAULT_RASTER) -> Workspace:
    """The workspace of the fully actuated arm (cached per arm geometry and raster)."""
    lim = tuple((float(a), float(b)) for a, b in arm.joint_limits())
    return _full_workspace_cached(tuple(float(v) for v in arm.lengths), lim, tuple(raster))


def workspace_area(arm: Arm, passive: Sequence[int], q_lock: ArrayLike, *,
                   raster: tuple[int, int] = DEFAULT_RASTER) -> float:
    """V_Ip(q_p), m^2: the workspace area with the passive joints locked (2.7)."""
    return workspace(arm, passive, q_lock, raster=raster).area()


def full_workspace_area(arm: Arm, *, raster: tuple[int, int] = DEFAULT_RASTER) -> float:
    """V, m^2: the fully actuated arm's workspace area (2.6)."""
    return full_workspace(arm, raster=raster).area()


def relative_workspace_loss(arm: Arm, passive: Sequence[int], q_lock: ArrayLike, *,
                            raster: tuple[int, int] = DEFAULT_RASTER) -> float:
    """1 - V_Ip(q_p) / V, the relative workspace loss (2.4)."""
    p, q = _roles(arm, passive, q_lock)
    return float(_workspace_loss_many(arm, p, q[None, :], raster)[0])


def _workspace_loss_many(arm: Arm, p: tuple[int, ...], Q: Array,
                         raster: tuple[int, int]) -> Array:
    v = full_workspace_area(arm, raster=raster)
    if _active_free(arm, p):       # closed form, all locking vectors at once
        _, r, _ = effective_segments(arm.lengths, p, Q)
        inner, outer = annulus_radii(r)
        area = np.pi * (outer ** 2 - inner ** 2)
    else:
        limits = arm.joint_limits()
        area = np.array([Workspace(EffectiveChain.of_arm(arm.lengths, limits, p, q),
                                   raster).area() for q in Q])
    return 1.0 - area / v


# -------------------------------------------------------------- reachability
def _signed_many(arm: Arm, p: tuple[int, ...], Q: Array, pts: Array,
                 raster: tuple[int, int]) -> Array:
    """(K, P) signed distances of the points to the workspace for each locking vector."""
    if _active_free(arm, p):
        base, r, _ = effective_segments(arm.lengths, p, Q)
        inner, outer = annulus_radii(r)
        return annulus_signed_distance(base, inner, outer, pts)
    limits = arm.joint_limits()
    return np.stack([Workspace(EffectiveChain.of_arm(arm.lengths, limits, p, q),
                               raster).signed_distance(pts) for q in Q])


def _full_reachability(arm: Arm, pts: Array, raster: tuple[int, int]) -> float:
    """d of (2.10), after checking that every point is in the full arm's workspace."""
    ws = full_workspace(arm, raster=raster)
    s = ws.signed_distance(pts)
    tol = _REACH_TOL * float(arm.lengths.sum())
    out = np.nonzero(s < -tol)[0]
    if out.size:
        inner, outer = annulus_radii(arm.lengths)
        if ws.kind != "annulus":
            where = f"reach {outer:.6g} m, with the joint limits"
        elif inner > 0:
            where = f"the annulus {inner:.6g} m <= |x| <= {outer:.6g} m around the base"
        else:
            where = f"the disk |x| <= {outer:.6g} m around the base"
        raise DexterityError(
            f"point(s) {_describe(pts, out)} m outside the full arm's workspace ({where}); "
            "no arm with passive joints can reach them"
        )
    d = float(np.sum(np.maximum(s, 0.0)))
    if d <= tol:
        raise DexterityError(
            "every point lies on the full arm's workspace boundary (d = 0 in (2.10)); the "
            "relative reachability loss needs d != 0"
        )
    return d


def _reach_tol(arm: Arm) -> float:
    return _REACH_TOL * float(arm.lengths.sum())


def boundary_distance(arm: Arm, passive: Sequence[int], q_lock: ArrayLike,
                      points: ArrayLike, *,
                      raster: tuple[int, int] = DEFAULT_RASTER) -> Array:
    """||X_i - B_i(q_p)|| of (2.9) for each point, m, signed: + reachable, - not."""
    p, q = _roles(arm, passive, q_lock)
    return _signed_many(arm, p, q[None, :], _points(points), raster)[0]


def reachability(arm: Arm, passive: Sequence[int], q_lock: ArrayLike, points: ArrayLike, *,
                 raster: tuple[int, int] = DEFAULT_RASTER) -> float:
    """d_Ip(q_p) of (2.9), m: the sum of the points' distances to the nearest workspace
    boundary; 0 if some point is not reachable at this q_p (module docstring)."""
    p, q = _roles(arm, passive, q_lock)
    pts = _points(points)
    _full_reachability(arm, pts, raster)
    s = _signed_many(arm, p, q[None, :], pts, raster)[0]
    return float(np.sum(s)) if np.all(s >= -_reach_tol(arm)) else 0.0


def full_reachability(arm: Arm, points: ArrayLike, *,
                      raster: tuple[int, int] = DEFAULT_RASTER) -> float:
    """d of (2.10), m: the fully actuated arm's reachability of the points."""
    return _full_reachability(arm, _points(points), raster)


def relative_reachability_loss(arm: Arm, passive: Sequence[int], q_lock: ArrayLike,
                               points: ArrayLike, *,
                               raster: tuple[int, int] = DEFAULT_RASTER) -> float:
    """1 - d_Ip(q_p) / d, the relative reachability loss (2.10); 1 where some point is
    not reachable."""
    p, q = _roles(arm, passive, q_lock)
    pts = _points(points)
    d = _full_reachability(arm, pts, raster)
    loss, _, _ = _reach_loss_many(arm, p, q[None, :], pts, d, raster)
    return float(loss[0])


def _reach_loss_many(arm: Arm, p: tuple[int, ...], Q: Array, pts: Array, d: float,
                     raster: tuple[int, int]) -> tuple[Array, NDArray[np.bool_], Array]:
    """Loss (K,), all-reached mask (K,) and signed distances (K, P)."""
    s = _signed_many(arm, p, Q, pts, raster)
    ok = np.all(s >= -_reach_tol(arm), axis=1)
    loss = np.where(ok, 1.0 - np.sum(np.maximum(s, 0.0), axis=1) / d, 1.0)
    return loss, ok, s


def _intervals(axis: Array, margin: Callable[[float], float], values: Array
               ) -> tuple[tuple[float, float], ...]:
    """Ranges of the axis where margin >= 0, from its grid values refined by brentq."""
    ok = values >= 0
    out: list[tuple[float, float]] = []
    k = 0
    while k < axis.size:
        if not ok[k]:
            k += 1
            continue
        start = k
        while k + 1 < axis.size and ok[k + 1]:
            k += 1
        lo = float(axis[start]) if start == 0 else float(
            optimize.brentq(margin, axis[start - 1], axis[start], xtol=1e-13))
        hi = float(axis[k]) if k == axis.size - 1 else float(
            optimize.brentq(margin, axis[k], axis[k + 1], xtol=1e-13))
        out.append((lo, hi))
        k += 1
    return tuple(out)


def reachable_ranges(arm: Arm, passive: Sequence[int], points: ArrayLike, *,
                     grid: int = 721, raster: tuple[int, int] = DEFAULT_RASTER
                     ) -> tuple[tuple[float, float], ...]:
    """Ranges [lo, hi] (rad) of the one passive joint's locking angle, within its limits,
    for which every point is reachable (section 2.3). The joint's range is scanned on
    ``grid`` equally spaced angles and each end refined by root finding; a free joint's
    range is [-pi, pi], so a range across +-pi comes back as two.

    Raises NotFaultTolerantError if no angle reaches every point."""
    p = _passive(arm, passive)
    if len(p) != 1:
        raise DexterityError(
            f"reachable_ranges: {len(p)} passive joints; ranges are for one passive joint "
            "(use optimal_lock(...).reachable_mask for two)"
        )
    result = optimal_lock(arm, p, "reachability", points, grid=grid, raster=raster)
    assert result.reachable is not None
    return result.reachable


# ------------------------------------------------------------ manipulability
def _jacobian_columns(lengths: Array, Q: Array) -> tuple[Array, Array]:
    """x and y rows of the tip Jacobian (2.16) for a batch Q (..., n): each (..., n)."""
    phi = np.cumsum(Q, axis=-1)
    lx = lengths * np.cos(phi)
    ly = lengths * np.sin(phi)
    jx = -np.flip(np.cumsum(np.flip(ly, -1), axis=-1), -1)
    jy = np.flip(np.cumsum(np.flip(lx, -1), axis=-1), -1)
    return jx, jy


def _w(jx: Array, jy: Array, cols: Sequence[int]) -> Array:
    """sqrt(det(J J^T)) of the chosen columns, as the root of the sum of squared 2x2
    minors (Cauchy-Binet: no cancellation near singularities; (2.17) is this sum)."""
    c = list(cols)
    if len(c) < 2:
        return np.zeros(jx.shape[:-1])
    i, j = np.triu_indices(len(c), k=1)
    ci, cj = np.asarray(c)[i], np.asarray(c)[j]
    minors = jx[..., ci] * jy[..., cj] - jx[..., cj] * jy[..., ci]
    return np.sqrt(np.sum(minors ** 2, axis=-1))


def manipulability_many(arm: Arm, Q: ArrayLike, passive: Sequence[int] = ()) -> Array:
    """w(q) (2.11), or w_Ip(q) (2.13) with the passive columns deleted (2.12), for each
    row of Q (N, n): an (N,) array."""
    Qa = np.asarray(Q, dtype=float)
    if Qa.ndim != 2 or Qa.shape[1] != arm.n:
        raise DexterityError(f"Q: shape {Qa.shape}; expected (N, {arm.n}) joint angles (rad)")
    p = _passive(arm, passive, allow_empty=True)
    jx, jy = _jacobian_columns(arm.lengths, Qa)
    return _w(jx, jy, _active(arm, p))


def manipulability(arm: Arm, q: ArrayLike, passive: Sequence[int] = ()) -> float:
    """w(q) (2.11), or w_Ip(q) (2.13) with the columns of the passive joints deleted."""
    qa = np.asarray(q, dtype=float)
    if qa.shape != (arm.n,):
        raise DexterityError(f"q: shape {qa.shape}; expected ({arm.n},) joint angles (rad)")
    return float(manipulability_many(arm, qa[None, :], passive)[0])


def relative_manipulability_loss(arm: Arm, q: ArrayLike, passive: Sequence[int]) -> float:
    """1 - w_Ip(q) / w(q), the relative manipulability loss (2.14)."""
    p = _passive(arm, passive)
    w = manipulability(arm, q)
    if w <= _SINGULAR * float(arm.lengths.sum()) ** 2:
        q_deg = np.round(rad_to_deg(np.asarray(q, dtype=float)), 6).tolist()
        raise DexterityError(
            f"q = {q_deg} deg is a singular configuration of the "
            "full arm (w(q) = 0); (2.14) is undefined there (the average (2.3) leaves such "
            "configurations out)"
        )
    return 1.0 - manipulability(arm, q, p) / w


def _average_axes(arm: Arm, p: tuple[int, ...], points_per_joint: int | None
                  ) -> tuple[tuple[int, ...], list[Array], int]:
    """Joints averaged over in (2.3) (the active ones but joint 1, on which w does not
    depend), their midpoint grids over the joint limits, and the points per joint."""
    joints = tuple(j for j in _active(arm, p) if j != 0)
    if not joints:
        return joints, [], 1
    n = points_per_joint
    if n is None:
        n = int(min(360, max(8, round(_AVG_BUDGET ** (1.0 / len(joints))))))
    if n < 1:
        raise DexterityError(f"average grid: {n} points per joint; need at least 1")
    lim = arm.joint_limits()
    axes = [lim[j, 0] + (np.arange(n) + 0.5) * (lim[j, 1] - lim[j, 0]) / n for j in joints]
    return joints, axes, n


def _manip_loss_many(arm: Arm, p: tuple[int, ...], Q: Array, points_per_joint: int | None
                     ) -> tuple[Array, int]:
    """The averaged relative manipulability loss (2.3) for each row of Q (K, n_p)."""
    if 0 in p:   # w and w_Ip do not depend on q1: evaluate each distinct rest of Q once
        Q0 = Q.copy()
        Q0[:, p.index(0)] = 0.0
        uniq, inverse = np.unique(Q0, axis=0, return_inverse=True)
        if uniq.shape[0] < Q.shape[0]:
            loss, n = _manip_loss_many(arm, p, uniq, points_per_joint)
            return loss[np.ravel(inverse)], n
    joints, axes, n = _average_axes(arm, p, points_per_joint)
    if axes:
        mesh = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    else:
        mesh = np.zeros((1, 0))
    G = mesh.shape[0]
    active = _active(arm, p)
    floor = _SINGULAR * float(arm.lengths.sum()) ** 2
    out = np.empty(Q.shape[0])
    step = max(1, _CHUNK // G)
    for k0 in range(0, Q.shape[0], step):
        Qk = Q[k0:k0 + step]
        full = np.zeros((Qk.shape[0], G, arm.n))
        full[:, :, list(p)] = Qk[:, None, :]
        if joints:
            full[:, :, list(joints)] = mesh[None, :, :]
        jx, jy = _jacobian_columns(arm.lengths, full)
        w = _w(jx, jy, range(arm.n))
        w_p = _w(jx, jy, active)
        regular = w > floor
        if not np.all(regular.any(axis=1)):
            raise DexterityError(
                "every configuration of the averaging grid is singular for the full arm "
                "(w = 0); (2.3) is undefined: use a finer or shifted grid"
            )
        ratio = np.where(regular, w_p / np.where(regular, w, 1.0), 0.0)
        out[k0:k0 + step] = 1.0 - ratio.sum(axis=1) / regular.sum(axis=1)
    return out, n


def averaged_manipulability_loss(arm: Arm, passive: Sequence[int], q_lock: ArrayLike, *,
                                 points_per_joint: int | None = None) -> float:
    """The relative manipulability loss (2.14) averaged over the active joints' angles
    (2.3), (2.24): mean over a midpoint grid of ``points_per_joint`` angles per active
    joint over its limits (default: 360 for one averaged joint, about 50 000 configurations
    in all for more). Singular configurations of the full arm are left out."""
    p, q = _roles(arm, passive, q_lock)
    return float(_manip_loss_many(arm, p, q[None, :], points_per_joint)[0][0])


# ------------------------------------------------------------------ optimiser
def lock_losses(arm: Arm, passive: Sequence[int], measure: str, q_locks: ArrayLike,
                points: ArrayLike | None = None, *, points_per_joint: int | None = None,
                raster: tuple[int, int] = DEFAULT_RASTER) -> Array:
    """The relative loss of ``measure`` for each row of ``q_locks`` (K, n_p): (2.4),
    (2.10) or the averaged (2.14); one call, vectorised where the closed forms allow."""
    p = _passive(arm, passive)
    Q = np.asarray(q_locks, dtype=float)
    if Q.ndim == 1 and len(p) == 1:
        Q = Q[:, None]
    if Q.ndim != 2 or Q.shape[1] != len(p):
        raise DexterityError(f"q_locks: shape {Q.shape}; expected (K, {len(p)}) angles (rad)")
    order = np.argsort(p)
    p_sorted, Q = tuple(p[i] for i in order), Q[:, order]
    _check_in_limits(arm, p_sorted, Q)
    return _loss_function(arm, p_sorted, measure, points, points_per_joint, raster).loss(Q)


def _loss_function(arm: Arm, p: tuple[int, ...], measure: str, points: ArrayLike | None,
                   points_per_joint: int | None, raster: tuple[int, int]) -> _Objective:
    if measure not in MEASURES:
        raise DexterityError(f"measure: {measure!r}; allowed: {', '.join(MEASURES)}")
    if measure != "reachability" and points is not None:
        raise DexterityError(f"points are used only with measure='reachability', not {measure!r}")
    how = Workspace(EffectiveChain.of_arm(arm.lengths, arm.joint_limits(), p, np.zeros(len(p))),
                    raster).method
    if measure == "workspace":
        return _Objective(lambda Q: (_workspace_loss_many(arm, p, Q, raster), None),
                          f"workspace: {how}")
    if measure == "manipulability":
        _, _, n = _average_axes(arm, p, points_per_joint)
        return _Objective(lambda Q: (_manip_loss_many(arm, p, Q, points_per_joint)[0], None),
                          f"manipulability: midpoint grid of {n} angles per averaged active "
                          "joint", average_grid=n)
    pts = _points(points)
    d = _full_reachability(arm, pts, raster)
    tol = _reach_tol(arm)

    def evaluate(Q: Array) -> tuple[Array, Array | None]:
        loss, _, s = _reach_loss_many(arm, p, Q, pts, d, raster)
        return loss, s

    return _Objective(evaluate, f"reachability: {how}", points=pts, tol=tol)


@dataclass(frozen=True)
class _Objective:
    """A batch loss Q (K, n_p) -> (loss (K,), signed distances (K, P) or None)."""

    evaluate: Callable[[Array], tuple[Array, Array | None]]
    method: str
    points: Array | None = None
    tol: float = 0.0
    average_grid: int | None = None

    def loss(self, Q: Array) -> Array:
        return self.evaluate(Q)[0]

    def scalar(self, x: Array) -> float:
        return float(self.evaluate(np.reshape(x, (1, -1)))[0][0])

    def margin(self, x: Array) -> float:
        """min_i signed distance + tol: >= 0 where every point is reached."""
        s = self.evaluate(np.reshape(x, (1, -1)))[1]
        assert s is not None
        return float(s.min() + self.tol)


def _tie_break(loss: Array, points: Array, mask: NDArray[np.bool_] | None = None) -> int:
    """Index of the minimum; ties (to 1e-9) go to the point nearest the zero angle, then
    (mirror images such as +-q*) to the larger angles."""
    vals = np.where(mask, loss, np.inf) if mask is not None else loss
    best = float(np.min(vals))
    tied = np.nonzero(vals <= best + _FLAT * max(1.0, abs(best)))[0]
    norm = np.linalg.norm(points[tied], axis=1)
    tied = tied[norm <= norm.min() + 1e-9]
    last = int(np.lexsort(points[tied].T[::-1])[-1])
    return int(tied[last])


def _mesh(axes: Sequence[Array]) -> Array:
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def optimal_lock(arm: Arm, passive: Sequence[int], measure: str,
                 points: ArrayLike | None = None, *, grid: int | None = None,
                 points_per_joint: int | None = None,
                 raster: tuple[int, int] = DEFAULT_RASTER, starts: int = 16,
                 seed: int = 0) -> DexterityResult:
    """The locking angles q_p* minimising the relative loss of ``measure`` (2.2), within the
    passive joints' limits (default [-pi, pi]).

    n_p <= 2: exhaustive search on ``grid`` equally spaced angles per passive joint
    (default 721, i.e. 0.5 deg, for one; 121, 3 deg, for two; 73 and 25 when the workspace
    needs the raster, i.e. three or more limited active joints), then a bounded refinement
    (Brent for one joint, Powell for two) inside the grid cells around the best point.
    n_p > 2: ``32 * starts`` random locking vectors (``seed``) and the zero vector, then
    bounded Powell from the ``starts`` best. ``measure="reachability"`` needs ``points``
    (P, 2) and searches only where every point is reachable; it raises
    NotFaultTolerantError when no angle reaches them all, and DexterityError for a point
    outside the full arm's workspace. ``points_per_joint`` sets the averaging grid of
    (2.3) (manipulability); ``raster`` the numerical workspace of limited arms.
    """
    p = tuple(sorted(_passive(arm, passive)))
    n_p = len(p)
    obj = _loss_function(arm, p, measure, points, points_per_joint, raster)
    lim = arm.joint_limits()[list(p)]
    reach = measure == "reachability"
    if n_p > 2:
        return _multistart(obj, arm, p, measure, lim, starts, seed)
    if grid is None:    # a raster workspace costs ~0.1 s per locking vector: a coarser scan
        coarse = measure != "manipulability" and "raster" in obj.method
        n_grid = (73 if coarse else 721) if n_p == 1 else (25 if coarse else 121)
    else:
        n_grid = int(grid)
    if n_grid < 2:
        raise DexterityError(f"grid: {n_grid} angles per passive joint; need at least 2")
    axes = tuple(np.linspace(lo, hi, n_grid) for lo, hi in lim)
    note = ""
    while True:
        mesh = _mesh(axes)
        flat, s = obj.evaluate(mesh)
        mask = None if s is None else np.all(s >= -obj.tol, axis=1)
        if s is None or mask is None or mask.any() or note:
            break
        x = _narrow_window(obj, mesh, s, lim, n_grid)
        if x is None:
            break
        axes = tuple(np.unique(np.append(a, xi)) for a, xi in zip(axes, x, strict=True))
        note = ", plus the narrow reachable window found between grid angles"
    reachable = None
    if s is not None and mask is not None:
        if not mask.any():
            _raise_not_fault_tolerant(arm, p, obj.points, s, lim)
        if n_p == 1:
            reachable = _intervals(axes[0], lambda x: obj.margin(np.array([x])),
                                   s.min(axis=1) + obj.tol)
    indifferent = bool(np.ptp(flat[mask] if mask is not None else flat) <= _FLAT)
    k = _tie_break(flat, mesh, mask)
    x_best, f_best = mesh[k].copy(), float(flat[k])
    if not indifferent:
        x_best, f_best = _refine(obj, k, axes, x_best, f_best)
    scan = flat.reshape(tuple(a.size for a in axes))
    desc = (f"{obj.method}; exhaustive grid of {n_grid} angles per passive joint{note}, refined "
            + ("by bounded Brent" if n_p == 1 else "by bounded Powell"))
    return DexterityResult(
        measure=measure, passive=p, optimal_lock=x_best, loss_at_optimum=f_best, grid=axes,
        loss=scan, indifferent=indifferent, method=desc, points=obj.points,
        reachable=reachable if reach else None,
        reachable_mask=None if mask is None else mask.reshape(scan.shape),
        average_grid=obj.average_grid)


def _multistart(obj: _Objective, arm: Arm, p: tuple[int, ...], measure: str, lim: Array,
                starts: int, seed: int) -> DexterityResult:
    n_p = len(p)
    starts = max(int(starts), 1)
    rng = np.random.default_rng(seed)
    sample = lim[:, 0] + rng.random((32 * starts, n_p)) * (lim[:, 1] - lim[:, 0])
    sample = np.vstack([np.clip(np.zeros(n_p), lim[:, 0], lim[:, 1]), sample])
    vals, s = obj.evaluate(sample)
    mask = None if s is None else np.all(s >= -obj.tol, axis=1)
    if s is not None and mask is not None and not mask.any():
        _raise_not_fault_tolerant(arm, p, obj.points, s, lim)
    indifferent = bool(np.ptp(vals[mask] if mask is not None else vals) <= _FLAT)
    k0 = _tie_break(vals, sample, mask)
    x_best, f_best = sample[k0].copy(), float(vals[k0])
    if not indifferent:
        ranked = np.argsort(np.where(mask, vals, np.inf) if mask is not None else vals)
        bounds = [(float(lo), float(hi)) for lo, hi in lim]
        for k in ranked[:starts]:
            if mask is not None and not mask[k]:
                continue
            res = optimize.minimize(obj.scalar, sample[k], method="Powell", bounds=bounds)
            if res.fun < f_best:
                x_best, f_best = np.clip(res.x, lim[:, 0], lim[:, 1]), float(res.fun)
    return DexterityResult(
        measure=measure, passive=p, optimal_lock=x_best, loss_at_optimum=f_best, grid=(),
        loss=None, indifferent=indifferent, points=obj.points, average_grid=obj.average_grid,
        method=f"{obj.method}; {sample.shape[0]} random locking vectors (seed {seed}), "
               f"bounded Powell from the {starts} best")


def _refine(obj: _Objective, k: int, axes: tuple[Array, ...], x_best: Array,
            f_best: float) -> tuple[Array, float]:
    """Bounded local refinement inside the grid cells around grid point k."""
    idx = [int(i) for i in np.unravel_index(k, tuple(a.size for a in axes))]
    box = [(float(a[max(i - 1, 0)]), float(a[min(i + 1, a.size - 1)]))
           for a, i in zip(axes, idx, strict=True)]
    if len(axes) == 1:
        res = optimize.minimize_scalar(obj.scalar, bounds=box[0], method="bounded",
                                       options={"xatol": 1e-10})
        x, f = np.array([float(res.x)]), float(res.fun)
    else:
        res = optimize.minimize(obj.scalar, x_best, method="Powell", bounds=box,
                                options={"xtol": 1e-10, "ftol": 1e-14})
        x, f = np.asarray(res.x, dtype=float), float(res.fun)
    # keep the grid point unless the refinement is better by more than round-off
    return (x, f) if f < f_best - 1e-12 * max(1.0, abs(f_best)) else (x_best, f_best)


def _narrow_window(obj: _Objective, mesh: Array, s: Array, lim: Array,
                   n_grid: int) -> Array | None:
    """No grid point reaches every point: look around the grid point of best margin for
    a reachable window narrower than the grid step."""
    k = int(np.argmax(s.min(axis=1)))
    step = (lim[:, 1] - lim[:, 0]) / (n_grid - 1)
    box = [(float(max(lo, c - h)), float(min(hi, c + h)))
           for (lo, hi), c, h in zip(lim, mesh[k], step, strict=True)]
    res = optimize.minimize(lambda x: -obj.margin(x), mesh[k], method="Powell", bounds=box)
    return np.asarray(res.x, dtype=float) if -res.fun >= 0 else None


def _raise_not_fault_tolerant(arm: Arm, p: tuple[int, ...], pts: Array | None, s: Array,
                              lim: Array) -> None:
    """No scanned locking vector reaches every point: name the points never reached or,
    when each is reached alone (the usual case: a point the full arm reaches at q is
    reached with the passive joints locked at q_p), a pair that is never reached together."""
    assert pts is not None
    ok = s >= -_reach_tol(arm)
    ranges = "; ".join(f"joint {j + 1} in [{float(rad_to_deg(lo)):.6g}, "
                       f"{float(rad_to_deg(hi)):.6g}] deg" for j, (lo, hi) in zip(p, lim,
                                                                                 strict=True))
    tail = (f": with passive joints {_one_based(p)} the arm is not fault tolerant for this "
            "task (section 2.3)")
    never = np.nonzero(~ok.any(axis=0))[0]
    if never.size:
        raise NotFaultTolerantError(
            f"point(s) {_describe(pts, never)} m cannot be reached for any locking angle "
            f"({ranges}){tail}", never.tolist())
    for i in range(pts.shape[0]):
        for j in range(i + 1, pts.shape[0]):
            if not np.any(ok[:, i] & ok[:, j]):
                raise NotFaultTolerantError(
                    f"points {_describe(pts, (i, j))} m are each reachable, but no locking "
                    f"angle ({ranges}) reaches both together{tail}", [i, j])
    raise NotFaultTolerantError(
        f"no locking angle ({ranges}) reaches all the points together, although each pair "
        f"is reachable{tail}", list(range(pts.shape[0])))
