"""Dynamic coupling between active and unlocked passive joints (section 3.3).

The acceleration gain matrix ``G_ua`` (3.21), the torque-to-acceleration matrix
``W_ua`` (3.34)-(3.35), the coupling indices ``rho_alpha`` (3.27) and ``rho_tau``
(3.37) at a configuration, and their statistics over the joint space (Table 3.2)
with the global indices (3.28)/(3.38) (Table 3.3), plus a design sweep (Example 3.3).

Joint sets are 0-based index tuples inside (1-based only in messages):

- ``active``: the active joints the index is taken over; any subset of the arm's
  actuated joints ("the coupling index can be defined between a subset of the
  active and the unlocked passive joints", section 3.3.1).
- ``unlocked``: the unlocked passive joints, ``n_u <= n_a``.
- every other joint is held (a locked passive joint, or an active joint left out of
  the subset): its row is dropped and its column multiplies a zero acceleration,
  so the matrices below are those of the *active-and-unlocked sub-system*
  ``S = active + unlocked``, with ``M_S = M[S, S]``. For G_ua, a subset of the
  active joints is exactly the text's "keep only their columns"; to look at some of
  the unlocked joints while the others stay unlocked, take rows of ``G_ua(M, a, u)``.

``G_ua`` and ``W_ua`` accept one inertia matrix ``(n, n)`` or a stack ``(..., n, n)``
and return ``(..., n_u, n_a)``: the grid statistics run them on whole grids at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm, JointRolesError, Link

Array = NDArray[np.float64]
Index = tuple[int, ...]
Kind = Literal["acceleration", "torque"]
Rule = Literal["trapezoid", "dissertation"]

KINDS: tuple[str, ...] = ("acceleration", "torque")
RULES: tuple[str, ...] = ("trapezoid", "dissertation")
DEFAULT_GRID = 360          # points per joint: 1 deg steps over a full turn
_CHUNK = 1 << 17            # configurations per inertia_many batch (memory bound)
_FULL_TURN = 2.0 * np.pi
_TURN_TOL = 1e-9


def _one_based(idx: Sequence[int]) -> list[int]:
    return [int(i) + 1 for i in idx]


def check_subsets(n: int, active: Sequence[int], unlocked: Sequence[int]) -> tuple[Index, Index]:
    """Validate 0-based ``active`` and ``unlocked`` joint sets of an n-joint arm.

    Returns them as sorted tuples. Raises :class:`JointRolesError` (a ValueError)
    naming the joints 1-based when a set is empty, repeats a joint, names a joint
    that does not exist, shares a joint with the other set, or when n_u > n_a.
    """
    sets: dict[str, Index] = {}
    for name, joints in (("active", active), ("unlocked", unlocked)):
        try:
            idx = tuple(int(j) for j in joints)
        except (TypeError, ValueError):
            raise JointRolesError(
                f"{name} joints {joints!r}: expected a sequence of 0-based joint indices"
            ) from None
        if not idx:
            raise JointRolesError(
                f"{name} joints: empty; the coupling index needs at least one {name} joint"
            )
        if len(set(idx)) != len(idx):
            raise JointRolesError(f"{name} joints {_one_based(idx)} list a joint twice")
        bad = [j for j in idx if not 0 <= j < n]
        if bad:
            raise JointRolesError(
                f"{name} joints {_one_based(bad)} do not exist; joints are numbered 1..{n}"
            )
        sets[name] = tuple(sorted(idx))
    a, u = sets["active"], sets["unlocked"]
    both = sorted(set(a) & set(u))
    if both:
        raise JointRolesError(
            f"joints {_one_based(both)} are both active and unlocked passive; a joint is either"
            " active (motor) or passive (brake)"
        )
    if len(u) > len(a):
        raise JointRolesError(
            f"{len(u)} unlocked passive joints {_one_based(u)} but {len(a)} active joints"
            f" {_one_based(a)}: the coupling index needs n_u <= n_a (section 3.1); lock"
            " some passive joints or take more active joints"
        )
    return a, u


def _blocks(M: ArrayLike, active: Sequence[int], unlocked: Sequence[int]
            ) -> tuple[Array, Array, Array, Array]:
    """M_aa, M_au, M_ua, M_uu of the active-and-unlocked sub-system (..., blocks)."""
    Ma = np.asarray(M, dtype=float)
    if Ma.ndim < 2 or Ma.shape[-1] != Ma.shape[-2]:
        raise ValueError(f"M: expected an (n, n) matrix or an (..., n, n) stack, got {Ma.shape}")
    a, u = check_subsets(Ma.shape[-1], active, unlocked)
    ia = np.asarray(a, dtype=np.intp)
    iu = np.asarray(u, dtype=np.intp)
    return (Ma[..., ia[:, None], ia[None, :]], Ma[..., ia[:, None], iu[None, :]],
            Ma[..., iu[:, None], ia[None, :]], Ma[..., iu[:, None], iu[None, :]])


def _t(X: ArrayLike) -> Array:
    return np.swapaxes(_f64(X), -1, -2)


def _f64(X: ArrayLike) -> Array:
    """As float64 (a no-op for the float64 arrays of numpy.linalg; keeps the types exact)."""
    return np.asarray(X, dtype=np.float64)


def G_ua(M: ArrayLike, active: Sequence[int], unlocked: Sequence[int]) -> Array:
    """Acceleration gain matrix G_ua = -M_uu^-1 M_ua (3.21), shape (..., n_u, n_a)."""
    _, _, M_ua, M_uu = _blocks(M, active, unlocked)
    return -_f64(np.linalg.solve(M_uu, M_ua))


def W_uu(M: ArrayLike, active: Sequence[int], unlocked: Sequence[int]) -> Array:
    """W_uu = (M_uu - M_ua M_aa^-1 M_au)^-1 (3.34), of the active-and-unlocked sub-system."""
    M_aa, M_au, M_ua, M_uu = _blocks(M, active, unlocked)
    return _f64(np.linalg.inv(M_uu - M_ua @ _f64(np.linalg.solve(M_aa, M_au))))


def W_ua(M: ArrayLike, active: Sequence[int], unlocked: Sequence[int]) -> Array:
    """Torque-to-acceleration matrix W_ua = -W_uu M_ua M_aa^-1 (3.35), shape (..., n_u, n_a).

    Built from the blocks of the active-and-unlocked sub-system (held joints removed),
    so it equals the (u, a) block of M_S^-1.
    """
    M_aa, M_au, M_ua, M_uu = _blocks(M, active, unlocked)
    X = _f64(np.linalg.solve(M_aa, M_au))      # M_aa^-1 M_au; M symmetric: X^T = M_ua M_aa^-1
    return -_f64(np.linalg.solve(M_uu - M_ua @ X, _t(X)))


def singular_value_product(X: ArrayLike) -> Array:
    """Product of the min(rows, cols) singular values of X (..., r, c), shape (...).

    |det X| when square, the row (column) norm for a single row (column), the SVD
    otherwise: exact in each case, and cheap on stacks.
    """
    Xa = np.asarray(X, dtype=float)
    r, c = Xa.shape[-2:]
    if r == 1:
        return np.linalg.norm(Xa[..., 0, :], axis=-1)
    if c == 1:
        return np.linalg.norm(Xa[..., :, 0], axis=-1)
    if r == c:
        return np.abs(np.linalg.det(Xa))
    return np.prod(np.linalg.svd(Xa, compute_uv=False), axis=-1)


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(
            f"kind: {kind!r}; allowed: 'acceleration' (rho_alpha, (3.27)) or"
            " 'torque' (rho_tau, (3.37))"
        )


def coupling_index(M: ArrayLike, active: Sequence[int], unlocked: Sequence[int],
                   kind: Kind = "acceleration") -> Array:
    """rho_alpha (3.27) or rho_tau (3.37) of each M in a stack (..., n, n): shape (...)."""
    _check_kind(kind)
    gain = G_ua if kind == "acceleration" else W_ua
    return singular_value_product(gain(M, active, unlocked))


def rho_alpha(arm: Arm, q: ArrayLike, active: Sequence[int], unlocked: Sequence[int]) -> float:
    """Acceleration coupling index rho_alpha(q) = prod of the n_u singular values of G_ua (3.27)."""
    return float(coupling_index(arm.inertia(q), active, unlocked, "acceleration"))


def rho_tau(arm: Arm, q: ArrayLike, active: Sequence[int], unlocked: Sequence[int]) -> float:
    """Torque coupling index rho_tau(q) = prod of the n_u singular values of W_ua (3.37)."""
    return float(coupling_index(arm.inertia(q), active, unlocked, "torque"))


def index_at(arm: Arm, q: ArrayLike, active: Sequence[int], unlocked: Sequence[int],
             kind: Kind = "acceleration") -> float:
    """rho_alpha (3.27) or rho_tau (3.37) at one configuration q (rad)."""
    return float(coupling_index(arm.inertia(q), active, unlocked, kind))


# ------------------------------------------------------------------ statistics
@dataclass(frozen=True, eq=False)
class CouplingStats:
    """Statistics of a coupling index over a joint-space region (Tables 3.2 and 3.3).

    ``axes[k]`` holds the sample angles (rad) of joint k + 2 (joint 1 is not
    gridded: M does not depend on q1) and ``values`` the index on their product
    grid, shape ``(grid,) * (n - 1)``, ``values[i2, i3, ...]``. ``region`` is the
    (n - 1, 2) range of joints 2..n (rad). ``q_max``/``q_min`` are configurations
    (rad) where the extremes occur, with q1 at the middle of its range.
    """

    kind: str
    active: Index
    unlocked: Index
    max: float
    min: float
    avg: float
    std: float
    global_index: float     # (3.28) / (3.38): mean of rho^2 over the region
    grid: int
    rule: str
    region: Array
    axes: tuple[Array, ...]
    values: Array
    q_max: Array
    q_min: Array

    def as_dict(self) -> dict[str, float | int]:
        """The CLI's JSON fields: max, min, avg, std, global, grid."""
        return {"max": self.max, "min": self.min, "avg": self.avg, "std": self.std,
                "global": self.global_index, "grid": self.grid}


def _region(arm: Arm, limits: ArrayLike | None) -> Array:
    """(n, 2) ranges (rad): ``limits`` if given, else the arm's limits, else [-pi, pi]."""
    region = arm.joint_limits() if limits is None else np.array(limits, dtype=float)
    if region.shape != (arm.n, 2):
        raise ValueError(
            f"limits: expected one (lower, upper) pair in radians per joint, shape ({arm.n}, 2),"
            f" got {region.shape} (joint 1's row is not used: M does not depend on q1)"
        )
    for j in range(1, arm.n):
        lo, hi = region[j]
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"limits[joint {j + 1}]: ({lo}, {hi}) rad; need finite lower < upper")
        if hi - lo > _FULL_TURN + _TURN_TOL:
            raise ValueError(
                f"limits[joint {j + 1}]: span {np.rad2deg(hi - lo):.1f} deg exceeds a full turn;"
                " M is 2 pi-periodic in each angle, give at most 360 deg"
            )
    return region


def quadrature_axis(lo: float, hi: float, grid: int, rule: str = "trapezoid") -> tuple[Array, Array]:
    """Sample angles and quadrature weights (summing to 1) of one joint over [lo, hi]: a full
    turn gets the periodic rule (``grid`` points, no repeated end), a limited range ``linspace``
    with trapezoid weights; ``rule="dissertation"`` the plain grid mean of Tables 3.2/3.3."""
    if rule == "dissertation":
        return np.linspace(lo, hi, grid), np.full(grid, 1.0 / grid)
    if hi - lo >= _FULL_TURN - _TURN_TOL:       # a full turn: periodic, no repeated end
        return lo + (hi - lo) * np.arange(grid) / grid, np.full(grid, 1.0 / grid)
    w = np.full(grid, 1.0 / (grid - 1))
    w[0] = w[-1] = 0.5 / (grid - 1)
    return np.linspace(lo, hi, grid), w


def _weighted_mean(values: Array, weights: Sequence[Array]) -> float:
    out = values
    for w in weights:
        out = np.tensordot(w, out, axes=([0], [0]))
    return float(out)


def coupling_stats(arm: Arm, active: Sequence[int], unlocked: Sequence[int],
                   kind: Kind = "acceleration", grid: int = DEFAULT_GRID,
                   limits: ArrayLike | None = None, rule: Rule = "trapezoid") -> CouplingStats:
    """Max, min, mean, std and global index ((3.28) or (3.38)) of rho over the joint space.

    The region is ``limits`` ((n, 2) rad) if given, else the arm's joint limits,
    unlimited joints spanning [-pi, pi]. M does not depend on q1 (joint 1 only
    rotates the whole arm), so only q2..qn are gridded: ``grid`` points per joint,
    ``grid ** (n - 1)`` configurations, batched through ``arm.inertia_many``.

    ``rule="trapezoid"`` (default) estimates the integrals of (3.28): a joint spanning
    a full turn gets ``grid`` equally spaced points on [lo, lo + 2 pi) (the periodic
    trapezoid rule: the end that equals the start is not counted twice; exact for
    trigonometric polynomials of degree < grid); a limited joint gets
    ``linspace(lo, hi, grid)`` with trapezoid weights. avg, std (population) and
    global (weighted mean of rho^2) use these weights; max/min are over the samples.
    With the default 360 points (1 deg) this gives the integrals to ~1e-9 for Table 3.1.

    ``rule="dissertation"`` reproduces how the printed tables were evidently computed:
    ``linspace(lo, hi, grid)`` with both ends, plain mean, sample std (N - 1), and the
    global index as the Riemann sum h^(n-1) * sum(rho^2) / area with h = span/(grid-1),
    i.e. mean(rho^2) * (grid / (grid - 1))^(n-1). grid=37 (10 deg) gives every number
    of Table 3.2 and grid=361 (1 deg) every number of Table 3.3 to the printed digits.
    """
    _check_kind(kind)
    if rule not in RULES:
        raise ValueError(f"rule: {rule!r}; allowed: {', '.join(map(repr, RULES))}")
    if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)) or grid < 2:
        raise ValueError(f"grid: {grid!r}; need an integer number of points per joint >= 2")
    grid = int(grid)
    a, u = check_subsets(arm.n, active, unlocked)
    region = _region(arm, limits)
    axes_w = [quadrature_axis(float(lo), float(hi), grid, rule) for lo, hi in region[1:]]
    axes = tuple(x for x, _ in axes_w)
    weights = [w for _, w in axes_w]
    shape = (grid,) * (arm.n - 1)
    total = grid ** (arm.n - 1)
    q1 = 0.5 * (region[0, 0] + region[0, 1])

    values = np.empty(total)
    for start in range(0, total, _CHUNK):
        flat = np.arange(start, min(start + _CHUNK, total))
        idx = np.unravel_index(flat, shape)
        Q = np.empty((flat.size, arm.n))
        Q[:, 0] = q1
        for k, axis in enumerate(axes):
            Q[:, k + 1] = axis[idx[k]]
        values[start:start + flat.size] = coupling_index(arm.inertia_many(Q), a, u, kind)
    values = values.reshape(shape)

    if rule == "dissertation":
        avg = float(values.mean())
        std = float(values.std(ddof=1))
        glob = float(np.mean(values**2)) * (grid / (grid - 1)) ** (arm.n - 1)
    else:
        avg = _weighted_mean(values, weights)
        std = math.sqrt(max(_weighted_mean((values - avg) ** 2, weights), 0.0))
        glob = _weighted_mean(values**2, weights)

    def config(flat_index: int) -> Array:
        idx = np.unravel_index(flat_index, shape)
        q = np.array([q1] + [axes[k][idx[k]] for k in range(arm.n - 1)])
        q.setflags(write=False)
        return q

    for arr in (*axes, values, region):
        arr.setflags(write=False)
    return CouplingStats(
        kind=kind, active=a, unlocked=u, max=float(values.max()), min=float(values.min()),
        avg=avg, std=std, global_index=glob, grid=grid, rule=rule, region=region[1:],
        axes=axes, values=values, q_max=config(int(values.argmax())),
        q_min=config(int(values.argmin())),
    )


# ---------------------------------------------------------------- design sweep
@dataclass(frozen=True, eq=False)
class IndexSweep:
    """Global index (3.28)/(3.38) of a family of arms against a design parameter."""

    values: Array           # the design parameter, as given
    global_index: Array     # one global index per value
    best_value: float       # the sampled value with the largest global index
    best_global_index: float
    kind: str
    grid: int


def global_index_sweep(make_arm: Callable[[float], Arm], values: ArrayLike,
                       active: Sequence[int], unlocked: Sequence[int],
                       kind: Kind = "acceleration", grid: int = 72,
                       rule: Rule = "trapezoid") -> IndexSweep:
    """The global coupling index of ``make_arm(v)`` for each v in ``values`` (Example 3.3).

    Each arm is gridded as in :func:`coupling_stats` (its own limits or [-pi, pi]).
    The best value is the best *sample*; refine ``values`` around it for more digits.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"values: expected a non-empty 1-D sequence, got shape {v.shape}")
    g = np.array([coupling_stats(make_arm(float(x)), active, unlocked, kind, grid,
                                 rule=rule).global_index for x in v])
    best = int(np.argmax(g))
    for arr in (v, g):
        arr.setflags(write=False)
    return IndexSweep(values=v, global_index=g, best_value=float(v[best]),
                      best_global_index=float(g[best]), kind=kind, grid=grid)


def example_3_3_arm(lc2: float = 0.316) -> Arm:
    """Example 3.3's 2-link arm (m2 = 1 kg, I2 = 0.1 kg m^2, l1 = 1 m) with link 2's com at lc2.

    As config/arms/example3_3.yaml: link 1's mass, inertia and com and l2 = 1 m do not
    enter rho_alpha (3.26) and are placeholders; lc2 must lie in [0, 1] m.
    """
    return Arm(links=(Link(mass=1.0, inertia=0.1, length=1.0, com=0.5),
                      Link(mass=1.0, inertia=0.1, length=1.0, com=float(lc2))),
               name=f"example3_3 (lc2={lc2:g} m)")

