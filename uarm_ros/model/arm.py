"""The n-link planar serial arm and its rigid-body terms (chapter 3).

Conventions (fixed for the whole project): revolute joints about +z, relative
angles counter-clockwise, ``q = 0`` stretches the arm along +x, gravity acts
along -y with magnitude ``gravity`` (m/s^2). SI units and radians.

The rigid-body terms M(q), C(q, qd) and G(q) of (3.1) come from Pinocchio
through a ``pin.Model`` built from the arm's description: one implementation
of M and b behind this API, used by controllers and analyses alike. Each
``Arm`` owns its ``pin.Data`` work space, so an ``Arm`` is cheap to call but
not to be shared between threads (make one per thread with :meth:`Arm.copy`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model.errors import ArmConfigError
from uarm_ros.model.kinematics import planar_kinematics

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Link:
    """One rigid link: mass (kg), inertia about its centre of mass (kg m^2),
    length (m) and distance from its joint to its centre of mass, ``com`` (m), along the
    link's axis (the line from its joint to the next joint, or to the tip).

    ``com_lateral`` (m, default 0) is the centre of mass's distance from that axis, to its
    left (counter-clockwise normal). The text's links have none; a bent rigid body has one,
    such as two links merged by a lock at an angle (:func:`uarm_ros.model.locked.lock_joint`).
    """

    mass: float
    inertia: float
    length: float
    com: float
    com_lateral: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "inertia", "length", "com", "com_lateral"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ArmConfigError(f"{name}: {value} is not a finite number")
        if self.mass <= 0:
            raise ArmConfigError(f"mass: {self.mass} kg; a link's mass must be > 0")
        if self.inertia < 0:
            raise ArmConfigError(f"inertia: {self.inertia} kg m^2; must be >= 0")
        if self.length <= 0:
            raise ArmConfigError(f"length: {self.length} m; must be > 0")
        if not 0 <= self.com <= self.length:
            raise ArmConfigError(
                f"com: {self.com} m is outside the link; it must lie in [0, length={self.length}]"
            )


@dataclass(frozen=True)
class Friction:
    """Joint friction F(qd) of (3.1): viscous (N m s/rad) and Coulomb (N m) per joint."""

    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.viscous) != len(self.coulomb):
            raise ArmConfigError(
                f"friction: viscous has {len(self.viscous)} entries, coulomb {len(self.coulomb)};"
                " give one of each per joint"
            )
        for name in ("viscous", "coulomb"):
            for j, value in enumerate(getattr(self, name), start=1):
                if not (np.isfinite(value) and value >= 0):
                    raise ArmConfigError(f"friction.{name}[joint {j}]: {value}; must be >= 0")

    @classmethod
    def none(cls, n: int) -> Friction:
        return cls(viscous=(0.0,) * n, coulomb=(0.0,) * n)

    def torque(self, qd: Array) -> Array:
        """F(qd) = viscous * qd + coulomb * sign(qd)  (the F of (3.1))."""
        return np.asarray(self.viscous) * qd + np.asarray(self.coulomb) * np.sign(qd)

    @property
    def is_zero(self) -> bool:
        return not (any(self.viscous) or any(self.coulomb))


def unchecked_link(mass: float, inertia: float, length: float, com: float,
                   com_lateral: float = 0.0) -> Link:
    """A Link whose centre of mass is not bound to [0, length] along its axis: a parameter
    estimate (B.1, where du(lc) > du(l) is allowed) or a bent rigid body (a lock at an angle
    can put the merged centre of mass behind the joint). The caller vouches for the values."""
    link = object.__new__(Link)
    for name, value in (("mass", mass), ("inertia", inertia), ("length", length), ("com", com),
                        ("com_lateral", com_lateral)):
        object.__setattr__(link, name, float(value))
    return link


def _as_vector(x: ArrayLike, n: int, name: str) -> Array:
    v = np.asarray(x, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name}: expected a vector of {n} values, got shape {v.shape}")
    return v


@dataclass(frozen=True)
class Arm:
    """An n-link planar serial arm with revolute joints (n >= 2).

    ``limits`` are per-joint ``(lower, upper)`` in radians, or None for a
    joint free to turn all the way round.
    """

    links: tuple[Link, ...]
    gravity: float = 0.0
    limits: tuple[tuple[float, float] | None, ...] | None = None
    friction: Friction | None = None
    name: str = "arm"
    _pin: Any = field(default=None, init=False, repr=False, compare=False)
    _has_friction: bool = field(default=False, init=False, repr=False, compare=False)
    _lengths: tuple[float, ...] = field(default=(), init=False, repr=False, compare=False)

    # ----------------------------------------------------------------- build
    def __post_init__(self) -> None:
        links = tuple(self.links)
        object.__setattr__(self, "links", links)
        if len(links) < 2:
            raise ArmConfigError(f"links: {len(links)} given; an arm needs at least 2 links")
        if not np.isfinite(self.gravity):
            raise ArmConfigError(f"gravity: {self.gravity} is not finite")
        n = len(links)
        if self.limits is not None:
            limits = tuple(None if lim is None else (float(lim[0]), float(lim[1]))
                           for lim in self.limits)
            if len(limits) != n:
                raise ArmConfigError(f"limits: {len(limits)} given for {n} joints; give one per joint")
            for j, lim in enumerate(limits, start=1):
                if lim is not None and not lim[0] < lim[1]:
                    raise ArmConfigError(f"limits[joint {j}]: lower {lim[0]} must be < upper {lim[1]}")
            object.__setattr__(self, "limits", limits)
        friction = self.friction if self.friction is not None else Friction.none(n)
        if len(friction.viscous) != n:
            raise ArmConfigError(
                f"friction: {len(friction.viscous)} entries for {n} joints; give one per joint"
            )
        object.__setattr__(self, "friction", friction)
        object.__setattr__(self, "_has_friction", not friction.is_zero)
        object.__setattr__(self, "_lengths", tuple(k.length for k in links))
        model = self._build_pin_model()
        object.__setattr__(self, "_pin", (model, model.createData()))

    def _build_pin_model(self) -> pin.Model:
        """A chain of revolute-z joints; joint i sits at the tip of link i-1."""
        model = pin.Model()
        model.name = self.name
        parent = 0
        for i, link in enumerate(self.links):
            offset = self.links[i - 1].length if i > 0 else 0.0
            placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
            jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
            inertia = pin.Inertia(link.mass, np.array([link.com, link.com_lateral, 0.0]),
                                  np.diag([link.inertia] * 3))
            model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
            parent = jid
        model.gravity = pin.Motion(np.array([0.0, -self.gravity, 0.0]), np.zeros(3))
        return model

    @property
    def pin_model(self) -> pin.Model:
        """The Pinocchio model behind M and b (read-only use, please)."""
        return self._pin[0]

    @property
    def n(self) -> int:
        return len(self.links)

    @property
    def lengths(self) -> Array:
        return np.array([link.length for link in self.links])

    def copy(self) -> Arm:
        """A new Arm with the same description and its own work space."""
        return dataclasses.replace(self)

    def replace(self, **changes: Any) -> Arm:
        return dataclasses.replace(self, **changes)

    def scaled(self, du: float | Sequence[float]) -> Arm:
        """The controller's estimate of this arm: parameters scaled by du = (m, l, lc, I) (B.1)."""
        d = np.broadcast_to(np.asarray(du, dtype=float), (4,))
        if np.any(d <= 0):
            raise ValueError(f"du: {list(d)}; every uncertainty factor must be > 0")
        # An estimate is a model, not a body: its lc may exceed its l (du(3) > du(2)),
        # so the physical check of Link is skipped here on purpose, never clamped.
        links = tuple(
            unchecked_link(d[0] * k.mass, d[3] * k.inertia, d[1] * k.length, d[2] * k.com,
                           d[2] * k.com_lateral)
            for k in self.links
        )
        return dataclasses.replace(self, links=links, name=f"{self.name} (du={list(d)})")

    def locked(self, joint: int, angle: float) -> Arm:
        """The equivalent shorter arm with ``joint`` (0-based) locked at ``angle`` (rad): the
        links on either side become one rigid body (Table 4.18 with joint 3 locked at 0, the
        parallel-axis terms included). Its joint angles differ from the full arm's by constant
        offsets when the lock is not at 0; :func:`uarm_ros.model.locked.lock_joint` gives the
        arm with that mapping."""
        from uarm_ros.model.locked import lock_joint

        return lock_joint(self, joint, angle).arm

    def joint_limits(self, default: tuple[float, float] = (-np.pi, np.pi)) -> Array:
        """(n, 2) array of joint limits in radians; unlimited joints get ``default``."""
        out = np.empty((self.n, 2))
        for i in range(self.n):
            lim = None if self.limits is None else self.limits[i]
            out[i] = default if lim is None else lim
        return out

    # ------------------------------------------------------- rigid-body terms
    def inertia(self, q: ArrayLike) -> Array:
        """M(q), the n x n inertia matrix of (3.1)."""
        model, data = self._pin
        return pin.crba(model, data, _as_vector(q, self.n, "q")).copy()

    def bias(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """b(q, qd) = C(q, qd) qd + G(q) + F(qd), the noninertial torques of (3.2)."""
        model, data = self._pin
        qd_ = _as_vector(qd, self.n, "qd")
        b = pin.nonLinearEffects(model, data, _as_vector(q, self.n, "q"), qd_).copy()
        if self._has_friction:
            assert self.friction is not None
            b += self.friction.torque(qd_)
        return b

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """C(q, qd) of (3.11) (Christoffel symbols), so that Mdot - 2C is skew-symmetric."""
        model, data = self._pin
        return pin.computeCoriolisMatrix(
            model, data, _as_vector(q, self.n, "q"), _as_vector(qd, self.n, "qd")
        ).copy()

    def gravity_torque(self, q: ArrayLike) -> Array:
        """G(q) of (3.1)."""
        model, data = self._pin
        return pin.computeGeneralizedGravity(model, data, _as_vector(q, self.n, "q")).copy()

    def friction_torque(self, qd: ArrayLike) -> Array:
        """F(qd) of (3.1)."""
        assert self.friction is not None
        return self.friction.torque(_as_vector(qd, self.n, "qd"))

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> Array:
        """qdd = M^-1 (tau - b), the fully actuated dynamics of (3.2)."""
        rhs = _as_vector(tau, self.n, "tau") - self.bias(q, qd)
        return np.asarray(np.linalg.solve(self.inertia(q), rhs), dtype=np.float64)

    def inertia_many(self, Q: ArrayLike) -> Array:
        """M at each row of Q (N x n): an (N, n, n) array, through the same Pinocchio model."""
        Qa = np.asarray(Q, dtype=float)
        if Qa.ndim != 2 or Qa.shape[1] != self.n:
            raise ValueError(f"Q: expected shape (N, {self.n}), got {Qa.shape}")
        model, data = self._pin
        out = np.empty((Qa.shape[0], self.n, self.n))
        crba = pin.crba
        for k in range(Qa.shape[0]):
            out[k] = crba(model, data, Qa[k])
        return out

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """K = qd^T M qd / 2 (Property 3)."""
        qd_ = _as_vector(qd, self.n, "qd")
        return 0.5 * float(qd_ @ self.inertia(q) @ qd_)

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy (zero at y = 0), J."""
        model, data = self._pin
        return float(pin.computePotentialEnergy(model, data, _as_vector(q, self.n, "q")))

    # ------------------------------------------------------------ kinematics
    def forward_kinematics(self, q: ArrayLike) -> Array:
        """(n + 1, 2) positions: the n joints, base first, then the tip (end effector)."""
        q_ = _as_vector(q, self.n, "q")
        phi = np.cumsum(q_)
        steps = self.lengths[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])

    def tip(self, q: ArrayLike) -> Array:
        """End-effector position (x, y), m."""
        q_ = _as_vector(q, self.n, "q")
        return planar_kinematics(self._lengths, q_, np.zeros(self.n))[0]

    def jacobian(self, q: ArrayLike) -> Array:
        """2 x n Jacobian of the end effector's (x, y): xd = J(q) qd (3.40), as (2.16) for n=3."""
        q_ = _as_vector(q, self.n, "q")
        return planar_kinematics(self._lengths, q_, np.zeros(self.n))[1]

    def tip_kinematics(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array, Array]:
        """(tip, J, Jdot qd) in one pass, for the Cartesian control loop (3.40)-(3.41)."""
        return planar_kinematics(self._lengths, _as_vector(q, self.n, "q"),
                                 _as_vector(qd, self.n, "qd"))

    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """dJ/dt (2 x n), for the J-dot qd term of (3.41)."""
        q_ = _as_vector(q, self.n, "q")
        phid = np.cumsum(_as_vector(qd, self.n, "qd"))
        phi = np.cumsum(q_)
        ax = -self.lengths * np.cos(phi) * phid
        ay = -self.lengths * np.sin(phi) * phid
        return np.vstack([np.cumsum(ax[::-1])[::-1], np.cumsum(ay[::-1])[::-1]])

    # ----------------------------------------------------------- description
    def to_dict(self) -> dict[str, Any]:
        """The arm as the YAML schema of :func:`uarm_ros.model.arm_file.arm_from_dict`."""
        out: dict[str, Any] = {
            "name": self.name,
            "links": [{key: value for key, value in dataclasses.asdict(k).items()
                       if key != "com_lateral" or value != 0.0} for k in self.links],
            "gravity": self.gravity,
        }
        if self.limits is not None:
            out["limits_deg"] = [None if lim is None else [float(np.rad2deg(v)) for v in lim]
                                 for lim in self.limits]
        assert self.friction is not None
        if not self.friction.is_zero:
            out["friction"] = {"viscous": list(self.friction.viscous),
                               "coulomb": list(self.friction.coulomb)}
        return out

    @classmethod
    def from_yaml(cls, path: str) -> Arm:
        """Load an arm from a YAML file (schema in config/arms/README)."""
        from uarm_ros.model.arm_file import arm_from_yaml

        return arm_from_yaml(path)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> Arm:
        from uarm_ros.model.arm_file import arm_from_dict

        return arm_from_dict(data, source)

    @classmethod
    def uniform(cls, n: int, mass: float = 1.0, inertia: float = 0.1, length: float = 0.3,
                com: float | None = None, gravity: float = 0.0) -> Arm:
        """n identical links (Table 3.1 by default)."""
        c = length / 2 if com is None else com
        return cls(links=tuple(Link(mass, inertia, length, c) for _ in range(n)), gravity=gravity)

    def to_urdf(self) -> str:
        """The arm as URDF, the ROS convention for ``robot_description``."""
        from uarm_ros.model.urdf import arm_to_urdf

        return arm_to_urdf(self)


def links_from_table(rows: Iterable[Sequence[float]]) -> tuple[Link, ...]:
    """Links from rows of (m, I, l, lc), the column order of the dissertation's tables."""
    return tuple(Link(mass=m, inertia=i, length=l, com=c) for m, i, l, c in rows)
