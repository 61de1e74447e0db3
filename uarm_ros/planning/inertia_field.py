"""M(q) and dM/dq for whole batches of configurations, fitted exactly to the model's M.

The planner and the sensitivity map evaluate the inertia matrix at hundreds of
thousands of configurations; ``Arm.inertia`` (Pinocchio's CRBA) costs about a
microsecond per call plus Python's loop. For a planar chain of revolute joints M
has a known structure: each entry is a constant plus a combination of
``cos(q_{b+1} + ... + q_a)`` for 0 <= b < a < n (the angle between links b and a;
it never involves q_1, the base rotation). :class:`InertiaField` recovers those
coefficients by least squares from ``Arm.inertia`` at a few random configurations
and checks that the fit is exact (round-off level); the model remains the one
source of M, this is its vectorised evaluation. dM/dq follows analytically.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm, Motion
from uarm_ros.planning.errors import PlanningError

Array = NDArray[np.float64]

_FIT_TOL = 1e-10   # relative residual of the fit; the structure is exact, so round-off only


@dataclass(frozen=True, eq=False)
class InertiaField:
    """M(Q) = C_0 + sum_k C_k cos(span_k . Q) for an (N, n) batch Q (exact for planar chains)."""

    n: int
    span: Array   # (K, n) 0/1 rows: joints summed in each basis angle
    coef: Array   # (K + 1, n, n): constant term first

    @classmethod
    def of(cls, arm: Arm) -> InertiaField:
        """The field of ``arm`` (cached per arm description)."""
        return _field_of(arm)

    def _angles(self, Q: Array) -> Array:
        return Q @ self.span.T

    def basis(self, Q: ArrayLike) -> Array:
        """(N, K + 1) basis values [1, cos(angle_k)]."""
        Qa = np.atleast_2d(np.asarray(Q, dtype=float))
        c = np.cos(self._angles(Qa))
        return np.concatenate([np.ones((Qa.shape[0], 1)), c], axis=1)

    def inertia(self, Q: ArrayLike) -> Array:
        """M at each row of Q: (N, n, n)."""
        phi = self.basis(Q)
        return (phi @ self.coef.reshape(len(self.coef), -1)).reshape(-1, self.n, self.n)

    def inertia_derivative(self, Q: ArrayLike) -> Array:
        """dM/dq_j at each row of Q: (N, n, n, n) indexed [k, j, row, col]."""
        Qa = np.atleast_2d(np.asarray(Q, dtype=float))
        s = -np.sin(self._angles(Qa))                      # (N, K)
        # d cos(span_k.q)/dq_j = -sin(span_k.q) span_kj
        return np.einsum("nk,kj,kxy->njxy", s, self.span, self.coef[1:])

    def kinetic_gradient(self, Q: ArrayLike, QD: ArrayLike) -> Array:
        """d(qd^T M qd)/dq at each row: (N, n). The S of (5.1) is its passive entries."""
        QDa = np.atleast_2d(np.asarray(QD, dtype=float))
        Qa = np.atleast_2d(np.asarray(Q, dtype=float))
        s = -np.sin(self._angles(Qa))                      # (N, K)
        quad = np.einsum("nx,kxy,ny->nk", QDa, self.coef[1:], QDa)   # qd^T C_k qd
        return (s * quad) @ self.span

    def coriolis_vector(self, Q: ArrayLike, QD: ArrayLike) -> Array:
        """C(q, qd) qd = Mdot qd - (1/2) d(qd^T M qd)/dq at each row: (N, n) (Christoffel form)."""
        Qa = np.atleast_2d(np.asarray(Q, dtype=float))
        QDa = np.atleast_2d(np.asarray(QD, dtype=float))
        s = -np.sin(self._angles(Qa))                      # (N, K)
        rate = s * (QDa @ self.span.T)                     # d cos(angle_k)/dt
        mdot_qd = np.einsum("nk,kxy,ny->nx", rate, self.coef[1:], QDa)
        return mdot_qd - 0.5 * self.kinetic_gradient(Qa, QDa)

    def motion_blocks(self, motion: Motion) -> MotionCoefficients:
        """Coefficients of M_ur and M_uc for one motion, for :meth:`gain`."""
        u = np.asarray(motion.unlocked, dtype=np.intp)
        r = np.asarray(motion.remaining, dtype=np.intp)
        c = np.asarray(motion.controlled, dtype=np.intp)
        k = len(self.coef)
        ur = self.coef[:, u[:, None], r[None, :]].reshape(k, -1)
        uc = self.coef[:, u[:, None], c[None, :]].reshape(k, -1)
        return MotionCoefficients(n_u=len(u), n_c=len(c), ur=ur, uc=uc)

    def gain(self, blocks: MotionCoefficients, Q: Array) -> tuple[Array, Array]:
        """G_rc = -M_ur^-1 M_uc of (5.4) at each row of Q: ((N, n_u, n_c), |det M_ur| (N,))."""
        phi = self.basis(Q)
        n = phi.shape[0]
        if blocks.n_u == 0:
            return np.zeros((n, 0, blocks.n_c)), np.ones(n)
        m_ur = (phi @ blocks.ur).reshape(n, blocks.n_u, blocks.n_u)
        m_uc = (phi @ blocks.uc).reshape(n, blocks.n_u, blocks.n_c)
        if blocks.n_u == 1:
            det = m_ur[:, 0, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                g = -m_uc / det[:, None, None]
            return g, np.abs(det)
        det = np.linalg.det(m_ur)
        ok = np.abs(det) > 0
        g = np.full((n, blocks.n_u, blocks.n_c), np.nan)
        if np.any(ok):
            g[ok] = -np.linalg.solve(m_ur[ok], m_uc[ok])
        return g, np.abs(det)


@dataclass(frozen=True, eq=False)
class MotionCoefficients:
    """The rows/columns of the field's coefficients that make M_ur and M_uc of one motion."""

    n_u: int
    n_c: int
    ur: Array   # (K + 1, n_u * n_u)
    uc: Array   # (K + 1, n_u * n_c)


def _span(n: int) -> Array:
    rows = []
    for b in range(n):
        for a in range(b + 1, n):
            row = np.zeros(n)
            row[b + 1 : a + 1] = 1.0
            rows.append(row)
    return np.array(rows).reshape(-1, n)


@lru_cache(maxsize=32)
def _field_of(arm: Arm) -> InertiaField:
    n = arm.n
    span = _span(n)
    k = span.shape[0] + 1
    rng = np.random.default_rng(12345)
    samples = max(24, 6 * k)
    Q = rng.uniform(-np.pi, np.pi, size=(samples, n))
    M = arm.inertia_many(Q).reshape(samples, -1)
    phi = np.concatenate([np.ones((samples, 1)), np.cos(Q @ span.T)], axis=1)
    coef, *_ = np.linalg.lstsq(phi, M, rcond=None)
    residual = np.max(np.abs(phi @ coef - M))
    scale = max(np.max(np.abs(M)), 1e-300)
    if residual > _FIT_TOL * scale:
        raise PlanningError(
            f"arm {arm.name!r}: its inertia matrix is not of the planar revolute-chain form "
            f"(fit residual {residual:.3g} vs scale {scale:.3g}); the planner needs that form"
        )
    return InertiaField(n=n, span=span, coef=coef.reshape(k, n, n))
