"""The open-loop relations of the control strategies A, P and AP (Table 4.1) and
feedback linearisation (4.7).

Every strategy has the form (4.6), ``tau_a = Mbar_ac qdd_c + bbar_a``:

====  ===============================  ================================
A     Mbar = M_aa                      bbar = b_a                         (4.2)
P     Mbar = M_au - M_aa M_ua^-1 M_uu  bbar = -M_aa M_ua^-1 b_u + b_a     (4.4)
AP    Mbar = M_ac - M_ar M_ur^-1 M_uc  bbar = -M_ar M_ur^-1 b_u + b_a     (4.5)
====  ===============================  ================================

P is the AP formula with q_c = q_u and q_r = q_a, and A is it with q_r empty, so
one computation serves all three, for any n_a and n_p. Locked passive joints are
eliminated as after (3.4): their rows are dropped and qdd_l = 0.

Ordering: the rows of Mbar and bbar (the torques tau_a) follow the active joints in
increasing order (``roles.active``); the columns of Mbar (u, q_c) follow
``motion.controlled`` in the order the motion lists them.

Conditioning. A 1 x 1 matrix always has condition number 1, so the plain
condition number cannot tell a tiny M_ua from a healthy one. The test here
measures each matrix X that must be inverted against the inertia of the joints
that move, with Frobenius norms::

    kappa(X) = ||M_ff||_F * ||X^-1||_F            (f = active and unlocked joints)

X = M_ua (P) or M_ur (AP), and X = Mbar for P and AP. Since X is a block of M_ff
(or, for Mbar, has the same units), kappa >= cond_F(X); it is cheap because the
inverses are needed anyway (Mbar^-1 also yields the torque coupling index: its
rows for the unlocked joints are W_ua of (3.35)). With M positive definite, Mbar
is invertible whenever M_ur is (it is the Schur complement of M_ur in a row and
column permutation of M_ff; Table 4.2), so the Mbar test rarely fires first.
Strategy A inverts nothing (M_aa is positive definite) and is not tested.

This module checks only what the computation itself needs; the controllability
test of section 4.4 belongs to :mod:`uarm_ros.analysis`.
"""

from __future__ import annotations

import math
from typing import NamedTuple, NoReturn

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.errors import ControlError, NotInvertibleError
from uarm_ros.model import Arm, Motion, Strategy
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

DEFAULT_MAX_CONDITION = 1.0e4
"""Default bound on kappa(X): over two orders above the largest kappa of the UARM's motions
inside its +-120 deg limits (53, see bench/bench_control.py); at 1e6 a near-singular state of
a diverging vertical run (q2 = 111.54 deg) let a 4.7e14 N m command through to the plant."""


class OpenLoop(NamedTuple):
    """tau_a = Mbar qdd_c + bbar (4.6) at one state, with the conditioning of the inverses."""

    Mbar: Array          # (n_a, n_a): rows active joints, columns controlled joints
    bbar: Array          # (n_a,)
    strategy: Strategy
    condition: float     # max kappa over the inverted matrices; nan for A (nothing inverted)
    rho_tau: float       # torque coupling index (3.37) of the unlocked joints; nan for A


def small_inverse(X: Array) -> Array | None:
    """X^-1 for the small matrices of Table 4.1, or None when X is singular."""
    k = X.shape[0]
    if k == 1:
        x = float(X[0, 0])
        return np.array([[1.0 / x]]) if x != 0.0 and math.isfinite(x) else None
    if k == 2:
        a, b, c, d = X.ravel().tolist()
        det = a * d - b * c
        if det == 0.0 or not math.isfinite(det):
            return None
        return np.array([[d / det, -b / det], [-c / det, a / det]])
    try:
        return np.asarray(np.linalg.inv(X), dtype=np.float64)
    except np.linalg.LinAlgError:
        return None


def _fro(X: Array) -> float:
    v = X.ravel()
    return math.sqrt(float(v @ v))


def _product_of_singular_values(W: Array) -> float:
    """prod sigma_i(W) for a k x m matrix with k <= m: sqrt(det(W W^T)) (3.37)."""
    k, m = W.shape
    if k == 1:
        return _fro(W)
    if k == m:
        return abs(float(np.linalg.det(W)))
    return math.sqrt(max(float(np.linalg.det(W @ W.T)), 0.0))


def check_arm_fits(arm: Arm, motion: Motion) -> None:
    """Raise :class:`ControlError` unless ``motion`` is for an arm with ``arm.n`` joints."""
    if motion.roles.n != arm.n:
        raise ControlError(
            f"{motion.describe()}: the motion is for a {motion.roles.n}-joint arm, "
            f"the model {arm.name!r} has {arm.n} joints"
        )


class StrategyPlan:
    """Table 4.1 for one motion, with its index work done once (the 1 kHz hot path).

    ``open_loop(M, b, q)`` partitions M and b, evaluates Mbar and bbar, checks the
    inverses against ``max_condition`` and raises :class:`NotInvertibleError` when
    one fails; ``q`` is used only to name the configuration in that message.
    """

    __slots__ = ("motion", "strategy", "max_condition", "n_a", "n_u", "_flat", "_shape",
                 "_rows", "_pos_u", "_inverted")

    def __init__(self, motion: Motion, max_condition: float = DEFAULT_MAX_CONDITION) -> None:
        if not (max_condition > 1.0 and math.isfinite(max_condition)):
            raise ValueError(f"max_condition: {max_condition}; must be a finite number > 1")
        roles = motion.roles
        self.motion = motion
        self.strategy = motion.strategy
        self.max_condition = float(max_condition)
        self.n_a = roles.n_a
        self.n_u = len(motion.unlocked)
        rows = roles.active + motion.unlocked              # (a, u)
        cols = motion.controlled + motion.remaining        # (c, r)
        self._rows = np.asarray(rows, dtype=np.intp)
        self._flat = (np.asarray(rows)[:, None] * roles.n + np.asarray(cols)[None, :]).ravel()
        self._shape = (len(rows), len(cols))
        self._pos_u = np.asarray([motion.controlled.index(i) for i in motion.unlocked],
                                 dtype=np.intp)
        self._inverted = "M_ua" if self.strategy is Strategy.P else "M_ur"

    def open_loop(self, M: Array, b: Array, q: ArrayLike) -> OpenLoop:
        """Mbar_ac and bbar_a of Table 4.1 from M (n x n) and b (n,) at configuration q."""
        na = self.n_a
        # P = [[M_ac, M_ar], [M_uc, M_ur]]: M_ff with rows (a, u) and columns (c, r)
        P = M.take(self._flat).reshape(self._shape)
        bp = b.take(self._rows)
        if self.n_u == 0:                                   # A: (4.2)
            return OpenLoop(P[:na, :na].copy(), bp, self.strategy, math.nan, math.nan)
        norm_m = _fro(P)
        if na == 1:                                         # P with one actuator: scalars
            (m_au, m_aa), (m_uu, m_ua) = P.tolist()
            b_a, b_u = bp.tolist()
            if m_ua == 0.0:
                self._refuse(self._inverted, math.inf, q)
            kx = norm_m / abs(m_ua)
            if not kx <= self.max_condition:   # NaN-safe
                self._refuse(self._inverted, kx, q)
            g = m_aa / m_ua
            mbar = m_au - g * m_uu                                  # (4.4)
            if mbar == 0.0:
                self._refuse("Mbar", math.inf, q)
            kb = norm_m / abs(mbar)
            if not kb <= self.max_condition:
                self._refuse("Mbar", kb, q)
            return OpenLoop(np.array([[mbar]]), np.array([b_a - g * b_u]), self.strategy,
                            max(kx, kb), 1.0 / abs(mbar))
        X = P[na:, na:]
        X_inv = small_inverse(X)
        if X_inv is None:
            self._refuse(self._inverted, math.inf, q)
        kx = norm_m * _fro(X_inv)
        if not kx <= self.max_condition:   # NaN-safe
            self._refuse(self._inverted, kx, q)
        M_ar = P[:na, na:]
        Mbar = P[:na, :na] - M_ar @ (X_inv @ P[na:, :na])          # (4.4)/(4.5)
        bbar = bp[:na] - M_ar @ (X_inv @ bp[na:])
        Mbar_inv = small_inverse(Mbar)
        if Mbar_inv is None:
            self._refuse("Mbar", math.inf, q)
        kb = norm_m * _fro(Mbar_inv)
        if not kb <= self.max_condition:
            self._refuse("Mbar", kb, q)
        # rows of Mbar^-1 = (M_ff^-1)[c, a] for the unlocked joints are W_ua (3.35)
        rho = _product_of_singular_values(Mbar_inv[self._pos_u])
        return OpenLoop(Mbar, bbar, self.strategy, max(kx, kb), rho)

    def _refuse(self, matrix: str, condition: float, q: ArrayLike) -> NoReturn:
        m = self.motion
        q_deg = [round(float(v), 3) for v in rad_to_deg(np.asarray(q, dtype=float))]
        if not all(math.isfinite(v) for v in q_deg) or math.isnan(condition):
            raise ControlError(f"{self.strategy.value} motion (controlled joints "
                               f"{m.controlled_joints}): the model terms are not finite at "
                               f"q = {q_deg} deg; the measured state or the model is invalid")
        what = "is singular" if not math.isfinite(condition) else (
            f"is not invertible: kappa = ||M_ff||_F ||{matrix}^-1||_F = {condition:.3g} "
            f"exceeds max_condition = {self.max_condition:.3g}")
        raise NotInvertibleError(
            f"{self.strategy.value} motion (controlled joints {m.controlled_joints}, locked "
            f"{m.locked_joints}) at q = {q_deg} deg: {matrix} {what}; the active joints cannot "
            "drive the controlled ones here (section 4.4): choose other controlled joints, "
            "another strategy or a configuration with more coupling",
            strategy=self.strategy.value, matrix=matrix, condition=condition,
            max_condition=self.max_condition, joints=m.controlled_joints, q_deg=q_deg,
        )


def open_loop(arm: Arm, q: ArrayLike, qd: ArrayLike, motion: Motion, *,
              max_condition: float = DEFAULT_MAX_CONDITION) -> OpenLoop:
    """Mbar_ac and bbar_a of Table 4.1 for ``motion`` at the state (q, qd) of the model ``arm``."""
    check_arm_fits(arm, motion)
    return StrategyPlan(motion, max_condition).open_loop(arm.inertia(q), arm.bias(q, qd), q)


def feedback_linearisation(ol: OpenLoop, u: ArrayLike) -> Array:
    """tau_a = Mbar u + bbar (4.7): with the exact model, qdd_c = u (4.8)."""
    return ol.Mbar @ np.asarray(u, dtype=float) + ol.bbar


def joint_torques(motion: Motion, tau_a: ArrayLike) -> Array:
    """The n-vector of joint torques: tau_a at the active joints, zero at the passive ones."""
    tau = np.zeros(motion.roles.n)
    tau[list(motion.roles.active)] = tau_a
    return tau


def check_motion(arm: Arm, q: ArrayLike, motion: Motion, *,
                 max_condition: float = DEFAULT_MAX_CONDITION) -> None:
    """Raise if ``motion`` cannot be computed at configuration q (the pre-motion check).

    Tests the inverses of Table 4.1 only (what the computation needs); the
    controllability test of Theorems 4.2/4.3 is
    :func:`uarm_ros.analysis.controllability.check_controllable`.
    """
    check_arm_fits(arm, motion)
    q_ = np.asarray(q, dtype=float)
    StrategyPlan(motion, max_condition).open_loop(arm.inertia(q_), np.zeros(arm.n), q_)
