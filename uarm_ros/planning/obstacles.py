"""Workspace obstacles, link collisions and the configuration-space obstacle bitmap (Figure 5.4).

Obstacles are simple polygons in the plane of the arm, read from YAML::

    obstacles:
      - polygon: [[0.52, 0.36], [0.64, 0.36], [0.64, 0.50], [0.52, 0.50]]   # metres
        name: upper bin        # optional, used in messages
    link_radius: 0.0           # optional (m): links are capsules of this half-width

A link is the segment between its joint and the next (forward kinematics of the
model), thickened to a capsule of ``link_radius``. It collides with a polygon when
the capsule touches its boundary or the link lies inside it. Touching counts.
The links do not collide with one another (on the UARM they move in stacked
planes) and the base is a point at the origin.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm
from uarm_ros.planning.errors import ObstacleConfigError
from uarm_ros.yaml_files import read_yaml

Array = NDArray[np.float64]

_TOP_KEYS = {"obstacles", "link_radius"}
_ITEM_KEYS = {"polygon", "name"}


# ------------------------------------------------------------------ description
@dataclass(frozen=True, eq=False)
class Obstacle:
    """One simple polygon (V, 2) in metres, vertices in order (either orientation)."""

    polygon: Array
    name: str

    def label(self, index: int) -> str:
        return f"obstacle {index + 1} ({self.name!r})" if self.name else f"obstacle {index + 1}"


@dataclass(frozen=True, eq=False)
class Obstacles:
    """The obstacles of a workspace and the links' half-width (m)."""

    items: tuple[Obstacle, ...] = ()
    link_radius: float = 0.0
    source: str = "<none>"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.link_radius) and self.link_radius >= 0):
            raise ObstacleConfigError(
                f"{self.source}: link_radius: {self.link_radius}; must be a number >= 0 (m)"
            )

    def __len__(self) -> int:
        return len(self.items)

    @cached_property
    def edges(self) -> tuple[Array, Array, Array]:
        """All polygon edges: start points (E, 2), end points (E, 2), owner index (E,)."""
        if not self.items:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.intp)
        starts, ends, owner = [], [], []
        for k, ob in enumerate(self.items):
            starts.append(ob.polygon)
            ends.append(np.roll(ob.polygon, -1, axis=0))
            owner.append(np.full(len(ob.polygon), k, dtype=np.intp))
        return np.vstack(starts), np.vstack(ends), np.concatenate(owner)

    def with_radius(self, link_radius: float) -> Obstacles:
        return Obstacles(self.items, link_radius, self.source)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ObstacleConfigError(f"{where}: {value!r} is not a finite number")
    return float(value)


def _cross(ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    return ax * by - ay * bx


def _check_simple(poly: Array, where: str) -> None:
    v = len(poly)
    a, b = poly, np.roll(poly, -1, axis=0)
    for i in range(v):
        for j in range(i + 1, v):
            if j == i + 1 or (i == 0 and j == v - 1):
                continue     # adjacent edges share a vertex
            d = segment_distance(a[i], b[i], a[j], b[j])
            if d <= 0.0:
                raise ObstacleConfigError(
                    f"{where}: edges {i + 1} and {j + 1} cross; the polygon must be simple "
                    "(vertices in order around its boundary)"
                )
    area = 0.5 * float(np.sum(_cross(poly[:, 0], poly[:, 1],
                                     np.roll(poly[:, 0], -1), np.roll(poly[:, 1], -1))))
    if abs(area) < 1e-12:
        raise ObstacleConfigError(f"{where}: the polygon has zero area; give at least 3 "
                                  "vertices that are not all on one line")


def obstacles_from_dict(data: Any, source: str = "<dict>") -> Obstacles:
    """Build :class:`Obstacles` from the parsed YAML mapping; ``source`` names it in errors."""
    if not isinstance(data, dict):
        raise ObstacleConfigError(f"{source}: the file must hold a mapping with an 'obstacles' list")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ObstacleConfigError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    raw = data.get("obstacles")
    if not isinstance(raw, list):
        raise ObstacleConfigError(f"{source}: obstacles: expected a list of "
                                  "{{polygon: [[x, y], ...]}} entries (metres)")
    items = []
    for k, entry in enumerate(raw):
        where = f"{source}: obstacles[{k}]"
        if not isinstance(entry, dict):
            raise ObstacleConfigError(f"{where}: expected a mapping with a 'polygon' list")
        extra = sorted(set(entry) - _ITEM_KEYS)
        if extra:
            raise ObstacleConfigError(f"{where}: unknown key(s) {extra}; allowed: {sorted(_ITEM_KEYS)}")
        pts = entry.get("polygon")
        if not isinstance(pts, list) or len(pts) < 3:
            raise ObstacleConfigError(f"{where}.polygon: expected a list of at least 3 [x, y] "
                                      "vertices in metres")
        vertices = []
        for i, p in enumerate(pts):
            if not isinstance(p, list) or len(p) != 2:
                raise ObstacleConfigError(f"{where}.polygon[{i}]: expected [x, y] in metres, "
                                          f"got {p!r}")
            vertices.append([_number(p[0], f"{where}.polygon[{i}][0]"),
                             _number(p[1], f"{where}.polygon[{i}][1]")])
        poly = np.array(vertices)
        _check_simple(poly, f"{where}.polygon")
        name = entry.get("name", "")
        if not isinstance(name, str):
            raise ObstacleConfigError(f"{where}.name: {name!r} is not a string")
        items.append(Obstacle(polygon=poly, name=name))
    radius = _number(data.get("link_radius", 0.0), f"{source}: link_radius")
    if radius < 0:
        raise ObstacleConfigError(f"{source}: link_radius: {radius}; must be >= 0 (m)")
    return Obstacles(items=tuple(items), link_radius=radius, source=source)


def load_obstacles(path: str | Path) -> Obstacles:
    """Read an obstacle file in the schema of the module docstring."""
    p = Path(path)
    data = read_yaml(p, ObstacleConfigError, "obstacle file")
    return obstacles_from_dict(data, source=str(p))


# ------------------------------------------------------------------ geometry
def _point_segment_distance(px: Array, py: Array, ax: Array, ay: Array,
                            bx: Array, by: Array) -> Array:
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(den > 0, ((px - ax) * dx + (py - ay) * dy) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy))


def segment_distance(p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike) -> Array:
    """Distance between segments p0p1 and q0q1 (broadcast over leading axes; last axis x, y)."""
    p0, p1, q0, q1 = (np.asarray(v, dtype=float) for v in (p0, p1, q0, q1))
    ux, uy = p1[..., 0] - p0[..., 0], p1[..., 1] - p0[..., 1]
    vx, vy = q1[..., 0] - q0[..., 0], q1[..., 1] - q0[..., 1]
    o1 = _cross(ux, uy, q0[..., 0] - p0[..., 0], q0[..., 1] - p0[..., 1])
    o2 = _cross(ux, uy, q1[..., 0] - p0[..., 0], q1[..., 1] - p0[..., 1])
    o3 = _cross(vx, vy, p0[..., 0] - q0[..., 0], p0[..., 1] - q0[..., 1])
    o4 = _cross(vx, vy, p1[..., 0] - q0[..., 0], p1[..., 1] - q0[..., 1])
    crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
    d = np.minimum.reduce([
        _point_segment_distance(p0[..., 0], p0[..., 1], q0[..., 0], q0[..., 1], q1[..., 0], q1[..., 1]),
        _point_segment_distance(p1[..., 0], p1[..., 1], q0[..., 0], q0[..., 1], q1[..., 0], q1[..., 1]),
        _point_segment_distance(q0[..., 0], q0[..., 1], p0[..., 0], p0[..., 1], p1[..., 0], p1[..., 1]),
        _point_segment_distance(q1[..., 0], q1[..., 1], p0[..., 0], p0[..., 1], p1[..., 0], p1[..., 1]),
    ])
    return np.where(crossing, 0.0, d)


def _inside(points: Array, polygon: Array) -> Array:
    """Crossing-number test: (N,) True where a point is strictly inside the polygon."""
    x, y = points[:, 0:1], points[:, 1:2]
    ax, ay = polygon[None, :, 0], polygon[None, :, 1]
    bx, by = np.roll(polygon[:, 0], -1)[None, :], np.roll(polygon[:, 1], -1)[None, :]
    straddle = (ay > y) != (by > y)
    with np.errstate(invalid="ignore", divide="ignore"):
        xs = ax + (y - ay) * (bx - ax) / (by - ay)
    return np.sum(straddle & (x < xs), axis=1) % 2 == 1


def segments_hit(a: Array, b: Array, obstacles: Obstacles) -> Array:
    """(N, n_obstacles) True where segment a[i]b[i] (as a capsule of the link radius) collides.

    Each polygon's bounding circle screens the segments first; only those that come
    near it are tested edge by edge (and for lying inside)."""
    n_ob = len(obstacles)
    out = np.zeros((len(a), n_ob), dtype=bool)
    if n_ob == 0 or len(a) == 0:
        return out
    r = obstacles.link_radius
    for k, ob in enumerate(obstacles.items):
        centre, radius = _bounding_circle(ob)
        near = _point_segment_distance(centre[0], centre[1], a[:, 0], a[:, 1],
                                       b[:, 0], b[:, 1]) <= radius + r + 1e-12
        idx = np.flatnonzero(near)
        if len(idx) == 0:
            continue
        es = ob.polygon
        ee = np.roll(ob.polygon, -1, axis=0)
        d = segment_distance(a[idx, None, :], b[idx, None, :], es[None], ee[None])
        out[idx, k] = np.any(d <= r, axis=1) | _inside(a[idx], ob.polygon)
    return out


def _bounding_circle(ob: Obstacle) -> tuple[Array, float]:
    centre = ob.polygon.mean(axis=0)
    return centre, float(np.max(np.hypot(*(ob.polygon - centre).T)))


def link_points(arm: Arm, Q: Array) -> Array:
    """(N, n + 1, 2) joint positions (base first) and tip for a batch of configurations."""
    phi = np.cumsum(Q, axis=1)
    steps = arm.lengths[None, :, None] * np.stack([np.cos(phi), np.sin(phi)], axis=2)
    return np.concatenate([np.zeros((len(Q), 1, 2)), np.cumsum(steps, axis=1)], axis=1)


def configurations_collide(arm: Arm, obstacles: Obstacles, Q: ArrayLike,
                           chunk: int = 65536) -> Array:
    """(N,) True where the configuration (row of Q, rad) has a link touching an obstacle."""
    Qa = np.atleast_2d(np.asarray(Q, dtype=float))
    out = np.zeros(len(Qa), dtype=bool)
    if len(obstacles) == 0:
        return out
    for s in range(0, len(Qa), chunk):
        pts = link_points(arm, Qa[s : s + chunk])
        hit = np.zeros(len(pts), dtype=bool)
        for k in range(arm.n):
            hit |= np.any(segments_hit(pts[:, k], pts[:, k + 1], obstacles), axis=1)
        out[s : s + chunk] = hit
    return out


def link_clearance(arm: Arm, obstacles: Obstacles, Q: ArrayLike, chunk: int = 4096) -> Array:
    """(N,) m: for each configuration (row of Q, rad) the smallest distance between a link's
    capsule (half-width ``obstacles.link_radius``) and an obstacle: the distance between the
    link segment and the polygon (0 when it crosses an edge or lies inside) minus the radius.
    It is <= 0 exactly where :func:`configurations_collide` reports a collision; inf without
    obstacles."""
    Qa = np.atleast_2d(np.asarray(Q, dtype=float))
    out = np.full(len(Qa), np.inf)
    if len(obstacles) == 0 or len(Qa) == 0:
        return out
    es, ee, _ = obstacles.edges
    r = obstacles.link_radius
    for s in range(0, len(Qa), chunk):
        pts = link_points(arm, Qa[s : s + chunk])                   # (B, n + 1, 2)
        a, b = pts[:, :-1, None, :], pts[:, 1:, None, :]             # (B, n, 1, 2)
        d = np.min(segment_distance(a, b, es[None, None], ee[None, None]), axis=(1, 2))
        flat = pts.reshape(-1, 2)
        for ob in obstacles.items:          # a link inside a polygon crosses no edge
            inside = _inside(flat, ob.polygon).reshape(pts.shape[:2])
            d = np.where(np.any(inside, axis=1), 0.0, d)
        out[s : s + chunk] = d - r
    return out


@dataclass(frozen=True)
class Contact:
    """A link (0-based) touching an obstacle (0-based index into ``Obstacles.items``)."""

    link: int
    obstacle: int


def collisions_at(arm: Arm, obstacles: Obstacles, q: ArrayLike) -> list[Contact]:
    """Every (link, obstacle) pair in contact at one configuration (rad)."""
    pts = link_points(arm, np.asarray(q, dtype=float)[None, :])[0]
    hits = segments_hit(pts[:-1], pts[1:], obstacles)
    return [Contact(int(k), int(o)) for k, o in zip(*np.nonzero(hits), strict=True)]


def describe_contacts(obstacles: Obstacles, contacts: list[Contact]) -> str:
    return "; ".join(f"link {c.link + 1} touches {obstacles.items[c.obstacle].label(c.obstacle)}"
                     for c in contacts)


# ------------------------------------------------------------------ C-space bitmap
@dataclass(frozen=True, eq=False)
class CSpaceMap:
    """The CCS obstacle bitmap (Figure 5.4): cells centred on ``axes`` (rad) at ``resolution``.

    ``collision`` marks cells whose centre configuration has a link touching an obstacle,
    ``outside_limits`` cells whose centre is outside the joint limits; ``occupied`` is either.
    """

    axes: tuple[Array, ...]
    resolution: float
    limits: Array          # (n, 2) rad
    collision: NDArray[np.bool_]
    outside_limits: NDArray[np.bool_]
    occupied: NDArray[np.bool_] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "occupied", self.collision | self.outside_limits)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.collision.shape

    @property
    def lower(self) -> Array:
        return np.array([a[0] for a in self.axes])

    def cell_of(self, Q: ArrayLike) -> NDArray[np.intp]:
        """(N, n) integer cell indices of configurations (clipped to the map)."""
        Qa = np.atleast_2d(np.asarray(Q, dtype=float))
        idx = np.rint((Qa - self.lower) / self.resolution).astype(np.intp)
        return np.clip(idx, 0, np.array(self.shape) - 1)

    def centre(self, idx: ArrayLike) -> Array:
        return self.lower + np.asarray(idx, dtype=float) * self.resolution


def grid_axes(span: Array, resolution: float) -> tuple[Array, ...]:
    """Cell centres lo, lo + h, ... <= hi for each joint's span (rad)."""
    axes = []
    for lo, hi in span:
        g = int(math.floor((hi - lo) / resolution + 1e-9)) + 1
        axes.append(lo + resolution * np.arange(g))
    return tuple(axes)


def cspace_obstacles(arm: Arm, obstacles: Obstacles, resolution: float, *,
                     span: ArrayLike | None = None,
                     progress: Callable[[float], None] | None = None,
                     chunk: int = 65536) -> CSpaceMap:
    """The C-space obstacle bitmap at ``resolution`` (rad) over ``span`` ((n, 2) rad; default the
    arm's joint limits, free joints [-pi, pi]); joint limits are marked as occupied cells.

    Link k depends on q_1..q_k only, so its collisions are computed on that sub-grid and
    broadcast: the cost is dominated by the last link, g^n configurations.
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution: {resolution} rad; must be > 0")
    limits = arm.joint_limits()
    sp = limits if span is None else np.asarray(span, dtype=float)
    if sp.shape != (arm.n, 2):
        raise ValueError(f"span: expected ({arm.n}, 2) [lower, upper] rad, got {sp.shape}")
    axes = grid_axes(sp, resolution)
    shape = tuple(len(a) for a in axes)
    total = float(sum(np.prod(shape[: k + 1]) for k in range(arm.n)))
    done = 0.0
    collision = np.zeros(shape, dtype=bool)
    lengths = arm.lengths
    last_report = 0.0
    for k in range(arm.n):
        sub_shape = shape[: k + 1]
        count = int(np.prod(sub_shape))
        hit = np.zeros(count, dtype=bool)
        if len(obstacles):
            for s in range(0, count, chunk):
                flat = np.arange(s, min(count, s + chunk))
                sub = np.unravel_index(flat, sub_shape)
                q = np.stack([axes[j][sub[j]] for j in range(k + 1)], axis=1)
                phi = np.cumsum(q, axis=1)
                ex, ey = np.cos(phi), np.sin(phi)
                a = np.stack([ex[:, :k] @ lengths[:k], ey[:, :k] @ lengths[:k]], axis=1)
                b = a + lengths[k] * np.stack([ex[:, k], ey[:, k]], axis=1)
                hit[s : s + len(flat)] = np.any(segments_hit(a, b, obstacles), axis=1)
                done += len(flat)
                if progress is not None and time.monotonic() - last_report > 0.1:
                    progress(done / total)
                    last_report = time.monotonic()
        collision |= hit.reshape(sub_shape + (1,) * (arm.n - k - 1))
    mesh = np.meshgrid(*axes, indexing="ij", sparse=True)
    outside = np.zeros(shape, dtype=bool)
    for j in range(arm.n):
        outside |= (mesh[j] < limits[j, 0] - 1e-12) | (mesh[j] > limits[j, 1] + 1e-12)
    if progress is not None:
        progress(1.0)
    return CSpaceMap(axes=axes, resolution=resolution, limits=limits,
                     collision=collision, outside_limits=outside)
