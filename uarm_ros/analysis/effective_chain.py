"""An arm with locked passive joints as a chain of effective segments, and its workspace.

With its passive joints locked, an arm moves like a shorter arm whose "effective segments"
run from one active joint to the next (the last one to the tip); the first active joint
sits at a point fixed by the locked joints before it. For one passive joint of a 3-link
arm this gives Table 2.1 and (2.8) (with l2, not the printed l3: docs/errata.md#eq-2-8). This
module holds the geometry of such a chain: the area of its reachable workspace (2.7),
whether a point lies in it, and the signed distance of a point to its boundary (2.9).

Chain convention (world frame, SI units, radians)::

    tip = base + sum_m r_m exp(i U_m),   U_m = u_0 + ... + u_m,
    u_m in [lower_m, lower_m + width_m]

``u_0`` is measured from the world x axis, ``u_m`` (m > 0) from segment m-1. A joint
whose ``width >= 2 pi`` is free.

How each case is computed (:class:`Workspace`):

- every joint free: an annulus around ``base`` with ``R_o = sum r`` and
  ``R_i = max(0, 2 max r - sum r)``, area ``pi (R_o^2 - R_i^2)`` (2.7), closed form. When
  ``R_i <= 1e-12 R_o`` the workspace is a disk: its only boundary is the outer circle and
  its centre is an interior point (the folded arm reaches the centre and all around it),
  which is what Example 2.2's ``q1* = pi/4`` needs.
- two segments with limits: exact geometry. The area is the integral over the elbow angle
  gamma of ``r0 r1 sin(gamma)`` times the angle covered at that radius (composite
  Gauss-Legendre, split where a branch enters or leaves the joint range; error ~1e-9
  relative). The boundary is made of circular arcs (joint limits and the stretched and
  folded configurations); a point's distance to it is the distance to the nearest arc point
  or arc corner that is a boundary point (tested on a ring of radius 1e-7 reach).
- three or more segments with limits: a polar raster of ``raster = (rows, columns)`` cells
  over ``[0, reach] x [-pi, pi)`` (default 400 x 1440: 0.25 % of the reach by 0.25 deg). At
  each cell centre, exact membership of the chain without its first segment; then the
  cells are swept (dilated) over the first joint's range. Area from the cell count (error
  of the order of one cell row along the boundary, ~0.5 %); distances to the midpoints
  between inside and outside cells (error of the order of one cell).
- one segment: an arc or a circle, zero area; a point is reached only on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

TWO_PI = 2.0 * np.pi
DEFAULT_RASTER: tuple[int, int] = (400, 1440)
_FREE = TWO_PI - 1e-12        # a range at least this wide is a free joint
_REL_ZERO = 1e-12             # lengths and radii below this fraction of the reach are zero
_RING = 16                    # directions of the boundary test around a candidate point
_RING_EPS = 1e-7              # radius of that ring, as a fraction of the reach
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_GL_PIECES = 48               # sub-intervals per smooth piece of the area integrand


def _in_range(u: ArrayLike, lower: float, width: float) -> BoolArray:
    """u (mod 2 pi) in the closed interval [lower, lower + width]."""
    ua = np.asarray(u, dtype=float)
    if width >= _FREE:
        return np.ones(ua.shape, dtype=bool)
    m = np.mod(ua - lower, TWO_PI)
    return (m <= width + 1e-12) | (m >= TWO_PI - 1e-12)


def _wrap(u: ArrayLike) -> Array:
    """Angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(u, dtype=float), TWO_PI)


# ------------------------------------------------------------------ segments
def effective_segments(lengths: ArrayLike, passive: Sequence[int],
                       q_lock: ArrayLike) -> tuple[Array, Array, Array]:
    """Effective segments for K locking vectors at once (Table 2.1 generalised).

    ``lengths`` (n,) link lengths, ``passive`` sorted 0-based passive joints, ``q_lock``
    (K, n_p) their angles. Returns ``base`` (K, 2), the position of the first active joint;
    ``r`` (K, n_a), the segment lengths (the l12, l23 of (2.8)); ``offset`` (K, n_a), the
    angle c_m with u_m = q_{a_m} + c_m (the segment's direction when every active joint
    is at 0, relative to the previous segment; for m = 0 to the x axis).
    """
    length = np.asarray(lengths, dtype=float)
    n = length.size
    ql = np.asarray(q_lock, dtype=float)
    active = [j for j in range(n) if j not in set(passive)]
    q = np.zeros((ql.shape[0], n))
    q[:, list(passive)] = ql
    z = length * np.exp(1j * np.cumsum(q, axis=1))           # link vectors, active joints at 0
    base_z = z[:, :active[0]].sum(axis=1)
    cuts = [*active, n]
    s = np.stack([z[:, cuts[m]:cuts[m + 1]].sum(axis=1) for m in range(len(active))], axis=1)
    theta = np.angle(s)
    offset = np.diff(theta, axis=1, prepend=0.0)
    return np.stack([base_z.real, base_z.imag], axis=1), np.abs(s), offset


def annulus_radii(r: ArrayLike) -> tuple[Array, Array]:
    """Inner and outer radii of a free chain's workspace (Table 2.1): on the last axis of r."""
    ra = np.asarray(r, dtype=float)
    outer = ra.sum(axis=-1)
    inner = np.maximum(0.0, 2.0 * ra.max(axis=-1) - outer)
    return inner, outer


def annulus_signed_distance(base: ArrayLike, inner: ArrayLike, outer: ArrayLike,
                            points: ArrayLike) -> Array:
    """(K, P) signed distances of P points to K annuli: + inside, - outside (2.9).

    A disk (inner radius <= 1e-12 outer) has only its outer circle as boundary.
    """
    b = np.asarray(base, dtype=float).reshape(-1, 2)
    ri = np.asarray(inner, dtype=float).reshape(-1, 1)
    ro = np.asarray(outer, dtype=float).reshape(-1, 1)
    pts = np.asarray(points, dtype=float)
    rho = np.hypot(pts[None, :, 0] - b[:, None, 0], pts[None, :, 1] - b[:, None, 1])
    disk = ri <= _REL_ZERO * ro
    return np.where(disk, ro - rho, np.minimum(ro - rho, rho - ri))


# --------------------------------------------------------------------- chain
@dataclass(frozen=True, eq=False)
class EffectiveChain:
    """A planar chain of effective segments (module docstring for the convention)."""

    base: Array      # (2,) m
    lengths: Array   # (n_s,) m
    lower: Array     # (n_s,) rad
    width: Array     # (n_s,) rad; >= 2 pi: free

    @classmethod
    def of_arm(cls, lengths: ArrayLike, limits: ArrayLike, passive: Sequence[int],
               q_lock: ArrayLike) -> EffectiveChain:
        """The chain of an arm (link ``lengths``, (n, 2) joint ``limits``) with the sorted
        0-based ``passive`` joints locked at ``q_lock``. Zero-length segments (a locked
        pair folded back on itself) are merged into the next one."""
        length = np.asarray(lengths, dtype=float)
        lim = np.asarray(limits, dtype=float)
        active = [j for j in range(length.size) if j not in set(passive)]
        base, r, offset = effective_segments(length, passive, np.reshape(q_lock, (1, -1)))
        lower = lim[active, 0] + offset[0]
        width = lim[active, 1] - lim[active, 0]
        keep_r, keep_lo, keep_w = [], [], []
        carry_lo, carry_w = 0.0, 0.0
        zero = _REL_ZERO * length.sum()
        for m in range(len(active)):
            if r[0, m] <= zero:          # its joint only turns the segments after it
                carry_lo += lower[m]
                carry_w += width[m]
                continue
            keep_r.append(r[0, m])
            keep_lo.append(lower[m] + carry_lo)
            keep_w.append(width[m] + carry_w)
            carry_lo, carry_w = 0.0, 0.0
        return cls(base=base[0], lengths=np.array(keep_r), lower=np.array(keep_lo),
                   width=np.minimum(np.array(keep_w), TWO_PI))

    @property
    def n(self) -> int:
        return int(self.lengths.size)

    @property
    def reach(self) -> float:
        return float(self.lengths.sum())

    @property
    def is_free(self) -> bool:
        return bool(np.all(self.width >= _FREE))

    def tail(self) -> EffectiveChain:
        """The chain without its first segment, in the frame of the first joint at u_0 = 0."""
        return EffectiveChain(base=np.array([self.lengths[0], 0.0]), lengths=self.lengths[1:],
                              lower=self.lower[1:], width=self.width[1:])


# ----------------------------------------------------------------- workspace
@dataclass(frozen=True)
class _Arc:
    centre: Array   # (2,)
    radius: float
    start: float
    span: float     # >= 2 pi: full circle

    def contains_angle(self, theta: ArrayLike) -> BoolArray:
        return _in_range(theta, self.start, self.span)

    def endpoints(self) -> list[Array]:
        ends = [self.start] if self.span >= _FREE else [self.start, self.start + self.span]
        return [self.centre + self.radius * np.array([np.cos(a), np.sin(a)]) for a in ends]


def _circle_intersections(a: _Arc, b: _Arc, tol: float) -> list[Array]:
    d_vec = b.centre - a.centre
    d = float(np.hypot(*d_vec))
    if d <= tol or d > a.radius + b.radius + tol or d < abs(a.radius - b.radius) - tol:
        return []
    x = (a.radius ** 2 - b.radius ** 2 + d ** 2) / (2 * d)
    h = np.sqrt(max(a.radius ** 2 - x ** 2, 0.0))
    e = d_vec / d
    perp = np.array([-e[1], e[0]])
    out = []
    for p in (a.centre + x * e + h * perp, a.centre + x * e - h * perp):
        ta = np.arctan2(*(p - a.centre)[::-1])
        tb = np.arctan2(*(p - b.centre)[::-1])
        if a.contains_angle(ta) and b.contains_angle(tb):
            out.append(p)
    return out


class Workspace:
    """The reachable workspace of an :class:`EffectiveChain` (methods in the module docstring)."""

    def __init__(self, chain: EffectiveChain, raster: tuple[int, int] = DEFAULT_RASTER) -> None:
        rows, cols = raster
        if rows < 4 or cols < 8:
            raise ValueError(f"raster: {raster}; need at least (4, 8) cells")
        self.chain = chain
        self.raster = (int(rows), int(cols))
        if chain.n == 0:
            self.kind = "point"
        elif chain.is_free:
            self.kind = "annulus"
        elif chain.n == 1:
            self.kind = "arc"
        elif chain.n == 2:
            self.kind = "two-segment"
        else:
            self.kind = "raster"

    @property
    def method(self) -> str:
        return {
            "point": "a single point (zero area)",
            "annulus": "closed-form annulus (2.7)",
            "arc": "an arc of a circle (zero area)",
            "two-segment": "exact two-segment geometry with joint limits (quadrature, arcs)",
            "raster": f"polar raster of {self.raster[0]} x {self.raster[1]} cells",
        }[self.kind]

    # ---------------------------------------------------------------- area
    def area(self) -> float:
        """Area of the workspace, m^2 (the V_Ip of (2.7))."""
        c = self.chain
        if self.kind in ("point", "arc"):
            return 0.0
        if self.kind == "annulus":
            inner, outer = annulus_radii(c.lengths)
            return float(np.pi * (outer ** 2 - inner ** 2))
        if self.kind == "two-segment":
            return self._two_segment_area()
        rows, cols = self.raster
        rho, inside = self._polar
        d_rho = c.reach / rows
        return float(np.sum(rho * inside.sum(axis=1)) * d_rho * TWO_PI / cols)

    def _coverage(self, gamma: Array) -> Array:
        """Angle covered at the radius of elbow angle gamma in [0, pi] (two segments)."""
        (r0, r1), l1, (w0, w1) = self.chain.lengths, self.chain.lower[1], self.chain.width
        w0 = min(w0, TWO_PI)
        plus = _in_range(gamma, l1, w1)
        minus = _in_range(-gamma, l1, w1)
        delta = np.mod(2.0 * np.arctan2(r1 * np.sin(gamma), r0 + r1 * np.cos(gamma)), TWO_PI)
        both = 2 * w0 - np.maximum(0.0, w0 - delta) - np.maximum(0.0, w0 - (TWO_PI - delta))
        both = np.minimum(both, TWO_PI)
        return np.where(plus & minus, both, np.where(plus | minus, w0, 0.0))

    def _two_segment_area(self) -> float:
        (r0, r1), (l1, w1) = self.chain.lengths, (self.chain.lower[1], self.chain.width[1])
        breaks = [0.0, np.pi]
        if w1 < _FREE:
            breaks += [float(abs(_wrap(l1))), float(abs(_wrap(l1 + w1)))]
        edges = np.unique(np.clip(breaks, 0.0, np.pi))
        total = 0.0
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            if hi - lo <= 1e-15:
                continue
            sub = np.linspace(lo, hi, _GL_PIECES + 1)
            half = 0.5 * np.diff(sub)
            mid = 0.5 * (sub[:-1] + sub[1:])
            g = (mid[:, None] + half[:, None] * _GL_NODES[None, :]).ravel()
            wts = (half[:, None] * _GL_WEIGHTS[None, :]).ravel()
            total += float(np.sum(wts * r0 * r1 * np.sin(g) * self._coverage(g)))
        return total

    # ---------------------------------------------------------- membership
    def contains(self, points: ArrayLike) -> BoolArray:
        """Whether each point (M, 2) lies in the (closed) workspace."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        c = self.chain
        tol = _REL_ZERO * max(c.reach, 1.0)
        if self.kind in ("point", "arc", "annulus"):
            return self.signed_distance(pts) >= -tol
        x = pts - c.base
        if self.kind == "two-segment":
            return self._two_segment_contains(x)
        rows, cols = self.raster
        rho = np.hypot(x[:, 0], x[:, 1])
        i = np.floor(rho / (c.reach / rows)).astype(int)
        j = np.floor((np.arctan2(x[:, 1], x[:, 0]) + np.pi) / (TWO_PI / cols)).astype(int) % cols
        ok = i < rows
        out = np.zeros(pts.shape[0], dtype=bool)
        out[ok] = self._polar[1][i[ok], j[ok]]
        return out

    def _two_segment_contains(self, x: Array) -> BoolArray:
        """Exact test in the chain's frame (x relative to base): the two elbow branches."""
        (r0, r1), (l0, l1), (w0, w1) = self.chain.lengths, self.chain.lower, self.chain.width
        rho2 = np.einsum("ij,ij->i", x, x)
        cos_g = (rho2 - r0 ** 2 - r1 ** 2) / (2 * r0 * r1)
        reach = abs(cos_g) <= 1.0 + 1e-12
        gamma = np.arccos(np.clip(cos_g, -1.0, 1.0))
        alpha = np.arctan2(x[:, 1], x[:, 0])
        at_base = np.sqrt(rho2) <= _REL_ZERO * (r0 + r1)   # every u_0 puts the tip there
        out = np.zeros(x.shape[0], dtype=bool)
        for sign in (1.0, -1.0):
            u1 = sign * gamma
            beta = np.arctan2(r1 * np.sin(u1), r0 + r1 * np.cos(u1))
            ok = _in_range(u1, l1, w1) & (_in_range(alpha - beta, l0, w0) | at_base)
            out |= ok
        return out & reach

    @cached_property
    def _polar(self) -> tuple[Array, BoolArray]:
        """(row radii, rows x cols inside flags) of a raster chain, in its base frame."""
        c = self.chain
        rows, cols = self.raster
        d_rho, d_alpha = c.reach / rows, TWO_PI / cols
        rho = np.asarray((np.arange(rows) + 0.5) * d_rho, dtype=np.float64)
        alpha = -np.pi + (np.arange(cols) + 0.5) * d_alpha
        pts = np.stack([np.outer(rho, np.cos(alpha)), np.outer(rho, np.sin(alpha))], axis=-1)
        tail = Workspace(c.tail(), self.raster)
        v = tail.contains(pts.reshape(-1, 2)).reshape(rows, cols)
        # sweep over u_0 in [lower, lower + width]: W(alpha) = any V(alpha - u_0)
        if c.width[0] >= _FREE:
            return rho, np.repeat(v.any(axis=1, keepdims=True), cols, axis=1)
        k_lo = int(np.floor(c.lower[0] / d_alpha))
        k_hi = int(np.ceil((c.lower[0] + c.width[0]) / d_alpha))
        span = k_hi - k_lo + 1
        if span >= cols:
            return rho, np.repeat(v.any(axis=1, keepdims=True), cols, axis=1)
        shifted = np.roll(v, k_lo, axis=1).astype(np.int32)
        ext = np.concatenate([shifted[:, cols - (span - 1):], shifted], axis=1)
        csum = np.concatenate([np.zeros((rows, 1), np.int32), np.cumsum(ext, axis=1)], axis=1)
        window = csum[:, span:span + cols] - csum[:, :cols]
        return rho, np.asarray(window > 0, dtype=bool)

    # ------------------------------------------------------------ distance
    def signed_distance(self, points: ArrayLike) -> Array:
        """Distance of each point (M, 2) to the nearest workspace boundary point, m:
        positive inside, negative outside (the ||X_i - B_i|| of (2.9), signed)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        c = self.chain
        if self.kind == "point":
            return -np.hypot(*(pts - c.base).T)
        if self.kind == "annulus":
            inner, outer = annulus_radii(c.lengths)
            return annulus_signed_distance(c.base, inner, outer, pts)[0]
        if self.kind == "arc":
            arc = _Arc(c.base, float(c.lengths[0]), float(c.lower[0]), float(c.width[0]))
            return -self._distance_to_arc(arc, pts)
        if self.kind == "two-segment":
            dist = self._two_segment_boundary_distance(pts)
        else:
            b = self._raster_boundary
            dist = np.sqrt(((pts[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min(axis=1)
        return np.where(self.contains(pts), dist, -dist)

    @staticmethod
    def _distance_to_arc(arc: _Arc, pts: Array) -> Array:
        v = pts - arc.centre
        d = np.hypot(v[:, 0], v[:, 1])
        foot = np.where(arc.contains_angle(np.arctan2(v[:, 1], v[:, 0])),
                        np.abs(d - arc.radius), np.inf)
        ends = np.stack([np.hypot(*(pts - e).T) for e in arc.endpoints()], axis=1)
        return np.minimum(foot, ends.min(axis=1))

    def _on_boundary(self, pts: Array) -> BoolArray:
        """Whether points lie on the boundary: a small ring around each has points in and out."""
        if pts.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        eps = _RING_EPS * self.chain.reach
        ang = (np.arange(_RING) + 0.5) * TWO_PI / _RING
        ring = pts[:, None, :] + eps * np.stack([np.cos(ang), np.sin(ang)], axis=1)[None]
        inside = self.contains(ring.reshape(-1, 2)).reshape(-1, _RING)
        return np.asarray(inside.any(axis=1) & ~inside.all(axis=1), dtype=bool)

    @cached_property
    def _arcs(self) -> tuple[list[_Arc], Array]:
        """The circular arcs that can carry the boundary, and the boundary corners among
        their end points and crossings (two-segment chain, world frame)."""
        c = self.chain
        (r0, r1), (l0, l1), (w0, w1) = c.lengths, c.lower, c.width
        b = c.base
        arcs: list[_Arc] = []
        points: list[Array] = []
        tiny = _REL_ZERO * c.reach
        if w1 < _FREE:          # elbow at a limit, first joint sweeping
            for u1 in (l1, l1 + w1):
                z = r0 + r1 * np.exp(1j * u1)
                if abs(z) > tiny:
                    arcs.append(_Arc(b, float(abs(z)), float(l0 + np.angle(z)), float(w0)))
                else:
                    points.append(b.copy())
        if w0 < _FREE:          # first joint at a limit, elbow sweeping
            for u0 in (l0, l0 + w0):
                arcs.append(_Arc(b + r0 * np.array([np.cos(u0), np.sin(u0)]), float(r1),
                                 float(u0 + l1), float(w1)))
        if _in_range(0.0, l1, w1):      # stretched: the outer circle
            arcs.append(_Arc(b, float(r0 + r1), float(l0), float(w0)))
        if _in_range(np.pi, l1, w1):    # folded: the inner circle
            if abs(r0 - r1) > tiny:
                arcs.append(_Arc(b, float(abs(r0 - r1)), float(l0 + (0.0 if r0 > r1 else np.pi)),
                                 float(w0)))
            else:
                points.append(b.copy())
        for arc in arcs:
            points.extend(arc.endpoints())
        for i, a in enumerate(arcs):
            for other in arcs[i + 1:]:
                points.extend(_circle_intersections(a, other, tiny))
        corners = np.array(points, dtype=float).reshape(-1, 2)
        return arcs, corners[self._on_boundary(corners)]

    def _two_segment_boundary_distance(self, pts: Array) -> Array:
        arcs, corners = self._arcs
        feet = []
        for arc in arcs:
            v = pts - arc.centre
            d = np.hypot(v[:, 0], v[:, 1])
            ok = (d > _REL_ZERO * self.chain.reach) & arc.contains_angle(np.arctan2(v[:, 1], v[:, 0]))
            foot = arc.centre + arc.radius * v / np.where(d > 0, d, 1.0)[:, None]
            feet.append(np.where(ok[:, None], foot, np.nan))
        foot_pts = np.stack(feet, axis=1) if feet else np.zeros((pts.shape[0], 0, 2))  # (M, A, 2)
        flat = foot_pts.reshape(-1, 2)
        valid = ~np.isnan(flat[:, 0])
        on = np.zeros(flat.shape[0], dtype=bool)
        on[valid] = self._on_boundary(flat[valid])
        d_feet = np.where(on.reshape(pts.shape[0], -1),
                          np.hypot(*(foot_pts - pts[:, None, :]).transpose(2, 0, 1)), np.inf)
        best = d_feet.min(axis=1) if d_feet.shape[1] else np.full(pts.shape[0], np.inf)
        if corners.shape[0]:
            d_corner = np.hypot(pts[:, None, 0] - corners[None, :, 0],
                                pts[:, None, 1] - corners[None, :, 1]).min(axis=1)
            best = np.minimum(best, d_corner)
        return best

    @cached_property
    def _raster_boundary(self) -> Array:
        """Midpoints between inside and outside raster cells (and the outer rim), world frame."""
        c = self.chain
        rows, cols = self.raster
        rho, inside = self._polar
        d_rho, d_alpha = c.reach / rows, TWO_PI / cols
        alpha = -np.pi + (np.arange(cols) + 0.5) * d_alpha
        polar = []
        ia, ja = np.nonzero(inside != np.roll(inside, -1, axis=1))       # angular neighbours
        polar.append(np.stack([rho[ia], alpha[ja] + 0.5 * d_alpha], axis=1))
        ir, jr = np.nonzero(inside[:-1] != inside[1:])                   # radial neighbours
        polar.append(np.stack([(ir + 1) * d_rho, alpha[jr]], axis=1))
        jo = np.nonzero(inside[-1])[0]                                   # the outer rim
        polar.append(np.stack([np.full(jo.size, c.reach), alpha[jo]], axis=1))
        if np.any(inside[0] != np.roll(inside[0], cols // 2)):           # across the centre
            polar.append(np.zeros((1, 2)))
        p = np.concatenate(polar, axis=0)
        if p.shape[0] == 0:
            raise ValueError("the raster workspace has no boundary cells; raise the raster size")
        return c.base + np.stack([p[:, 0] * np.cos(p[:, 1]), p[:, 0] * np.sin(p[:, 1])], axis=1)
