"""Cartesian control of the active Cartesian coordinates (section 4.7, (4.46)-(4.48)).

The tip's Cartesian coordinates x = (x, y) are split into the n_a active ones x_a
(controlled) and the passive ones x_p. With K = J^-1 (the free joints' Jacobian is
square here, see below) and (3.41), qdd = K xdd - K Jdot qd, the open-loop relation
(4.46), as read in docs/errata.md#eq-4-46, is::

    tau_a = [M_a - M_a K_p (M_u K_p)^-1 M_u] (K_a xdd_a - K Jdot qd)
            - M_a K_p (M_u K_p)^-1 b_u + b_a                                 (4.46)

where M_a, M_u are the rows of M for the active and the unlocked passive joints
(columns: the free joints, locked joints eliminated) and K = [K_a K_p] is split by
columns into the active and passive coordinates. It has the form of (4.6),
tau_a = Mbar xdd_a + bbar, so the same control laws apply: the VSC of (4.47)-(4.48)
is :class:`~uarm_ros.control.laws.VariableStructureController` on x_a (s and eps in
m/s, Gamma in 1/s, P in m/s^2), following a set-point or any trajectory of
:mod:`uarm_ros.control.trajectories` (Example 4.5: a :class:`Sinusoid`).

Which joints are free: the active joints and ``unlocked`` passive ones, exactly two in
all, so that the 2 x 2 Jacobian J_f of the free joints maps their velocities one to one
onto (x, y) and (3.41) holds as an identity (with more free joints than coordinates
the pseudo-inverse of J would give the minimum-norm qdd only, not the arm's motion).
Refused with a clear error: a singular J_f (a kinematic singularity) and a singular
M_u K_p (section 4.7's controllability condition), each by a condition test like
:mod:`uarm_ros.control.strategies`: cond_F(J_f), and
||M_u||_F ||K_p||_F ||(M_u K_p)^-1||_F for M_u K_p, against ``max_condition``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, NoReturn

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.brake_limit import BrakeLimit
from uarm_ros.control.errors import ControlError, NotInvertibleError
from uarm_ros.control.laws import ControlLaw, TorqueStage
from uarm_ros.control.strategies import DEFAULT_MAX_CONDITION, small_inverse
from uarm_ros.control.trajectories import Reference
from uarm_ros.model import Arm, JointRoles, JointRolesError
from uarm_ros.model.kinematics import planar_kinematics
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]
COORDINATES = ("x", "y")


@dataclass(frozen=True)
class CartesianMotion:
    """Active Cartesian coordinates (0 = x, 1 = y of the tip) and unlocked passive joints.

    Valid when n_a coordinates are active and the active plus unlocked joints number two
    (see the module docstring); the other passive joints are locked.
    """

    roles: JointRoles
    coordinates: tuple[int, ...]
    unlocked: tuple[int, ...]

    def __post_init__(self) -> None:
        r = self.roles
        coords = tuple(int(c) for c in self.coordinates)
        unlocked = tuple(sorted(int(i) for i in self.unlocked))
        object.__setattr__(self, "coordinates", coords)
        object.__setattr__(self, "unlocked", unlocked)
        if len(set(coords)) != len(coords) or any(c not in (0, 1) for c in coords):
            raise JointRolesError(f"coordinates {coords}: each of x (0) and y (1) at most once")
        if len(coords) != r.n_a:
            raise JointRolesError(
                f"{len(coords)} active Cartesian coordinates {self.coordinate_names} for "
                f"{r.n_a} actuators: exactly n_a coordinates are controlled (section 3.4)")
        bad = [i + 1 for i in unlocked if i not in r.passive]
        if bad:
            raise JointRolesError(f"joints {bad} cannot be unlocked: only passive joints "
                                  f"{r.passive_joints} have brakes")
        if r.n_a + len(unlocked) != 2:
            raise JointRolesError(
                f"active joints {r.active_joints} and unlocked joints {[i + 1 for i in unlocked]}"
                f": Cartesian control of the tip's (x, y) needs exactly 2 free joints "
                f"(unlock {2 - r.n_a} passive joint(s), lock the others)")

    @classmethod
    def make(cls, roles: JointRoles, coordinates: str | Sequence[int] = "x",
             unlocked: Sequence[int] | None = None) -> CartesianMotion:
        """From ``"x"``, ``"y"`` or ``"xy"`` (or indices); ``unlocked`` (0-based) defaults to
        the only choice when there is one."""
        if isinstance(coordinates, str):
            try:
                coords = tuple(COORDINATES.index(ch) for ch in coordinates.lower())
            except ValueError:
                raise JointRolesError(f"coordinates {coordinates!r}: use 'x', 'y' or 'xy'") from None
        else:
            coords = tuple(coordinates)
        if unlocked is None:
            need = 2 - roles.n_a
            if need == 0:
                unlocked = ()
            elif len(roles.passive) == need:
                unlocked = roles.passive
            else:
                raise JointRolesError(
                    f"unlocked: choose {need} of the passive joints {roles.passive_joints} to "
                    "unlock for Cartesian control")
        return cls(roles, coords, tuple(unlocked))

    @property
    def free(self) -> tuple[int, ...]:
        return tuple(sorted(self.roles.active + self.unlocked))

    @property
    def passive_coordinates(self) -> tuple[int, ...]:
        return tuple(c for c in (0, 1) if c not in self.coordinates)

    @property
    def coordinate_names(self) -> list[str]:
        return [COORDINATES[c] for c in self.coordinates]

    def describe(self) -> str:
        locked = [i + 1 for i in self.roles.passive if i not in self.unlocked]
        return (f"Cartesian motion: controlled {self.coordinate_names}, unlocked "
                f"{[i + 1 for i in self.unlocked]}, locked {locked}")


class CartesianOutput(NamedTuple):
    """One cycle of Cartesian control."""

    tau: Array                # (n,) joint torques after the limiter, zeros at passive joints
    tau_a: Array              # (n_a,) torques of (4.46) before the limiter
    u: Array                  # (n_a,) auxiliary input (4.48), m/s^2
    s: Array | None           # sliding variable (4.47), m/s
    x: Array                  # (n_a,) measured active coordinates, m
    xd: Array                 # (n_a,) their velocities, m/s
    condition: float          # largest condition measure of the inverted matrices
    limited: tuple[int, ...]  # active joints (1-based) the limiter cut this cycle
    brake_limited: bool = False  # the brake limit scaled tau_a this cycle (brake_limit.py)


def _fro(X: Array) -> float:
    v = X.ravel()
    return math.sqrt(float(v @ v))


class CartesianController:
    """Feedback linearisation (4.46) of the active Cartesian coordinates plus a control law
    (the VSC (4.47)-(4.48)) and an optional torque limiter.

    ``arm`` is the estimated model (M, b). ``kinematics`` is the arm whose lengths give
    the tip position x, J and Jdot: by default ``arm`` itself, so that a (B.1) estimate
    with du_l != 1 also mis-measures x (the measured x is the model's, not the tip's);
    pass the calibrated nominal arm to keep the uncertainty in the dynamics only.
    """

    def __init__(self, arm: Arm, motion: CartesianMotion, law: ControlLaw,
                 limiter: TorqueStage | None = None, *,
                 max_condition: float = DEFAULT_MAX_CONDITION,
                 kinematics: Arm | None = None,
                 brake_limit: BrakeLimit | None = None) -> None:
        kin = arm if kinematics is None else kinematics
        for model in (arm, kin):
            if motion.roles.n != model.n:
                raise ControlError(f"{motion.describe()}: the motion is for a "
                                   f"{motion.roles.n}-joint arm, the model {model.name!r} has "
                                   f"{model.n} joints")
        if law.n != motion.roles.n_a:
            raise ValueError(f"law {law!r} controls {law.n} coordinates; the motion controls "
                             f"{motion.coordinate_names}")
        if not (max_condition > 1.0 and math.isfinite(max_condition)):
            raise ValueError(f"max_condition: {max_condition}; must be a finite number > 1")
        if limiter is not None:
            limiter.check(motion.roles.n_a)
        law.reset()
        self.arm, self.motion, self.law, self.limiter = arm, motion, law, limiter
        self.kinematics = kin
        self.max_condition = float(max_condition)
        self.n = arm.n
        r = motion.roles
        f = motion.free
        self._a = np.asarray(r.active, dtype=np.intp)
        self._u = np.asarray(motion.unlocked, dtype=np.intp)
        self._f = np.asarray(f, dtype=np.intp)
        self._ca = np.asarray(motion.coordinates, dtype=np.intp)
        self._cp = np.asarray(motion.passive_coordinates, dtype=np.intp)
        self._ix_af = np.ix_(self._a, self._f)
        self._ix_uf = np.ix_(self._u, self._f)
        self._lengths = tuple(kin.lengths.tolist())
        self._active_joints = tuple(r.active_joints)
        self.brake_limit = brake_limit
        self._active = tuple(int(j) for j in r.active)
        self._locked = tuple(j for j in r.passive if j not in motion.unlocked)

    def open_loop(self, q: Array, qd: Array) -> tuple[Array, Array, float, Array, Array]:
        """(Mbar, bbar, condition, x_a, xd_a) of (4.46) at the state (q, qd)."""
        M = self.arm.inertia(q)
        b = self.arm.bias(q, qd)
        self._Mb = (M, b)                              # the brake limit's, in compute
        tip, J, Jdqd = planar_kinematics(self._lengths, q, qd)
        J_f = J[:, self._f]
        (j00, j01), (j10, j11) = J_f.tolist()
        det = j00 * j11 - j01 * j10
        if det == 0.0:
            self._refuse("J", math.inf, q)
        K = np.array([[j11 / det, -j01 / det], [-j10 / det, j00 / det]])     # J_f^-1
        kj = _fro(J_f) * _fro(K)
        if not kj <= self.max_condition:   # NaN-safe
            self._refuse("J", kj, q)
        xd = J @ qd
        h = K @ Jdqd                                   # K Jdot qd
        K_a = K[:, self._ca]
        M_a = M[self._ix_af]
        b_a = b[self._a]
        if self._u.size == 0:                          # both coordinates active: no x_p
            Mbar, bbar, cond = M_a @ K_a, b_a - M_a @ h, kj
        else:
            K_p = K[:, self._cp]
            M_u = M[self._ix_uf]
            Y_inv = small_inverse(M_u @ K_p)
            if Y_inv is None:
                self._refuse("M_u K_p", math.inf, q)
            ky = _fro(M_u) * _fro(K_p) * _fro(Y_inv)
            if not ky <= self.max_condition:
                self._refuse("M_u K_p", ky, q)
            G = M_a @ (K_p @ Y_inv)                    # M_a K_p (M_u K_p)^-1
            T = M_a - G @ M_u
            Mbar = T @ K_a                                 # (4.46)
            bbar = b_a - T @ h - G @ b[self._u]
            cond = max(kj, ky)
        return Mbar, bbar, cond, tip[self._ca], xd[self._ca]

    def compute(self, t: float, q: ArrayLike, qd: ArrayLike, ref: Reference) -> CartesianOutput:
        """Joint torques for the reference of the active coordinates (m, m/s, m/s^2)."""
        q_ = np.asarray(q, dtype=float)
        qd_ = np.asarray(qd, dtype=float)
        if ref.q.shape[0] != self._ca.size:
            raise ValueError(f"reference for {ref.q.shape[0]} coordinates; the motion controls "
                             f"{self.motion.coordinate_names}")
        Mbar, bbar, cond, x, xd = self.open_loop(q_, qd_)
        u = self.law.update(t, x, xd, ref)
        tau_a = Mbar @ u + bbar
        if not math.isfinite(float(tau_a.sum())):
            raise ControlError(f"{self.motion.describe()}: non-finite torque {tau_a.tolist()} "
                               f"from q = {q_.tolist()} rad, qd = {qd_.tolist()} rad/s, u = "
                               f"{u.tolist()}; the measured state or the reference is not finite")
        applied = tau_a
        limited: tuple[int, ...] = ()
        if self.limiter is not None:
            applied, limited = self.limiter.limit(tau_a, self._active_joints, t)
        braked = False
        if self.brake_limit is not None and self._locked:
            M, b = self._Mb
            applied, braked = self.brake_limit.limit(M, b, applied, self._active, self._locked)
        tau = np.zeros(self.n)
        tau[self._a] = applied
        return CartesianOutput(tau, tau_a, u, self.law.surface, x, xd, cond, limited, braked)

    def _refuse(self, matrix: str, condition: float, q: Array) -> NoReturn:
        q_deg = [round(float(v), 3) for v in rad_to_deg(q)]
        if not all(math.isfinite(v) for v in q_deg) or math.isnan(condition):
            raise ControlError(f"{self.motion.describe()}: the model terms are not finite at "
                               f"q = {q_deg} deg; the measured state or the model is invalid")
        why = ("a kinematic singularity of the free joints" if matrix == "J"
               else "the active coordinates are not controllable here (section 4.7)")
        what = "is singular" if not math.isfinite(condition) else (
            f"has condition {condition:.3g} > max_condition = {self.max_condition:.3g}")
        raise NotInvertibleError(
            f"{self.motion.describe()} at q = {q_deg} deg: {matrix} {what}: {why}",
            strategy="Cartesian", matrix=matrix, condition=condition,
            max_condition=self.max_condition, joints=[i + 1 for i in self.motion.free],
            q_deg=q_deg)
