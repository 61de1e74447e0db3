"""What the arm looks like at one instant: the one description both renderers draw (the
``markers`` node's MarkerArray for RViz/Foxglove, and the animations of ``bag animate``,
``simulate --animate``, ``plan --animate``). Pure Python: no ROS, no matplotlib.

A :class:`Scene` holds, in metres in the arm's plane (the base at the origin, x along
``q = 0``, y up, the frame ``base_link`` of :meth:`uarm_ros.model.Arm.to_urdf`):

- the joint positions and tip of the arm (forward kinematics of the angles shown);
- each joint's look: its role and brake state (:class:`JointLook`);
- the set-point as a ghost arm (optional);
- the obstacles' polygons, the tip's recent trace, a caption (phase and time), and whether
  the state shown is stale (no fresh joint state).

Colours are RGBA in [0, 1] and defined once, here (:data:`LOOK_COLOURS`, :data:`COLOURS`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm, JointRoles

Array = NDArray[np.float64]
RGBA = tuple[float, float, float, float]


class JointLook(Enum):
    """How a joint is drawn: its role and, for a passive joint, its brake."""

    ACTIVE = "active"                     # a motor
    PASSIVE_FREE = "passive, free"        # a brake, released
    PASSIVE_LOCKED = "passive, locked"    # a brake, engaged
    PASSIVE_UNKNOWN = "passive, brake state unknown"
    UNKNOWN = "role unknown"


LOOK_COLOURS: dict[JointLook, RGBA] = {
    JointLook.ACTIVE: (0.12, 0.47, 0.71, 1.0),          # blue
    JointLook.PASSIVE_FREE: (1.0, 0.65, 0.0, 1.0),      # orange
    JointLook.PASSIVE_LOCKED: (0.80, 0.10, 0.10, 1.0),  # red
    JointLook.PASSIVE_UNKNOWN: (0.55, 0.55, 0.55, 1.0),
    JointLook.UNKNOWN: (0.55, 0.55, 0.55, 1.0),
}
"""Joint colours by look."""

COLOURS: dict[str, RGBA] = {
    "link": (0.25, 0.25, 0.30, 1.0),
    "link_stale": (0.70, 0.70, 0.70, 1.0),
    "ghost": (0.35, 0.35, 0.35, 0.35),
    "obstacle": (0.55, 0.55, 0.55, 1.0),
    "trace": (0.10, 0.60, 0.25, 1.0),
    "tip": (1.0, 0.0, 1.0, 1.0),          # magenta: the tests find the drawn tip by it
    "base": (0.0, 0.0, 0.0, 1.0),
    "text": (0.0, 0.0, 0.0, 1.0),
}
"""Colours of everything else."""


def joint_looks(roles: JointRoles | None, brakes: ArrayLike | None, n: int) -> tuple[JointLook, ...]:
    """The look of each of ``n`` joints: ``roles`` (None: unknown), ``brakes`` (n,) per-joint
    brake engaged, 1/0, NaN where unknown (None: all unknown; ignored at active joints)."""
    b = np.full(n, np.nan) if brakes is None else np.asarray(brakes, dtype=float)
    if b.shape != (n,):
        raise ValueError(f"brakes: expected {n} flags (one per joint), got shape {b.shape}")
    if roles is None:
        return (JointLook.UNKNOWN,) * n
    if roles.n != n:
        raise ValueError(f"roles are for {roles.n} joints, the arm has {n}")
    out = []
    for j in range(n):
        if j in roles.active:
            out.append(JointLook.ACTIVE)
        elif math.isnan(b[j]):
            out.append(JointLook.PASSIVE_UNKNOWN)
        else:
            out.append(JointLook.PASSIVE_LOCKED if b[j] >= 0.5 else JointLook.PASSIVE_FREE)
    return tuple(out)


def phase_caption(strategy: str, controlled: Sequence[int], locked: Sequence[int]) -> str:
    """``"P motion: controlled [3], locked [2]"`` (1-based joints), as the controller and the
    PTP runner describe a motion (:meth:`uarm_ros.model.Motion.describe`)."""
    return f"{strategy} motion: controlled {list(controlled)}, locked {list(locked)}"


@dataclass(frozen=True, eq=False)
class Scene:
    """The arm at one instant (module docstring). ``points`` (n + 1, 2): the n joints, base
    first, then the tip; ``ghost`` the same for the set-point (None: none); ``trace`` (K, 2)
    the tip's recent positions, oldest first; ``heading`` (rad) the last link's direction
    (the sum of the angles)."""

    points: Array
    looks: tuple[JointLook, ...]
    heading: float
    ghost: Array | None = None
    obstacles: tuple[Array, ...] = ()
    trace: Array = field(default_factory=lambda: np.zeros((0, 2)))
    caption: str = ""
    stale: bool = False

    @property
    def tip(self) -> Array:
        return self.points[-1]

    @property
    def link_colour(self) -> RGBA:
        return COLOURS["link_stale" if self.stale else "link"]

    def joint_colours(self) -> list[RGBA]:
        return [LOOK_COLOURS[look] for look in self.looks]


def build_scene(arm: Arm, q: ArrayLike, *, roles: JointRoles | None = None,
                brakes: ArrayLike | None = None, ghost_q: ArrayLike | None = None,
                obstacles: Sequence[ArrayLike] = (), trace: ArrayLike | None = None,
                caption: str = "", stale: bool = False) -> Scene:
    """The scene of ``arm`` at angles ``q`` (rad); ``ghost_q`` the set-point (rad, NaN rows
    or None: no ghost); the rest as :class:`Scene`."""
    q_ = np.asarray(q, dtype=float)
    points = arm.forward_kinematics(q_)
    ghost = None
    if ghost_q is not None:
        g = np.asarray(ghost_q, dtype=float)
        if np.all(np.isfinite(g)):
            ghost = arm.forward_kinematics(g)
    polys = tuple(np.asarray(p, dtype=float) for p in obstacles)
    tr = np.zeros((0, 2)) if trace is None else np.asarray(trace, dtype=float).reshape(-1, 2)
    return Scene(points, joint_looks(roles, brakes, arm.n), float(np.sum(q_)), ghost, polys, tr,
                 caption, stale)


class TipTrace:
    """The tip's positions over the last ``span`` seconds (at most ``max_points``), for a
    live display: :meth:`add` one sample, :meth:`points` (K, 2) oldest first. A sample older
    than the newest (a restarted clock) clears the trace."""

    def __init__(self, span: float, max_points: int = 2000) -> None:
        if not (math.isfinite(span) and span >= 0):
            raise ValueError(f"span: {span!r} s; must be a finite number >= 0")
        self.span = float(span)
        self._samples: deque[tuple[float, float, float]] = deque(maxlen=max(1, max_points))

    def add(self, t: float, tip: ArrayLike) -> None:
        if self.span == 0:
            return
        s = self._samples
        if s and t < s[-1][0]:
            s.clear()
        x, y = (float(v) for v in np.asarray(tip, dtype=float)[:2])
        s.append((t, x, y))
        while s and s[0][0] < t - self.span:
            s.popleft()

    def clear(self) -> None:
        self._samples.clear()

    def __len__(self) -> int:
        return len(self._samples)

    def points(self) -> Array:
        if not self._samples:
            return np.zeros((0, 2))
        return np.array([(x, y) for _, x, y in self._samples])
