"""An arm with one joint locked, as the equivalent shorter arm (Table 4.18, section 4.8.1).

Locking joint j (0-based) at the angle theta makes the links on either side of it one rigid
body; the arm that remains has n - 1 joints and the same dynamics: its M and b are the full
arm's rows and columns of the other joints with q_j = theta, qd_j = 0 (tested to 1e-12).

- j >= 1: links j-1 (a) and j (b) merge. In link a's frame the merged body runs from joint
  j-1 to V = l_a + l_b e^{i theta} (the next joint, or the tip); its axis is V's direction
  beta = arg V, its length |V|. Mass m_a + m_b; centre of mass C = (m_a lc_a + m_b (l_a +
  lc_b e^{i theta})) / m, given along the new axis (``com``) and across it
  (``com_lateral``, zero when theta is 0 or pi); inertia about C by the parallel-axis
  theorem, I = I_a + m_a |lc_a - C|^2 + I_b + m_b |l_a + lc_b e^{i theta} - C|^2.
- j = 0: link 0 is fixed to the ground and the remaining arm's base sits at joint 1,
  l_0 e^{i theta} from the origin (the dynamics do not see where the base is; the locked
  arm's tip is the full arm's tip minus ``base``).

Coordinates: q_locked = q[keep] + offset, where ``keep`` are the other joints and the
offsets are beta on joint j-1 and theta - beta on joint j+1 (theta on joint 1 when j = 0);
all zero for a lock of joint j >= 1 at 0. Limits shift with them,
friction of the locked joint is dropped, gravity is kept.

Table 4.18 (the 2-link UARM, joint 3 locked at its extended position) prints link 2 as
m = 0.932 kg, l = 0.464 m, lc = 0.237 m and I = 0.0322 kg m^2: the mass, length and centre
of mass are the merged ones (lc = 0.23647 m, printed 0.237), the inertia is I_2 + I_3 =
0.0167 + 0.0155 without the parallel-axis terms; with them it is 0.0429 kg m^2
(``config/arms/uarm2_locked.yaml``).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model.arm import Arm, Friction, Link, unchecked_link
from uarm_ros.model.errors import ArmConfigError

Array = NDArray[np.float64]

_FOLDED = 1e-12   # a merged link shorter than this fraction of the reach has folded to a point


@dataclass(frozen=True, eq=False)
class LockedJoint:
    """The arm with joint ``joint`` (0-based) locked at ``angle`` (rad), and the map between
    its coordinates and the full arm's: ``q_locked = q_full[keep] + offset``. ``base`` (m)
    is where the locked arm's base sits in the full arm's frame (non-zero only for joint 0)."""

    full: Arm
    arm: Arm
    joint: int
    angle: float
    keep: tuple[int, ...]
    offset: Array
    base: Array

    def reduce(self, q: ArrayLike) -> Array:
        """The locked arm's angles for the full arm's ``q`` (its joint ``joint`` ignored)."""
        q_ = np.asarray(q, dtype=float)
        if q_.shape[-1:] != (self.full.n,):
            raise ValueError(f"q: expected {self.full.n} joint angles, got shape {q_.shape}")
        return np.asarray(q_[..., list(self.keep)] + self.offset, dtype=np.float64)

    def expand(self, q_locked: ArrayLike) -> Array:
        """The full arm's angles for the locked arm's ``q_locked``, with the lock's angle."""
        ql = np.asarray(q_locked, dtype=float)
        if ql.shape[-1:] != (self.arm.n,):
            raise ValueError(f"q_locked: expected {self.arm.n} joint angles, got shape {ql.shape}")
        out = np.full(ql.shape[:-1] + (self.full.n,), self.angle)
        out[..., list(self.keep)] = ql - self.offset
        return out


def merge_links(a: Link, b: Link, angle: float) -> tuple[Link, float]:
    """Links ``a`` and ``b`` joined rigidly at the relative angle ``angle`` (rad): the merged
    link and the angle beta of its axis in ``a``'s frame (module docstring)."""
    v = a.length + b.length * cmath.exp(1j * angle)
    length = abs(v)
    if length <= _FOLDED * (a.length + b.length):
        raise ArmConfigError(
            f"locking at {math.degrees(angle):g} deg folds the two links onto each other "
            f"(lengths {a.length:g} and {b.length:g} m): the merged link would end at its own "
            "joint, which an arm of links cannot describe")
    beta = cmath.phase(v)
    mass = a.mass + b.mass
    pa = complex(a.com, a.com_lateral)
    pb = a.length + cmath.exp(1j * angle) * complex(b.com, b.com_lateral)
    c = (a.mass * pa + b.mass * pb) / mass
    inertia = a.inertia + a.mass * abs(pa - c) ** 2 + b.inertia + b.mass * abs(pb - c) ** 2
    along = c * cmath.exp(-1j * beta)
    lateral = along.imag if abs(along.imag) > 1e-15 * length else 0.0
    return unchecked_link(mass, inertia, length, along.real, lateral), beta


def lock_joint(arm: Arm, joint: int, angle: float) -> LockedJoint:
    """Lock ``joint`` (0-based) of ``arm`` at ``angle`` (rad, within its limits): the
    equivalent arm of n - 1 joints and the coordinate map (module docstring)."""
    j = int(joint)
    if not 0 <= j < arm.n:
        raise ArmConfigError(f"joint index {joint}: the arm has joints 0..{arm.n - 1} "
                             f"(joints 1..{arm.n} of the text)")
    if arm.n < 3:
        raise ArmConfigError(f"locking joint {j + 1} of a {arm.n}-link arm leaves one link; an "
                             "arm needs at least 2")
    theta = float(angle)
    if not math.isfinite(theta):
        raise ArmConfigError(f"angle: {angle!r}; a finite angle in rad")
    lim = None if arm.limits is None else arm.limits[j]
    if lim is not None and not lim[0] - 1e-12 <= theta <= lim[1] + 1e-12:
        raise ArmConfigError(
            f"joint {j + 1} cannot be locked at {math.degrees(theta):g} deg: outside its limits "
            f"[{math.degrees(lim[0]):g}, {math.degrees(lim[1]):g}] deg")
    keep = tuple(k for k in range(arm.n) if k != j)
    offset = np.zeros(arm.n - 1)
    base = np.zeros(2)
    links = list(arm.links)
    if j == 0:
        base = arm.links[0].length * np.array([math.cos(theta), math.sin(theta)])
        offset[0] = theta
        del links[0]
    else:
        merged, beta = merge_links(arm.links[j - 1], arm.links[j], theta)
        links[j - 1:j + 1] = [merged]
        offset[j - 1] = beta                       # joint j-1 of the full arm
        if j + 1 < arm.n:
            offset[j] = theta - beta               # joint j+1 of the full arm
    limits = None
    if arm.limits is not None:
        limits = tuple(None if arm.limits[k] is None else
                       (arm.limits[k][0] + offset[i], arm.limits[k][1] + offset[i])  # type: ignore[index]
                       for i, k in enumerate(keep))
    assert arm.friction is not None
    friction = Friction(viscous=tuple(arm.friction.viscous[k] for k in keep),
                        coulomb=tuple(arm.friction.coulomb[k] for k in keep))
    name = f"{arm.name} (joint {j + 1} locked at {math.degrees(theta):g} deg)"
    locked = Arm(links=tuple(links), gravity=arm.gravity, limits=limits, friction=friction,
                 name=name)
    offset.flags.writeable = False
    base.flags.writeable = False
    return LockedJoint(arm, locked, j, theta, keep, offset, base)


__all__ = ["LockedJoint", "lock_joint", "merge_links"]
