"""Controllability of the controlled joints (sections 4.3-4.4), checked before a motion starts.

Theorem 4.2 (strategy P): q_u is controllable at q if M_ua (n_a x n_a) has full rank.
Theorem 4.3 (strategy AP): q_c is controllable at q if M_ur (n_u x n_u) has full rank.
Strategy A: always controllable (the locked arm is fully actuated; M_aa is positive definite).

(4.32)-(4.35) restate the rank condition as rho_tau != 0, rho_tau being the product
of the singular values of the map from the active torques to the controlled
accelerations. Here that map is taken exactly, as the (c, a) block of M_S^-1, the
inverse of the active-and-unlocked sub-system's inertia matrix (locked joints
eliminated): for P it is W_ua of (4.12) (c = u), so rho_tau is (4.32); for AP it is
the inverse of Table 4.1's M_ac - M_ar M_ur^-1 M_uc. (The pseudo-inverse form
(4.29)-(4.31) printed for AP is not this map: it has rank n_u only.) By Jacobi's
complementary-minor identity, |det (M_S^-1)[c, a]| = |det M_ur| / det M_S, so
rho_tau != 0 exactly when M_ur (M_ua for P) is nonsingular, as (4.34) says.

Rank is numerical: a singular value sigma of the block counts as zero when
``sigma <= tol * ||M_S||_2`` (``tol`` is relative to the largest singular value of
the sub-system's inertia matrix, so it is independent of the arm's units and size).
One inertia evaluation and a few tiny SVDs: cheap enough to call before every motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm, JointRolesError, Motion, Strategy, submatrix
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

DEFAULT_TOL = 1e-9


class NotControllableError(ValueError):
    """The controlled joints of a motion are not controllable at the given configuration."""


@dataclass(frozen=True)
class Controllability:
    """Result of the rank test of Theorems 4.2/4.3 at one configuration.

    ``block`` names the matrix tested (``"M_aa"`` for A, ``"M_ua"`` for P, ``"M_ur"``
    for AP) and ``rank``/``required_rank`` its numerical and full rank;
    ``sigma_min`` is its smallest singular value over ||M_S||_2 (compare with ``tol``).
    ``rho_tau`` is the product of the singular values of the map tau_a -> qdd_c
    ((4.32) for P; 1 / det M_aa for A).
    """

    ok: bool
    strategy: Strategy
    rank: int
    required_rank: int
    rho_tau: float
    block: str
    sigma_min: float
    tol: float
    message: str


def _fmt_deg(q: Array) -> str:
    return "[" + ", ".join(f"{v:.2f}" for v in rad_to_deg(q)) + "] deg"


def _joints(idx: tuple[int, ...]) -> list[int]:
    return [i + 1 for i in idx]


def check_controllable(arm: Arm, q: ArrayLike, motion: Motion,
                       tol: float = DEFAULT_TOL) -> Controllability:
    """Rank condition of Theorems 4.2/4.3 and rho_tau != 0 (4.32)-(4.35) for ``motion`` at q (rad)."""
    if not (np.isfinite(tol) and 0 <= tol < 1):
        raise ValueError(f"tol: {tol}; a relative tolerance on singular values in [0, 1)")
    roles = motion.roles
    if roles.n != arm.n:
        raise JointRolesError(
            f"motion is for a {roles.n}-joint arm ({roles.label()}), the arm has {arm.n} joints"
        )
    q_ = np.asarray(q, dtype=float)
    if q_.shape != (arm.n,) or not np.all(np.isfinite(q_)):
        raise ValueError(f"q: expected {arm.n} finite joint angles in radians, got {q!r}")
    M = arm.inertia(q_)
    strategy = motion.strategy
    a, u, c, r = roles.active, motion.unlocked, motion.controlled, motion.remaining
    S = tuple(sorted(set(a) | set(u)))
    M_S = submatrix(M, S, S)
    scale = float(np.linalg.norm(M_S, 2))

    if strategy is Strategy.A:
        block, rows, cols = "M_aa", a, a
    elif strategy is Strategy.P:
        block, rows, cols = "M_ua", u, a
    else:
        block, rows, cols = "M_ur", u, r
    B = submatrix(M, rows, cols)
    sigma = np.linalg.svd(B, compute_uv=False) / scale
    required = min(B.shape)
    # A: the locked arm is fully actuated and M_aa positive definite (Property 1).
    rank = required if strategy is Strategy.A else int(np.count_nonzero(sigma > tol))

    pos = {j: k for k, j in enumerate(S)}
    M_S_inv = np.asarray(np.linalg.inv(M_S), dtype=np.float64)
    W_ca = submatrix(M_S_inv, [pos[j] for j in c], [pos[j] for j in a])   # tau_a -> qdd_c
    rho = float(np.prod(np.linalg.svd(W_ca, compute_uv=False)))

    what = (f"{strategy.value} motion controlling joints {_joints(c)}"
            f" (active {_joints(a)}, unlocked {_joints(u)}, locked {_joints(motion.locked)})")
    theorem = {Strategy.A: "fully actuated", Strategy.P: "Theorem 4.2",
               Strategy.AP: "Theorem 4.3"}[strategy]
    ok = rank == required
    if ok:
        message = (f"{what} is controllable at q = {_fmt_deg(q_)}: {block} has full rank"
                   f" {required} ({theorem}), rho_tau = {rho:.4g}")
    else:
        message = (f"{what} is not controllable at q = {_fmt_deg(q_)}: {block} (rows"
                   f" {_joints(rows)}, columns {_joints(cols)}) has rank {rank} < {required}"
                   f" ({theorem}; smallest singular value {sigma.min():.3g} x ||M|| <= tol"
                   f" {tol:g}), rho_tau = {rho:.3g} ~ 0 (4.35); move away from this"
                   " configuration or control other joints")
    return Controllability(ok=ok, strategy=strategy, rank=rank, required_rank=required,
                           rho_tau=rho, block=block, sigma_min=float(sigma.min()), tol=tol,
                           message=message)


def require_controllable(arm: Arm, q: ArrayLike, motion: Motion,
                         tol: float = DEFAULT_TOL) -> Controllability:
    """As :func:`check_controllable`, raising :class:`NotControllableError` when not controllable."""
    result = check_controllable(arm, q, motion, tol)
    if not result.ok:
        raise NotControllableError(result.message)
    return result
