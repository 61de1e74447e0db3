"""Inverse kinematics of the planar n-link arm with its passive joints locked (issue 14).

A Cartesian point x is reached by an underactuated arm the way section 4.6 reaches any
configuration: its passive joints are driven to locking angles and locked, then the active
joints place the tip. The configurations that reach x form a family (an (n-2)-dimensional
set: every q with tip(q) = x within the joint limits); :func:`inverse_kinematics` picks one
by this rule:

1. **The optimal locking angles of chapter 2, where they reach.** For one point, chapter 2's
   optimum is the reachability optimum of (2.9)-(2.10) (Example 2.2): the passive joints'
   locking angles that keep x farthest from the boundary of the workspace the locked arm
   sweeps with its active joints, computed by
   :func:`uarm_ros.analysis.dexterity.optimal_lock`. The active joints then take the
   solution nearest the current configuration (two elbow branches for two active joints,
   a family for more).
2. **Else the member nearest the current configuration** (Euclidean in joint space, rad; a
   joint without limits counts its difference modulo one turn), within the joint limits.
   "Else" is: one active joint (the locked workspace is then a circle, every lock that
   reaches x puts x on its boundary and (2.10) cannot rank them: the 3-link UARM's case);
   every joint active (nothing to lock); the rare points where (2.10) is undefined (x on
   the full workspace's boundary); and three or more active joints with limits, whose
   locked workspace is known only on a raster (seconds per lock, minutes for the search:
   ``rule="reachability"`` runs it on a 100 x 360 raster all the same).

The search of (2.10) for IK uses a coarser grid than the analysis's defaults (2 deg for one
passive joint, 25 angles per joint for two, 4 x 32 starts for more), refined by bounded
Brent/Powell as there: about 0.1 s with free active joints, 1-10 s for two limited ones.

How the family is searched: two joints i < k are solved in closed form from the others,
x = P_i + e^{i Phi_i} (a + e^{i psi} b) with psi the angle between links i and k (two
branches, +-acos); the other free joints are scanned (0.25 deg for one, 2 deg for two, 40 000
seeded samples for more), and the best scanned points refined by SLSQP with the limits of
the two solved joints as constraints. Every returned q reaches x to round-off (the closed
form is exact); the tests check |tip(q) - x| <= 1e-9 m and that the nearest member is not
beaten by a dense scan.

An unreachable point raises :class:`UnreachableError` naming the point, its distance from
the base and the reachable radii (the annulus r_min <= |x| <= r_max, or the disk), or the
joint limits when x lies within the radii but outside the limited workspace.

SI units and radians; joints 0-based here, 1-based in messages.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from uarm_ros.model.arm import Arm
from uarm_ros.model.errors import UnreachableError
from uarm_ros.model.roles import JointRoles

Array = NDArray[np.float64]
Rule = Literal["auto", "nearest", "reachability"]
RULES: tuple[str, ...] = ("auto", "nearest", "reachability")

_LIMIT_TOL = 1e-12        # rad: a joint this close outside its limit is within it
_SCAN_1D = 1441           # scanned values for one free parameter (0.25 deg over a turn)
_SCAN_2D = 181            # per parameter for two (2 deg)
_SAMPLES = 40_000         # seeded samples for three or more
_REFINE = 12              # best scanned points refined
_SEED = 1996
# the search of (2.10)'s optimum for IK: coarser than optimal_lock's defaults (made for the
# figures of chapter 2); its grid optimum is refined (Brent/Powell) all the same
_LOCK_GRID_1 = 181        # 2 deg over a turn, one passive joint
_LOCK_GRID_2 = 25         # per joint, two passive joints
_LOCK_STARTS = 4          # multi-start for three or more
_LOCK_RASTER = (100, 360) # a raster workspace (rule="reachability" only)


@dataclass(frozen=True)
class IKSolution:
    """A configuration ``q`` (rad) that puts the tip at ``point`` (m).

    ``rule``: "reachability" (rule 1: passive joints at the (2.10) optimum) or "nearest"
    (rule 2); ``reason`` says why in a sentence; ``locked`` the passive joints (0-based),
    whose locking angles are ``q[locked]``; ``distance`` = |q - q_current| (rad, modulo a
    turn for joints without limits); ``tip_error`` = |tip(q) - point| (m)."""

    q: Array
    point: Array
    rule: str
    reason: str
    locked: tuple[int, ...]
    distance: float
    tip_error: float


# ------------------------------------------------------------------ geometry
def _wrap(v: Array) -> Array:
    """Angles to [-pi, pi)."""
    return np.asarray(np.mod(v + np.pi, 2.0 * np.pi) - np.pi, dtype=np.float64)


@dataclass(frozen=True)
class _Joints:
    """Per joint: limits (inf for none) and where its representative angle is centred."""

    lo: Array
    hi: Array
    free: NDArray[np.bool_]
    centre: Array          # limited: the middle of the range; free: the current angle

    @classmethod
    def of(cls, arm: Arm, q_current: Array) -> _Joints:
        lo = np.full(arm.n, -np.inf)
        hi = np.full(arm.n, np.inf)
        for j in range(arm.n):
            lim = None if arm.limits is None else arm.limits[j]
            if lim is not None:
                lo[j], hi[j] = lim
        free = ~np.isfinite(lo)
        centre = q_current.astype(float).copy()
        centre[~free] = 0.5 * (lo[~free] + hi[~free])
        return cls(lo, hi, free, centre)

    def represent(self, v: Array, j: int) -> Array:
        """The angle v of joint j as the representative modulo a turn: nearest the current
        angle for a free joint, in [centre - pi, centre + pi) for a limited one."""
        return np.asarray(self.centre[j] + _wrap(v - self.centre[j]), dtype=np.float64)

    def distance2(self, Q: Array, q_current: Array) -> Array:
        """|q - q_current|^2 per row of Q (B, n), modulo a turn on the free joints."""
        d = Q - q_current
        d = np.where(self.free, _wrap(d), d)
        return np.asarray(np.sum(d * d, axis=-1), dtype=np.float64)

    def margin(self, v: Array, j: int) -> Array:
        """min(v - lo, hi - v): >= 0 within the limits (inf for a free joint)."""
        return np.asarray(np.minimum(v - self.lo[j], self.hi[j] - v), dtype=np.float64)


def _solve_pair(lengths: Array, Q: Array, i: int, k: int, x: complex, sign: float
                ) -> tuple[Array, Array]:
    """Joints i < k of each row of Q (B, n; their entries ignored) that put the tip at x, on
    the elbow branch ``sign`` (+1/-1): (angles (B, 2), cos of the elbow (B,)); rows with
    |cos| > 1 have no solution (NaN angles)."""
    q = Q.copy()
    q[:, i] = 0.0
    q[:, k] = 0.0
    phi = np.cumsum(q, axis=1)                     # absolute angles with q_i = q_k = 0
    z = lengths * np.exp(1j * phi)                 # link vectors
    p_i = z[:, :i].sum(axis=1)                     # joint i (needs q_0..q_{i-1} only)
    rot_i = np.exp(-1j * phi[:, i])                # into link i's frame (q_i = 0)
    a = z[:, i:k].sum(axis=1) * rot_i              # joint i -> joint k, link i's frame
    s = phi[:, k - 1] - phi[:, i]                  # q_{i+1} + ... + q_{k-1}
    b = z[:, k:].sum(axis=1) * np.exp(-1j * phi[:, k])   # joint k -> tip, link k's frame
    d = x - p_i
    ra, rb, rd = np.abs(a), np.abs(b), np.abs(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (rd ** 2 - ra ** 2 - rb ** 2) / (2.0 * ra * rb)
    c = np.where((np.abs(c) > 1.0) & (np.abs(c) <= 1.0 + 1e-12), np.sign(c), c)
    ok = np.abs(c) <= 1.0
    psi = np.angle(a) - np.angle(b) + sign * np.arccos(np.where(ok, c, 0.0))
    w = a + np.exp(1j * psi) * b
    qi = np.angle(d) - np.angle(w) - (phi[:, i - 1] if i > 0 else 0.0)
    qk = psi - s
    out = np.stack([np.where(ok, qi, np.nan), np.where(ok, qk, np.nan)], axis=1)
    return out, c


class _Family:
    """The configurations reaching x with the joints ``free`` (sorted, >= 2) to solve and the
    others held at ``q_fixed``: two of the free joints solved in closed form, the rest
    (``params``) scanned and refined."""

    def __init__(self, arm: Arm, x: Array, q_current: Array, q_fixed: Array,
                 free: Sequence[int]) -> None:
        self.lengths = arm.lengths
        self.x = complex(float(x[0]), float(x[1]))
        self.q_current = q_current
        self.q_fixed = q_fixed
        self.joints = _Joints.of(arm, q_current)
        f = sorted(int(j) for j in free)
        consecutive = [(a, b) for a, b in zip(f, f[1:], strict=False) if b == a + 1]
        self.pair = consecutive[0] if consecutive else (f[0], f[1])   # a = l_i when adjacent
        self.params = [j for j in f if j not in self.pair]
        jt = self.joints
        self.bounds = [(float(jt.lo[j]), float(jt.hi[j])) if not jt.free[j]
                       else (float(q_current[j] - np.pi), float(q_current[j] + np.pi))
                       for j in self.params]

    def configurations(self, P: Array, sign: float) -> tuple[Array, Array, Array]:
        """(Q (B, n), limit margin (B,) of the solved joints, elbow cos (B,)) for the
        parameter rows P (B, m) on one branch; unsolvable rows get margin -inf."""
        Q = np.repeat(self.q_fixed[None, :], len(P), axis=0)
        if self.params:
            Q[:, self.params] = P
        (i, k) = self.pair
        pair, c = _solve_pair(self.lengths, Q, i, k, self.x, sign)
        margin = np.full(len(P), np.inf)
        for col, j in enumerate((i, k)):
            v = self.joints.represent(pair[:, col], j)
            Q[:, j] = v
            if not self.joints.free[j]:
                margin = np.minimum(margin, self.joints.margin(v, j))
        margin = np.where(np.isnan(pair).any(axis=1), -np.inf, margin)
        return Q, margin, c

    def distance2(self, Q: Array) -> Array:
        return self.joints.distance2(Q, self.q_current)

    def _scan(self) -> Array:
        m = len(self.params)
        if m == 0:
            return np.zeros((1, 0))
        if m <= 2:
            axes = [np.linspace(lo, hi, _SCAN_1D if m == 1 else _SCAN_2D) for lo, hi in self.bounds]
            return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        rng = np.random.default_rng(_SEED)
        lo = np.array([b[0] for b in self.bounds])
        hi = np.array([b[1] for b in self.bounds])
        return np.vstack([self.q_current[self.params].clip(lo, hi)[None, :],
                          lo + rng.random((_SAMPLES, m)) * (hi - lo)])

    def nearest(self) -> Array | None:
        """The member nearest q_current, or None when no configuration reaches x."""
        P = self._scan()
        best: tuple[float, Array] | None = None
        seeds: list[tuple[float, float, Array]] = []
        fallback: tuple[float, float, Array] | None = None   # best margin when none is feasible
        for sign in (1.0, -1.0):
            Q, margin, _ = self.configurations(P, sign)
            ok = margin >= -_LIMIT_TOL
            if ok.any():
                dist = np.where(ok, self.distance2(Q), np.inf)
                for r in np.argsort(dist)[:_REFINE]:
                    if np.isfinite(dist[r]):
                        seeds.append((float(dist[r]), sign, P[r]))
                        if best is None or dist[r] < best[0]:
                            best = (float(dist[r]), Q[r])
            elif np.isfinite(margin).any():
                r = int(np.argmax(margin))
                if fallback is None or margin[r] > fallback[0]:
                    fallback = (float(margin[r]), sign, P[r])
        if best is None:
            if fallback is None or not self.params:
                return None
            found = self._feasible_near(fallback[1], fallback[2])   # a window between scans
            if found is None:
                return None
            seeds.append((math.inf, fallback[1], found))
            best = (math.inf, self.configurations(found[None, :], fallback[1])[0][0])
        if not self.params:
            return best[1]
        seeds.sort(key=lambda s: s[0])
        for _, sign, p0 in seeds[:_REFINE]:
            q = self._refine(sign, p0)
            if q is not None:
                d2 = float(self.distance2(q[None, :])[0])
                if d2 < best[0] - 1e-15:
                    best = (d2, q)
        return best[1]

    def _refine(self, sign: float, p0: Array) -> Array | None:
        def config(p: Array) -> tuple[Array, float, float]:
            Q, margin, c = self.configurations(np.asarray(p, dtype=float)[None, :], sign)
            return Q[0], float(margin[0]), float(c[0])

        def objective(p: Array) -> float:
            q, margin, _ = config(p)
            return float(self.distance2(q[None, :])[0]) if np.isfinite(margin) else 1e6

        def constraints(p: Array) -> Array:
            _, margin, c = config(p)
            solvable = 1.0 - c * c if np.isfinite(c) else -1.0
            return np.array([margin if np.isfinite(margin) else -1.0 if margin < 0 else 1.0,
                             solvable])

        res = optimize.minimize(objective, p0, method="SLSQP", bounds=self.bounds,
                                constraints=[{"type": "ineq", "fun": constraints}],
                                options={"ftol": 1e-14, "maxiter": 200})
        q, margin, _ = config(res.x)
        return q if margin >= -_LIMIT_TOL else None

    def _feasible_near(self, sign: float, p0: Array) -> Array | None:
        """A parameter point whose solved joints are within their limits, searched around
        the scanned point of best margin (a reachable window narrower than the scan)."""
        def neg_margin(p: Array) -> float:
            _, margin, c = self.configurations(np.asarray(p, dtype=float)[None, :], sign)
            if not np.isfinite(margin[0]):
                return 10.0 + float(np.abs(c[0]) - 1.0) if np.isfinite(c[0]) else 20.0
            return -float(margin[0])

        res = optimize.minimize(neg_margin, p0, method="Powell", bounds=self.bounds,
                                options={"xtol": 1e-12, "ftol": 1e-14})
        return np.asarray(res.x, dtype=float) if res.fun <= _LIMIT_TOL else None


# ------------------------------------------------------------------ reach
def reach_radii(arm: Arm) -> tuple[float, float]:
    """(r_min, r_max), m: the distances from the base the tip can take within the joint limits
    of joints 2..n (joint 1 only turns the arm). For free joints the annulus of Table 2.1:
    max(0, 2 max l - sum l) and sum l; with limits the extremes of |tip| over the limits."""
    lengths = arm.lengths
    jt = _Joints.of(arm, np.zeros(arm.n))
    if np.all(jt.free[1:]):
        outer = float(lengths.sum())
        return max(0.0, 2.0 * float(lengths.max()) - outer), outer
    lo = np.where(jt.free[1:], -np.pi, jt.lo[1:])
    hi = np.where(jt.free[1:], np.pi, jt.hi[1:])
    m = arm.n - 1
    if m <= 3:
        axes = [np.linspace(a, b, 37) for a, b in zip(lo, hi, strict=True)]
        S = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    else:
        S = lo + np.random.default_rng(_SEED).random((50_000, m)) * (hi - lo)

    def radius(s: Array) -> Array:
        phi = np.cumsum(np.column_stack([np.zeros(len(s)), s]), axis=1)
        return np.asarray(np.abs((lengths * np.exp(1j * phi)).sum(axis=1)), dtype=np.float64)

    r = radius(S)
    out = []
    for sense in (1.0, -1.0):              # min, then max
        values = sense * r
        best = float(values.min())
        for k in np.argsort(values)[:5]:
            res = optimize.minimize(
                lambda s, sense=sense: sense * float(radius(np.reshape(s, (1, -1)))[0]),
                S[k], method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)))
            best = min(best, float(res.fun))
        out.append(sense * best)
    r_min, r_max = out
    if np.all((lo <= 0.0) & (hi >= 0.0)):
        r_max = float(lengths.sum())
    return max(0.0, r_min), r_max


def _unreachable(arm: Arm, x: Array) -> UnreachableError:
    r = float(np.hypot(*x))
    r_min, r_max = reach_radii(arm)
    where = (f"the disk r <= {r_max:.6g} m" if r_min <= 1e-6 * r_max
             else f"the annulus {r_min:.6g} m <= r <= {r_max:.6g} m")
    point = f"({x[0]:.6g}, {x[1]:.6g}) m"
    if r > r_max + 1e-12 or r < r_min - 1e-12:
        return UnreachableError(f"point {point} is out of reach: it is {r:.6g} m from the base "
                                f"and the tip reaches {where} around it", x, (r_min, r_max))
    limits = ", ".join(
        f"joint {j + 1} in [{math.degrees(lim[0]):g}, {math.degrees(lim[1]):g}] deg"
        for j, lim in enumerate(arm.limits or ()) if lim is not None)
    return UnreachableError(f"point {point} is {r:.6g} m from the base, within {where}, but no "
                            f"configuration within the joint limits ({limits}) reaches it",
                            x, (r_min, r_max))


def cartesian_tolerance(arm: Arm, joint_tol: float) -> float:
    """The largest tip displacement (m) joint errors of at most ``joint_tol`` (rad) each can
    cause: joint_tol * sum_j (l_j + ... + l_n), joint j being at most that far from the tip.
    A PTP motion whose every joint reached within ``joint_tol`` of IK's q has its tip this
    close to the point."""
    return float(joint_tol) * float(np.cumsum(arm.lengths[::-1]).sum())


# ------------------------------------------------------------------ entry point
def _vector(v: ArrayLike, n: int, what: str, unit: str) -> Array:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected {n} finite values ({unit}), got {np.asarray(v).tolist()}")
    return a


def _solution(arm: Arm, roles: JointRoles, x: Array, q: Array, q_current: Array, rule: str,
              reason: str) -> IKSolution:
    q = np.array(q, dtype=float)
    q.flags.writeable = False
    distance = math.sqrt(float(_Joints.of(arm, q_current).distance2(q, q_current)))
    return IKSolution(q=q, point=x, rule=rule, reason=reason, locked=roles.passive,
                      distance=distance,
                      tip_error=float(np.hypot(*(arm.tip(q) - x))))


def inverse_kinematics(arm: Arm, roles: JointRoles, point: ArrayLike,
                       q_current: ArrayLike | None = None, *, rule: Rule = "auto") -> IKSolution:
    """A configuration of ``arm`` that puts its tip at ``point`` (x, y in m), chosen by the
    rule of the module docstring near ``q_current`` (rad; default q = 0, the stretched arm):
    ``rule="auto"`` as stated there, ``"nearest"`` rule 2 only, ``"reachability"`` rule 1
    wherever (2.10) is defined, raster workspaces included. Raises :class:`UnreachableError` for a point no
    configuration within the limits reaches, ValueError for malformed input."""
    if roles.n != arm.n:
        raise ValueError(f"roles {roles.label()} are for {roles.n} joints, the arm has {arm.n}")
    if rule not in RULES:
        raise ValueError(f"rule: {rule!r}; allowed: {', '.join(RULES)}")
    x = _vector(point, 2, "point", "x, y in m")
    qc = np.zeros(arm.n) if q_current is None else _vector(q_current, arm.n, "q_current", "rad")
    near = _Family(arm, x, qc, qc, range(arm.n)).nearest()
    if near is None:
        raise _unreachable(arm, x)
    nearest_reason = "the configuration reaching the point nearest the current one"
    if rule == "nearest":
        return _solution(arm, roles, x, near, qc, "nearest", nearest_reason + " (rule asked for)")
    if roles.n_p == 0:
        return _solution(arm, roles, x, near, qc, "nearest",
                         nearest_reason + ": every joint is active, no lock to choose")
    if roles.n_a == 1:
        return _solution(arm, roles, x, near, qc, "nearest",
                         nearest_reason + ": with one active joint the locked arm sweeps a circle, "
                         "so every lock that reaches the point puts it on the boundary and the "
                         "reachability loss (2.10) cannot rank the locks")
    lock, why = _reachability_lock(arm, roles, x, force=rule == "reachability")
    if lock is None:
        return _solution(arm, roles, x, near, qc, "nearest", f"{nearest_reason}: {why}")
    fixed = qc.copy()
    fixed[list(roles.passive)] = lock
    q = _Family(arm, x, qc, fixed, roles.active).nearest()
    if q is None:
        return _solution(arm, roles, x, near, qc, "nearest",
                         f"{nearest_reason}: the active joints cannot reach the point with the "
                         "passive joints at the reachability optimum (2.10)")
    return _solution(arm, roles, x, q, qc, "reachability",
                     "the passive joints at the locking angles that keep the point farthest from "
                     "the locked workspace's boundary (reachability (2.10), Example 2.2), the "
                     "active joints' solution nearest the current configuration")


def _reachability_lock(arm: Arm, roles: JointRoles, x: Array, force: bool
                       ) -> tuple[Array | None, str]:
    """The passive joints' locking angles of the reachability optimum (2.10) for the point x,
    or None and why not. (The analysis layer sits above the model: imported where used.)"""
    from uarm_ros.analysis.dexterity import DexterityError, optimal_lock
    from uarm_ros.analysis.effective_chain import EffectiveChain, Workspace

    chain = EffectiveChain.of_arm(arm.lengths, arm.joint_limits(), roles.passive,
                                  np.zeros(roles.n_p))
    if Workspace(chain).kind == "raster" and not force:
        return None, (f"with {roles.n_a} limited active joints the locked workspace is known only "
                      "on a raster, whose reachability search (2.10) takes minutes; "
                      "rule='reachability' runs it")
    grid = {1: _LOCK_GRID_1, 2: _LOCK_GRID_2}.get(roles.n_p)
    try:
        res = optimal_lock(arm, roles.passive, "reachability", points=x[None, :], grid=grid,
                           starts=_LOCK_STARTS, raster=_LOCK_RASTER)
    except DexterityError as exc:
        return None, f"the reachability optimum (2.10) is undefined here ({exc})"
    return np.asarray(res.optimal_lock, dtype=float), ""


__all__ = ["RULES", "IKSolution", "cartesian_tolerance", "inverse_kinematics", "reach_radii"]
