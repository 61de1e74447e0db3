"""Collision-free sequences of A, P and AP motions in the constrained configuration space (5.3).

The cost of section 5.3: fewest switches between surfaces, then the shortest path
(joint-space length, rad). Every segment is one motion from rest to rest along
its surface (an A surface q_p = const, or a P/AP surface of (5.4)); consecutive
segments meet at via points where the surfaces cross.

Search. The configuration space inside the joint limits is cut into cells of
``resolution`` (the bitmap of Figure 5.4). The surfaces a plan can switch between are
spaced apart separately (section 5.4 used 5 deg for A and 20 deg for P): a P/AP motion can
stop (and an A motion start) where its passive leading joint reaches a multiple of
``resolution_a`` (the A surfaces q_p = const), an A motion where its active leading joint
reaches a multiple of ``resolution_p`` (the P/AP surfaces crossing that A surface); both
are whole multiples of the cell, and default to it. A state is (cell, motion, direction),
for the C(n, n_a) motions (every choice of n_a controlled joints) and the
3^n_a - 1 directions of q_c (each controlled joint -, 0 or +; for one actuator
just - and +): g^n 2^n_a C(n, n_a) states for n_a = 1, as the text counts.
The search runs in layers: layer k holds every state first reached with k
segments. Inside a layer, rays follow their surface from their via point with
exact configurations: each step brings the leading controlled joint to its next
grid value (a "section" of the surface, at its surface spacing), in vectorised midpoint sub-steps of
(5.4) that move no joint by more than a cell; every sub-step point is checked
against the occupied cells and the joint limits. Cells only serve the
visited-set test at the sections ("this surface through this cell was already
reached with fewer segments, or in this layer by a shorter path"): two rays are
merged only when, at the same controlled-joint value, the rest of their
configuration falls in the same cell, so a merge replaces a surface by one less
than a cell away at that section (for 2 links, whose P surfaces are translates of
one another in q1, they stay within a cell all along). A ray stops at an occupied
cell, a joint limit, a singular M_ur, or a state reached before. A layer's states
seed the next layer's rays (a switch of surface). The first layer whose rays
enter the goal's cell gives the fewest switches (at the resolution); among its
arrivals the shortest is refined: the controlled displacements of the last
ceil(n / n_a) (or more) segments are corrected by Gauss-Newton so that the path
ends exactly at the goal (for 3 joints and one actuator three segments are the
fewest that can reach a point of the 3-D space exactly). The refined plan is
integrated again by :func:`~uarm_ros.planning.surfaces.surface_path` and its
samples (0.25 deg apart) are checked against the obstacles with exact geometry;
cells where a sample collides although their centre is free are blocked and
the search repeats (at most ``MAX_REPAIRS`` times).
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from uarm_ros.model import Arm, JointRoles, Motion, Strategy
from uarm_ros.planning.errors import NoPathError, SingularGainError
from uarm_ros.planning.obstacles import (
    CSpaceMap,
    Obstacles,
    collisions_at,
    configurations_collide,
    cspace_obstacles,
    describe_contacts,
)
from uarm_ros.planning.surfaces import (
    DEFAULT_STEP,
    GainStepper,
    require_gravity_free,
    surface_path,
)
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]

MAX_REPAIRS = 12
MAX_CANDIDATES = 64      # goal arrivals refined per layer, shortest first
GOAL_TOL = 1e-9          # rad: Gauss-Newton stops when the end is this close to the goal
_FD_EPS = 1e-7           # rad: finite-difference step of the Gauss-Newton Jacobian


# ------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class Segment:
    """One motion from rest to rest: its surface samples ``path`` (N, n) run from ``from_q`` to
    ``to_q`` (rad)."""

    motion: Motion
    from_q: Array
    to_q: Array
    path: Array

    @property
    def strategy(self) -> Strategy:
        return self.motion.strategy

    @property
    def controlled(self) -> tuple[int, ...]:
        """Controlled joints, 0-based."""
        return self.motion.controlled

    @property
    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))


@dataclass(frozen=True)
class PlanStats:
    """How the search went: wall time, layers run, states reached, repairs, map size."""

    seconds: float
    layers: int
    states_reached: int
    repairs: int
    cells: int


@dataclass(frozen=True, eq=False)
class Plan:
    """A collision-free sequence of segments from ``start`` to ``goal`` (rad)."""

    arm: Arm
    roles: JointRoles
    obstacles: Obstacles
    start: Array
    goal: Array
    segments: tuple[Segment, ...]
    resolution: float
    cspace: CSpaceMap | None = None
    stats: PlanStats | None = None
    resolution_a: float | None = None
    resolution_p: float | None = None

    @property
    def surface_resolutions(self) -> tuple[float, float]:
        """(A, P) spacing of the surfaces the plan could switch on (rad; section 5.4): A
        surfaces q_p = const every ``resolution_a`` of the passive joints, P/AP surfaces
        every ``resolution_p`` of the active joints along an A surface. Both default to the
        map's ``resolution``."""
        return (self.resolution if self.resolution_a is None else self.resolution_a,
                self.resolution if self.resolution_p is None else self.resolution_p)

    @property
    def switches(self) -> int:
        """Switches between surfaces: one fewer than the segments (section 5.3's cost)."""
        return max(0, len(self.segments) - 1)

    @property
    def length(self) -> float:
        """Joint-space length of the whole path (rad)."""
        return float(sum(s.length for s in self.segments))

    @property
    def strategies(self) -> list[str]:
        return [s.strategy.value for s in self.segments]

    @property
    def via_points(self) -> Array:
        """(len(segments) + 1, n): the start, then the end of each segment."""
        return np.vstack([self.start] + [s.to_q for s in self.segments])

    @property
    def path(self) -> Array:
        """All surface samples, segment after segment (joints shared at the via points once)."""
        if not self.segments:
            return self.start[None, :].copy()
        return np.vstack([self.segments[0].path[:1]] + [s.path[1:] for s in self.segments])

    def to_json(self) -> dict[str, Any]:
        """The CLI's JSON: 1-based controlled joints, degrees, one entry per motion."""
        return {
            "path": [
                {"strategy": s.strategy.value,
                 "controlled": [j + 1 for j in s.controlled],
                 "to_deg": [round(float(v), 6) for v in rad_to_deg(s.to_q)]}
                for s in self.segments
            ],
            "switches": self.switches,
            "resolution_deg": {"map": round(math.degrees(self.resolution), 9),
                               "A": round(math.degrees(self.surface_resolutions[0]), 9),
                               "P": round(math.degrees(self.surface_resolutions[1]), 9)},
        }


# ------------------------------------------------------------------ helpers
def _deg(q: ArrayLike) -> str:
    values = np.round(rad_to_deg(np.asarray(q, dtype=float).tolist()), 3)
    return "[" + ", ".join(f"{v:g}" for v in values) + "] deg"


def _vector(q: ArrayLike, n: int, what: str) -> Array:
    v = np.asarray(q, dtype=float).reshape(-1)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{what}: expected {n} finite joint angles, got {np.asarray(q).tolist()}")
    return v


def _check_endpoint(arm: Arm, obstacles: Obstacles, q: Array, what: str) -> None:
    lim = arm.joint_limits()
    for j in range(arm.n):
        if not lim[j, 0] - 1e-12 <= q[j] <= lim[j, 1] + 1e-12:
            raise NoPathError(
                f"{what} {_deg(q)}: joint {j + 1} = {math.degrees(q[j]):g} deg is outside its "
                f"limits [{math.degrees(lim[j, 0]):g}, {math.degrees(lim[j, 1]):g}] deg"
            )
    contacts = collisions_at(arm, obstacles, q)
    if contacts:
        raise NoPathError(f"{what} {_deg(q)} is in collision: {describe_contacts(obstacles, contacts)}")


def all_motions(roles: JointRoles) -> list[Motion]:
    """The C(n, n_a) motions: every choice of n_a controlled joints (passive ones unlocked)."""
    return [roles.motion(c) for c in itertools.combinations(range(roles.n), roles.n_a)]


def _directions(n_a: int) -> Array:
    dirs = [d for d in itertools.product((-1.0, 0.0, 1.0), repeat=n_a) if any(d)]
    return np.array(dirs, dtype=float)


ProgressCallback = Callable[[float, str], None]
"""progress(fraction done in [0, 1], what is being done)."""


class _Progress:
    """A one-line progress bar on a stream (stderr), or calls of ``callback``, at most 10 a
    second."""

    def __init__(self, enabled: bool, stream: TextIO | None = None,
                 callback: ProgressCallback | None = None) -> None:
        self.enabled = enabled or callback is not None
        self.stream = stream if stream is not None else sys.stderr
        self.callback = callback
        self._last = 0.0
        self._shown = False

    def update(self, fraction: float, text: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        if self.callback is not None:
            self.callback(min(max(fraction, 0.0), 1.0), text)
            return
        width = 30
        filled = int(round(width * min(max(fraction, 0.0), 1.0)))
        self.stream.write(f"\rplanning [{'#' * filled}{'.' * (width - filled)}] "
                          f"{100 * fraction:5.1f}% {text:<40}")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self.enabled and self._shown and self.callback is None:
            self.stream.write(" done\n")
            self.stream.flush()


@dataclass
class _Layer:
    """The states first reached in one layer (one entry per state: its best arrival)."""

    state: NDArray[np.intp]
    q: Array
    length: Array
    md: NDArray[np.intp]
    seed: NDArray[np.intp]      # index into the previous layer's arrays
    # points of this layer's rays inside the goal's cell (sub-step points included)
    goal_q: Array = field(default_factory=lambda: np.zeros((0, 0)))
    goal_length: Array = field(default_factory=lambda: np.zeros(0))
    goal_md: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    goal_seed: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))


@dataclass
class _Chain:
    """A candidate: per segment the motion index, the via point it starts at and its end."""

    motions: list[int]
    starts: list[Array]
    ends: list[Array]
    length: float


class _Search:
    def __init__(self, arm: Arm, motions: list[Motion], cmap: CSpaceMap,
                 blocked: NDArray[np.bool_], start: Array, goal: Array,
                 progress: _Progress, sections: NDArray[np.intp]) -> None:
        self.arm = arm
        self.motions = motions
        self.steppers = [GainStepper(arm, m) for m in motions]
        self.cmap = cmap
        self.h = cmap.resolution
        self.section = sections          # per joint: cells between its grid values (section 5.4)
        self.max_sub = 8 * int(sections.max())
        n_a = len(motions[0].controlled)
        dirs = _directions(n_a)
        self.md_motion = np.repeat(np.arange(len(motions)), len(dirs))
        self.md_dir = np.tile(dirs, (len(motions), 1))
        self.n_md = len(self.md_motion)
        # the leading joint of each (motion, direction): its first moving controlled joint
        lead = [int(motions[m].controlled[int(np.flatnonzero(d)[0])])
                for m, d in zip(self.md_motion, self.md_dir, strict=True)]
        self.md_lead = np.array(lead, dtype=np.intp)
        self.md_sign = np.array([d[np.flatnonzero(d)[0]] for d in self.md_dir])
        # allowed[prev_md + 1, next_md]: a switch to another motion, or (n_a > 1) to another
        # direction of the same motion that is not a reversal; the start (-1) allows all
        allowed = np.ones((self.n_md + 1, self.n_md), dtype=bool)
        for a in range(self.n_md):
            for b in range(self.n_md):
                if self.md_motion[a] == self.md_motion[b]:
                    same = np.array_equal(self.md_dir[a], self.md_dir[b])
                    rev = np.array_equal(self.md_dir[a], -self.md_dir[b])
                    allowed[a + 1, b] = n_a > 1 and not (same or rev)
        self.allowed = allowed
        shape = cmap.shape
        self.strides = np.array([int(np.prod(shape[j + 1:])) for j in range(len(shape))],
                                dtype=np.intp)
        self.n_cells = int(np.prod(shape))
        self.blocked = blocked.reshape(-1)
        self.free_cells = max(1, int(np.count_nonzero(~self.blocked)))
        self.lo = cmap.limits[:, 0] - 1e-12
        self.hi = cmap.limits[:, 1] + 1e-12
        n_states = self.n_cells * self.n_md
        self.layer_of = np.full(n_states, -1, dtype=np.int16)
        self.len_of = np.full(n_states, np.inf)
        self.scratch = np.full(n_states, np.inf)
        self.owner = np.zeros(n_states, dtype=np.intp)
        self.lower = cmap.lower
        self.top = np.array(shape, dtype=np.intp) - 1
        self.reached = np.zeros(self.n_cells, dtype=bool)
        self.goal = goal
        self.goal_cell = int(self.flat(goal[None, :])[0])
        start_cell = int(self.flat(start[None, :])[0])
        self.layers = [_Layer(state=np.array([start_cell * self.n_md], dtype=np.intp),
                              q=start[None, :].copy(), length=np.zeros(1),
                              md=np.array([-1], dtype=np.intp), seed=np.array([-1], dtype=np.intp))]
        self.progress = progress
        self.states_reached = 0

    def flat(self, Q: Array) -> NDArray[np.intp]:
        """Flat cell index of each row (clipped to the map)."""
        idx = np.floor((Q - self.lower) / self.h + 0.5).astype(np.intp)
        np.clip(idx, 0, self.top, out=idx)
        return idx @ self.strides

    def _note(self, cells: NDArray[np.intp], k: int) -> None:
        self.reached[cells] = True
        self.progress.update(np.count_nonzero(self.reached) / self.free_cells,
                             f"of free cells reached; {k} segments, {self.states_reached} states")

    def run_layer(self, k: int) -> _Layer:
        """Follow every surface from the previous layer's states; return layer k's states."""
        prev = self.layers[-1]
        w = len(prev.state)
        seed_cell = prev.state // self.n_md
        pair_seed = np.repeat(np.arange(w), self.n_md)
        pair_md = np.tile(np.arange(self.n_md), w)
        ok = self.allowed[prev.md[pair_seed] + 1, pair_md]
        pair_seed, pair_md = pair_seed[ok], pair_md[ok]
        st = seed_cell[pair_seed] * self.n_md + pair_md
        fresh = self.layer_of[st] < 0
        pair_seed, pair_md, st = pair_seed[fresh], pair_md[fresh], st[fresh]
        lengths = prev.length[pair_seed]
        keep = self._claim_best(st, lengths)
        q = prev.q[pair_seed[keep]]
        L = lengths[keep]
        md = pair_md[keep]
        seed = pair_seed[keep]
        state = st[keep]
        self.layer_of[state] = k
        self.len_of[state] = L
        log = [(state, q, L, md, seed)]
        it = 0
        goal_log: list[tuple[Array, Array, NDArray[np.intp], NDArray[np.intp]]] = []
        here = state // self.n_md == self.goal_cell     # seeds in the goal's cell: a new motion
        if np.any(here):                                 # from there may end at the goal
            goal_log.append((q[here].copy(), L[here], md[here], seed[here]))
        while len(q):
            it += 1
            newq, dL, alive = self._advance(q, md, seed, L, goal_log)
            cell = self.flat(newq)
            st = cell * self.n_md + md
            same = st == state
            Lnew = L + dL
            lay = self.layer_of[st]
            cand = alive & ~same & ~((lay >= 0) & (lay < k)) & ~((lay == k) & (self.len_of[st] <= Lnew))
            idx = np.flatnonzero(cand)
            win = idx[self._claim_best(st[idx], Lnew[idx])]
            if len(win):
                ws = st[win]
                self.layer_of[ws] = k
                self.len_of[ws] = Lnew[win]
                log.append((ws, newq[win], Lnew[win], md[win], seed[win]))
                self.states_reached += len(win)
            cont = alive & same
            cont[win] = True
            q, L, md, seed, state = newq[cont], Lnew[cont], md[cont], seed[cont], st[cont]
            if it % 16 == 0 and len(win):
                self._note(ws // self.n_md, k)
        states = np.concatenate([e[0] for e in log])
        qs = np.concatenate([e[1] for e in log])
        Ls = np.concatenate([e[2] for e in log])
        mds = np.concatenate([e[3] for e in log])
        seeds = np.concatenate([e[4] for e in log])
        order = np.lexsort((Ls, states))
        states, qs, Ls, mds, seeds = states[order], qs[order], Ls[order], mds[order], seeds[order]
        first = np.ones(len(states), dtype=bool)
        first[1:] = states[1:] != states[:-1]
        layer = _Layer(state=states[first], q=qs[first], length=Ls[first], md=mds[first],
                       seed=seeds[first])
        if goal_log:
            layer.goal_q = np.concatenate([g[0] for g in goal_log])
            layer.goal_length = np.concatenate([g[1] for g in goal_log])
            layer.goal_md = np.concatenate([g[2] for g in goal_log])
            layer.goal_seed = np.concatenate([g[3] for g in goal_log])
        self.layers.append(layer)
        self._note(layer.state // self.n_md, k)
        return layer

    def _advance(self, q: Array, md: NDArray[np.intp], seed: NDArray[np.intp], L: Array,
                 goal_log: list[tuple[Array, Array, NDArray[np.intp], NDArray[np.intp]]],
                 ) -> tuple[Array, Array, NDArray[np.bool_]]:
        """Move every ray to its next section: its leading controlled joint on the next grid
        value (a partial step first, then whole cells), in RK4 sub-steps that move no joint
        by more than a cell; every sub-step point is checked against the occupied cells and
        the limits, and recorded when it lies in the goal's cell. Returns the new points,
        the lengths travelled and which rays are still alive."""
        lead = self.md_lead[md]
        sign = self.md_sign[md]
        spacing = self.h * self.section[lead]       # the leading joint's grid step
        pos = (q[np.arange(len(q)), lead] - self.lower[lead]) / spacing
        nxt = np.where(sign > 0, np.floor(pos + 1e-9) + 1.0, np.ceil(pos - 1e-9) - 1.0)
        t = np.abs(nxt - pos) * spacing             # displacement of the leading joint
        newq = q.copy()
        dL = np.zeros(len(q))
        alive = np.ones(len(q), dtype=bool)
        mot = self.md_motion[md]
        for m in np.unique(mot):
            sel = np.flatnonzero(mot == m)
            stepper = self.steppers[m]
            D = self.md_dir[md[sel]] * t[sel, None]  # the q_c displacement of this step
            Q = q[sel]
            if not stepper.integrates:             # a straight line, checked cell by cell
                n_sub = max(1, math.ceil(float(np.max(np.abs(D))) / self.h - 1e-9))
                parts = []
                for j in range(1, n_sub + 1):
                    Qj = Q.copy()
                    Qj[:, stepper.c] += D * (j / n_sub)
                    parts.append((Qj, np.ones(len(sel), dtype=bool)))
            else:
                k1 = stepper.rate(Q, D)
                spread = np.max(np.abs(k1[0]), axis=1)      # largest joint change of the step
                n_sub = int(min(self.max_sub,
                                max(1, math.ceil(float(np.max(spread)) / self.h - 1e-9))))
                parts = []
                for j in range(n_sub):
                    Q, ok = stepper.midpoint_step(Q, D, 1.0 / n_sub, k1 if j == 0 else None)
                    parts.append((Q, ok & k1[1]))
            prev = q[sel]
            ok_all = np.ones(len(sel), dtype=bool)
            for Qj, okj in parts:
                ok_all &= okj & np.all((Qj >= self.lo) & (Qj <= self.hi), axis=1)
                cj = self.flat(Qj)
                ok_all &= ~self.blocked[cj]
                dL[sel] += np.linalg.norm(Qj - prev, axis=1)
                prev = Qj
                at_goal = ok_all & (cj == self.goal_cell)
                if np.any(at_goal):
                    g = sel[at_goal]
                    goal_log.append((Qj[at_goal].copy(), L[g] + dL[g], md[g], seed[g]))
            newq[sel] = prev
            alive[sel] = ok_all
        return newq, dL, alive

    def _claim_best(self, st: NDArray[np.intp], L: Array) -> NDArray[np.intp]:
        """Indices of the shortest entry per distinct state (ties: the first)."""
        if len(st) == 0:
            return np.zeros(0, dtype=np.intp)
        self.scratch[st] = np.inf
        np.minimum.at(self.scratch, st, L)
        best = np.flatnonzero(L <= self.scratch[st])
        self.owner[st[best]] = best          # one of the tied entries per state wins
        return best[self.owner[st[best]] == best]

    def goal_arrivals(self, k: int) -> list[_Chain]:
        """Layer k's ray points inside the goal's cell as chains, shortest first (one per
        (seed, motion): its first point in the cell)."""
        layer = self.layers[k]
        order = np.argsort(layer.goal_length, kind="stable")
        seen: set[tuple[int, int]] = set()
        out = []
        for i in order:
            key = (int(layer.goal_seed[i]), int(self.md_motion[layer.goal_md[i]]))
            if key in seen:
                continue
            seen.add(key)
            out.append(self._chain(k, layer.goal_q[i], int(layer.goal_md[i]),
                                   int(layer.goal_seed[i]), float(layer.goal_length[i])))
        return out

    def _chain(self, k: int, end: Array, md: int, seed: int, length: float) -> _Chain:
        motions, starts, ends = [int(self.md_motion[md])], [self.layers[k - 1].q[seed]], [end]
        entry, k = seed, k - 1
        while k > 0:
            layer = self.layers[k]
            s_ = int(layer.seed[entry])
            motions.append(int(self.md_motion[layer.md[entry]]))
            ends.append(layer.q[entry])
            starts.append(self.layers[k - 1].q[s_])
            entry, k = s_, k - 1
        return _Chain(motions[::-1], starts[::-1], ends[::-1], length)


# ------------------------------------------------------------------ refinement
def _integrate_tail(steppers: list[GainStepper], motions: list[int], p0: Array,
                    X: Array) -> Array:
    """Ends of the tail segments from p0 for each row of X (B, T * n_a) of displacements."""
    Q = np.repeat(p0[None, :], len(X), axis=0)
    n_a = len(steppers[0].c)
    one = np.ones(1)
    for j, m in enumerate(motions):
        Q = steppers[m].integrate(Q, X[:, j * n_a:(j + 1) * n_a], one)[:, 0, :]
    return Q


def _refine(chain: _Chain, goal: Array, steppers: list[GainStepper],
            resolution: float) -> list[tuple[int, Array]] | None:
    """Per segment (motion index, controlled displacement) ending exactly at the goal, or None."""
    K = len(chain.motions)
    n = len(goal)
    n_a = len(steppers[0].c)
    disp = [chain.ends[j][steppers[m].c] - chain.starts[j][steppers[m].c]
            for j, m in enumerate(chain.motions)]
    need = math.ceil(n / n_a)
    # the search's rays are RK4 at one cell per step: redo the head exactly, as _build will
    exact = [chain.starts[0]]
    for j, m in enumerate(chain.motions[:-1]):
        try:
            exact.append(_integrate_tail(steppers, [m], exact[-1], disp[j][None, :])[0])
        except SingularGainError:
            return None
    for T in range(min(need, K), K + 1):
        head = K - T
        p0 = exact[head]
        mots = chain.motions[head:]
        x0 = np.concatenate(disp[head:])
        x = x0.copy()
        eye = _FD_EPS * np.eye(len(x))
        converged = False
        for _ in range(25):
            try:
                ends = _integrate_tail(steppers, mots, p0, np.vstack([x[None, :], x + eye]))
            except SingularGainError:
                break
            r = ends[0] - goal
            if not np.all(np.isfinite(ends)):
                break
            if np.max(np.abs(r)) < GOAL_TOL:
                converged = True
                break
            J = ((ends[1:] - ends[0]) / _FD_EPS).T
            dx, *_ = np.linalg.lstsq(J, -r, rcond=1e-10)
            big = np.max(np.abs(dx))
            if big > 3 * resolution:
                dx *= 3 * resolution / big
            x = x + dx
            if np.max(np.abs(x - x0)) > 6 * resolution + 1e-3:
                break
        if converged:
            out = [(chain.motions[j], disp[j]) for j in range(head)]
            out += [(m, x[j * n_a:(j + 1) * n_a]) for j, m in enumerate(mots)]
            return out
    return None


def _build(arm: Arm, motions: list[Motion], start: Array, pieces: list[tuple[int, Array]],
           step: float, obstacles: Obstacles) -> list[Segment]:
    """Integrate the pieces exactly (surface_path); drop null ones, merge repeats of a motion
    when that is the same surface (one actuator; or an A motion whose straight line is free)."""
    merged: list[tuple[int, Array]] = []
    for m, d in pieces:
        if np.max(np.abs(d)) < 1e-9:
            continue
        if merged and merged[-1][0] == m and len(d) == 1:
            merged[-1] = (m, merged[-1][1] + d)
        else:
            merged.append((m, d))
    segments: list[Segment] = []
    q = start
    for m, d in merged:
        mo = motions[m]
        c = np.asarray(mo.controlled)
        if segments and segments[-1].motion is mo and mo.strategy is Strategy.A:
            prev = segments[-1]
            sp = surface_path(arm, mo, prev.from_q, q[c] + d, step=step)
            if not len(_violations(arm, obstacles, [Segment(mo, sp.q[0], sp.q[-1], sp.q)])):
                segments[-1] = Segment(motion=mo, from_q=sp.q[0], to_q=sp.q[-1], path=sp.q)
                q = sp.q[-1]
                continue
        sp = surface_path(arm, mo, q, q[c] + d, step=step)
        segments.append(Segment(motion=mo, from_q=sp.q[0], to_q=sp.q[-1], path=sp.q))
        q = sp.q[-1]
    return segments


def _violations(arm: Arm, obstacles: Obstacles, segments: list[Segment]) -> Array:
    """Samples of the segments that collide or leave the limits: (k, n)."""
    lim = arm.joint_limits()
    bad = []
    for s in segments:
        out = np.any((s.path < lim[:, 0] - 1e-9) | (s.path > lim[:, 1] + 1e-9), axis=1)
        hit = configurations_collide(arm, obstacles, s.path)
        bad.append(s.path[out | hit])
    return np.vstack(bad) if bad else np.zeros((0, arm.n))


# ------------------------------------------------------------------ entry point
def _sections(roles: JointRoles, resolution: float, resolution_a: float | None,
              resolution_p: float | None) -> NDArray[np.intp]:
    """Cells between grid values per joint: ``resolution_a`` on the passive joints (where A
    surfaces lie), ``resolution_p`` on the active ones (where P/AP surfaces cross an A
    surface); each a whole multiple of the map's ``resolution``."""
    out = np.ones(roles.n, dtype=np.intp)
    for joints, value, name in ((roles.passive, resolution_a, "resolution_a"),
                                (roles.active, resolution_p, "resolution_p")):
        if value is None:
            continue
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: {value} rad; must be > 0")
        m = round(value / resolution)
        if m < 1 or abs(m * resolution - value) > 1e-9 * value:
            raise ValueError(f"{name}: {math.degrees(value):g} deg is not a whole multiple of the "
                             f"map's resolution {math.degrees(resolution):g} deg")
        out[list(joints)] = m
    return out


def plan_path(arm: Arm, roles: JointRoles, start: ArrayLike, goal: ArrayLike,
              obstacles: Obstacles | None = None, *, resolution: float = math.radians(1.0),
              resolution_a: float | None = None, resolution_p: float | None = None,
              max_segments: int = 20, margin: float = 0.0,
              progress: bool | ProgressCallback | None = None,
              step: float = DEFAULT_STEP, cspace: CSpaceMap | None = None) -> Plan:
    """Plan from ``start`` to ``goal`` (rad) among ``obstacles`` with the fewest switches, then
    the shortest path (module docstring). ``resolution_a`` and ``resolution_p`` (rad, whole
    multiples of ``resolution``; default ``resolution``) space the A and the P/AP surfaces
    apart (section 5.4: 5 deg and 20 deg); the plan reports them. ``margin`` (m) thickens the
    links beyond the file's ``link_radius``. ``progress``: draw a progress bar on stderr
    (None: when stderr is a tty and the search is big), or a :data:`ProgressCallback` called
    at most 10 times a second. ``cspace``: a precomputed bitmap at ``resolution`` for these
    obstacles (it is computed otherwise). Raises :class:`NoPathError` with the reason.
    """
    t0 = time.perf_counter()
    require_gravity_free(arm)
    if roles.n != arm.n:
        raise ValueError(f"roles are for {roles.n} joints, the arm has {arm.n}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution: {resolution} rad; must be > 0")
    if max_segments < 1:
        raise ValueError(f"max_segments: {max_segments}; must be >= 1")
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin: {margin} m; must be >= 0")
    sections = _sections(roles, resolution, resolution_a, resolution_p)
    surfaces = {"resolution_a": resolution_a if resolution_a is not None else resolution,
                "resolution_p": resolution_p if resolution_p is not None else resolution}
    obs = obstacles if obstacles is not None else Obstacles()
    if margin:
        obs = obs.with_radius(obs.link_radius + margin)
    q0 = _vector(start, arm.n, "start")
    qg = _vector(goal, arm.n, "goal")
    _check_endpoint(arm, obs, q0, "start")
    _check_endpoint(arm, obs, qg, "goal")
    motions = all_motions(roles)
    n_states_est = (math.prod(int((h - l) / resolution) + 1 for l, h in arm.joint_limits())
                    * len(motions) * (3 ** roles.n_a - 1))
    callback: ProgressCallback | None = None
    if callable(progress):
        callback, show = progress, True
    elif progress is not None:
        show = bool(progress)
    else:
        show = sys.stderr.isatty() and n_states_est > 400_000
    bar = _Progress(show and callback is None, callback=callback)
    try:
        if cspace is None:
            cmap = cspace_obstacles(arm, obs, resolution,
                                    progress=(lambda f: bar.update(f, "obstacle map")) if show else None)
        else:
            if abs(cspace.resolution - resolution) > 1e-12:
                raise ValueError(f"cspace: resolution {cspace.resolution} rad differs from "
                                 f"resolution {resolution} rad")
            cmap = cspace
        if np.allclose(q0, qg, rtol=0.0, atol=1e-12):
            return Plan(arm, roles, obs, q0, qg, (), resolution, cmap,
                        PlanStats(time.perf_counter() - t0, 0, 0, 0, cmap.occupied.size),
                        **surfaces)
        blocked = cmap.occupied.copy()
        for q in (q0, qg):
            blocked[tuple(cmap.cell_of(q)[0])] = False
        repairs = 0
        while True:
            search = _Search(arm, motions, cmap, blocked, q0, qg, bar, sections)
            result = _run(search, arm, obs, motions, qg, max_segments, step)
            if isinstance(result, list):
                stats = PlanStats(time.perf_counter() - t0, len(search.layers) - 1,
                                  search.states_reached, repairs, cmap.occupied.size)
                return Plan(arm, roles, obs, q0, qg, tuple(result), resolution, cmap, stats,
                            **surfaces)
            if result is None:
                raise NoPathError(_why_no_path(search, cmap, blocked, q0, qg, max_segments))
            repairs += 1
            if repairs > MAX_REPAIRS:
                raise NoPathError(
                    f"no collision-free plan from {_deg(q0)} to {_deg(qg)} at resolution "
                    f"{math.degrees(resolution):g} deg: the paths found graze obstacles between "
                    "cell centres; try a finer --resolution"
                )
            blocked[tuple(cmap.cell_of(result).T)] = True
            for q in (q0, qg):
                blocked[tuple(cmap.cell_of(q)[0])] = False
    finally:
        bar.close()


def _run(search: _Search, arm: Arm, obs: Obstacles, motions: list[Motion], goal: Array,
         max_segments: int, step: float) -> list[Segment] | Array | None:
    """A plan's segments; or the colliding samples (to block); or None (no path)."""
    collided: list[Array] = []
    for k in range(1, max_segments + 1):
        layer = search.run_layer(k)
        if len(layer.state) == 0:
            break
        for chain in search.goal_arrivals(k)[:MAX_CANDIDATES]:
            pieces = _refine(chain, goal, search.steppers, search.h)
            if pieces is None:
                continue
            try:
                segments = _build(arm, motions, search.layers[0].q[0], pieces, step, obs)
            except SingularGainError:
                continue
            bad = _violations(arm, obs, segments)
            if len(bad):
                collided.append(bad)
                continue
            return segments
        if collided:
            return np.vstack(collided)
    return np.vstack(collided) if collided else None


def _why_no_path(search: _Search, cmap: CSpaceMap, blocked: NDArray[np.bool_], start: Array,
                 goal: Array, max_segments: int) -> str:
    n = len(start)
    labels, _ = ndimage.label(~blocked, structure=np.ones((3,) * n, dtype=bool))
    ls = labels[tuple(cmap.cell_of(start)[0])]
    lg = labels[tuple(cmap.cell_of(goal)[0])]
    res = math.degrees(cmap.resolution)
    if ls != lg:
        size = int(np.count_nonzero(labels == lg))
        return (f"goal {_deg(goal)} is enclosed by obstacles and joint limits: its free region "
                f"({size} cells of {res:g} deg) is not connected to the start's at this "
                "resolution, so no motion of any strategy reaches it")
    layers = len(search.layers) - 1
    if layers >= max_segments and len(search.layers[-1].state):
        return (f"no plan from {_deg(start)} to {_deg(goal)} within {max_segments} segments "
                f"at resolution {res:g} deg; raise max_segments or refine the resolution")
    return (f"no sequence of A/P/AP motions reaches goal {_deg(goal)} from {_deg(start)} at "
            f"resolution {res:g} deg (searched {layers} segments deep, every reachable surface "
            "explored); a finer --resolution may find one")


__all__ = ["Plan", "PlanStats", "Segment", "all_motions", "plan_path"]
