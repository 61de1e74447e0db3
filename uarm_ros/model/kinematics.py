"""Planar forward kinematics in one pass, for the hot paths (Cartesian control, 1 kHz).

With phi_i = q_1 + ... + q_i and w_i its rate: the tip x = sum l_i (cos phi_i, sin phi_i),
column j of the Jacobian J of (3.40) = sum_{i>=j} l_i (-sin phi_i, cos phi_i), and the
Jdot qd term of (3.41) = -sum l_i w_i^2 (cos phi_i, sin phi_i). Python floats: n is small,
and numpy's per-call overhead would dominate (3 us here against 12-15 us vectorised).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def planar_kinematics(lengths: Sequence[float], q: Array, qd: Array) -> tuple[Array, Array, Array]:
    """(tip (2,), J (2, n), Jdot qd (2,)) of a planar arm with link ``lengths``."""
    phi = w = x = y = ax = ay = 0.0
    lc, ls = [], []
    for l_i, q_i, qd_i in zip(lengths, q.tolist(), qd.tolist(), strict=True):
        phi += q_i
        w += qd_i
        c, s = l_i * math.cos(phi), l_i * math.sin(phi)
        lc.append(c)
        ls.append(s)
        x += c
        y += s
        ax -= c * w * w
        ay -= s * w * w
    n = len(lc)
    J = np.empty((2, n))
    sx = sy = 0.0
    for k in range(n - 1, -1, -1):
        sx -= ls[k]
        sy += lc[k]
        J[0, k] = sx
        J[1, k] = sy
    return np.array([x, y]), J, np.array([ax, ay])
