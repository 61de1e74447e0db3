"""An independent derivation of M, C and G for planar arms, written for the tests.

Nothing here uses Pinocchio: the inertia matrix comes from the centre-of-mass
Jacobians, M = sum_i m_i Jc_i^T Jc_i + I_i w_i^T w_i (the kinetic energy
T = qd^T M qd / 2 of Lagrange's method), the potential energy from the centres
of mass, and their derivatives by complex-step differentiation (exact to
rounding, unlike finite differences), so the Christoffel symbols of (3.11) and
G = dV/dq are exact to ~1e-15.
"""

from __future__ import annotations

import numpy as np

H = 1e-30  # complex step


def inertia(m, I, l, lc, q):
    """M(q) from centre-of-mass Jacobians; works with complex q for complex steps."""
    n = len(m)
    phi = np.cumsum(q)
    M = np.zeros((n, n), dtype=np.result_type(q, float))
    for i in range(n):
        # d(com_i)/dq_j for j <= i: sum over links k in [j, i) of l_k * perp(phi_k) + lc_i perp(phi_i)
        Jx = np.zeros(n, dtype=M.dtype)
        Jy = np.zeros(n, dtype=M.dtype)
        for j in range(i + 1):
            for k in range(j, i):
                Jx[j] += -l[k] * np.sin(phi[k])
                Jy[j] += l[k] * np.cos(phi[k])
            Jx[j] += -lc[i] * np.sin(phi[i])
            Jy[j] += lc[i] * np.cos(phi[i])
        w = np.array([1.0 if j <= i else 0.0 for j in range(n)])
        M += m[i] * (np.outer(Jx, Jx) + np.outer(Jy, Jy)) + I[i] * np.outer(w, w)
    return M


def potential(m, l, lc, g, q):
    """V(q) = sum_i m_i g y_ci (gravity along -y)."""
    phi = np.cumsum(q)
    y = 0.0
    V = 0.0
    for i in range(len(m)):
        V = V + m[i] * g * (y + lc[i] * np.sin(phi[i]))
        y = y + l[i] * np.sin(phi[i])
    return V


def dM_dq(m, I, l, lc, q):
    """dM/dq_k for each k, shape (n, n, n) with the derivative index first."""
    n = len(q)
    out = np.empty((n, n, n))
    for k in range(n):
        qc = np.asarray(q, dtype=complex).copy()
        qc[k] += 1j * H
        out[k] = inertia(m, I, l, lc, qc).imag / H
    return out


def coriolis(m, I, l, lc, q, qd):
    """C(q, qd) of (3.11) from the Christoffel symbols of the first kind."""
    D = dM_dq(m, I, l, lc, q)  # D[i, k, j] = dM(k, j)/dq(i)
    n = len(q)
    C = np.zeros((n, n))
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(0.5 * (D[i, k, j] + D[j, k, i] - D[k, i, j]) * qd[i] for i in range(n))
    return C


def gravity(m, l, lc, g, q):
    n = len(q)
    G = np.empty(n)
    for k in range(n):
        qc = np.asarray(q, dtype=complex).copy()
        qc[k] += 1j * H
        G[k] = potential(m, l, lc, g, qc).imag / H
    return G


def bias(m, I, l, lc, g, q, qd):
    """b = C qd + G of (3.1)-(3.2), no friction."""
    return coriolis(m, I, l, lc, q, qd) @ qd + gravity(m, l, lc, g, q)
