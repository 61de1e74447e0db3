"""The optimal control sequence of the passive joints (section 4.6, Figures 4.9-4.12).

With more passive joints than actuators, the passive joints are driven to their
set-points in groups: k1 P motions of n_a passive joints each, then (when n_a does
not divide n_p) one AP motion for the k2 = n_p - k1 n_a that remain, then the A motion
of the active joints (Figure 4.9: P...P-(AP)-A). A *state* of the transition tree
(Figure 4.11) is the set of passive joints already at their set-points (locked); the
configuration of a state has those joints at q^d and the others still at q(t0); the
active joints' angles are unknown in between and are averaged over.

Transition cost (section 4.6): the transition that controls the group G from state S
to S + G costs::

    1 / rhobar_G(q_p of S) + 1 / rhobar_G(q_p of S + G),
    rhobar_G(q_p) = integral rho_tau^2(q_a, q_p) dq_a / integral dq_a      (4.42)

rho_tau (3.37) is the torque coupling index between all active joints and the
unlocked joints G (every other passive joint locked, as during that motion); the
torque spikes the text blames for the energy are at the start and the end of the
motion, where the configuration is that of S and of S + G. Note (4.42) averages
rho_tau *squared*, as (3.38); rhobar is used as defined. The last (A) transition costs
0 (section 4.6). The tree is a DAG over subsets (the cost of a transition depends only
on S and G), searched by dynamic programming; every path is also enumerated (up to
``max_alternatives``) so that the alternatives and their costs can be reported.

Counts (4.43)-(4.44), with n_p = k1 n_a + k2, 0 <= k2 < n_a (k1 = k, k2 = 0 is (4.43))::

    f = k1 + 1 + [k2 > 0]                                    phases
    c = sum_{j=0..k1} C(n_p, j n_a) + 1 + [k2 > 0]           configurations (states)
    r = C(n_p, n_a) C(n_p - n_a, n_a) ... C(n_p - (k1-1) n_a, n_a)
      = n_p! / ((n_a!)^k1 k2!)                                ways (paths)

The print gets three of these wrong, as the enumeration of the tree (and the tests)
show: the sentence after Figure 4.9 says that n_a = 1 needs "2^n + 1" configurations and
"n!" ways, but its own 4-link example has 9 = 2^(n-1) + 1 and 6 = (n-1)! (the sentence
after (4.43) has it right: 2^(n_p) + 1 and n_p!); and (4.44) prints r as the
*difference* of two products that are equal (n_p = k1 n_a + k2), which would give
r = 0: the minus sign stands for "=". (4.43)'s garbled r line ("C(n_p - (k-1)n, n)")
means n_a for n. The formulas also hold for k1 < 2 (e.g. n_a > n_p: one AP-A, r = 1).

Example 4.3 (3-link UARM, I_a = {1}, [0,0,0] -> [90,90,90] deg; active joint 1 only, and
M does not depend on q1, so (4.42) needs no average): {3,2,1} costs 0.0632 + 0.0185 =
0.0816 and {2,3,1} costs 0.0123 + 0.1414 = 0.1537, so the cost favours {3,2,1}; so does
the energy (4.45) of the two executions (about 754 vs 981 N m at 1 ms with the Table 4.11
gains on an ideal plant; tests/control/test_optimal_sequence.py). The text says {2,3,1}
is optimal for this pair; its Figure 4.12 (with the costs) is lost, and its Table 4.12
holds the timings of executing {2,3,1} (our run of {2,3,1} reproduces them), so the text
most likely ran and reported the sequence it named, not the one its cost selects. The
reading "rho_tau, not rho_tau^2" in (4.42) gives 0.503 vs 0.603: the same choice.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.analysis.coupling import coupling_index, quadrature_axis
from uarm_ros.control.errors import SequenceError
from uarm_ros.model import Arm, JointRoles, Motion, Strategy

Array = NDArray[np.float64]
Group = tuple[int, ...]

DEFAULT_SEQUENCE_GRID = 72
"""Points per gridded active joint for (4.42) (5 deg over a full turn). Joint 1 is never
gridded: M does not depend on q1, so an active joint 1 is averaged exactly."""


@dataclass(frozen=True)
class TreeCounts:
    """Phases f, configurations c and ways r of (4.43)/(4.44)."""

    phases: int
    configurations: int
    ways: int


def tree_counts(n_a: int, n_p: int) -> TreeCounts:
    """f, c and r of (4.43)/(4.44) as corrected in the module docstring."""
    if n_a < 1 or n_p < 0:
        raise SequenceError(f"n_a = {n_a}, n_p = {n_p}: need n_a >= 1 and n_p >= 0")
    k1, k2 = divmod(n_p, n_a)
    extra = 1 if k2 else 0
    f = k1 + 1 + extra
    c = sum(math.comb(n_p, j * n_a) for j in range(k1 + 1)) + 1 + extra
    r = math.factorial(n_p) // (math.factorial(n_a) ** k1 * math.factorial(k2))
    return TreeCounts(f, c, r)


@dataclass(frozen=True)
class Transition:
    """One edge of the transition tree: from state ``before`` control ``group``.

    States are the sorted tuples of passive joints (0-based) at their set-points;
    ``after`` is None for the final configuration q^d reached by the A motion.
    """

    before: Group
    after: Group | None
    group: Group             # joints controlled: the passive group (P/AP) or the active joints (A)
    strategy: Strategy
    cost: float = math.nan


@dataclass(frozen=True)
class TransitionTree:
    """The configurations (Figure 4.10) and transitions (Figure 4.11) of section 4.6.

    ``states`` are the sets of passive joints at their set-points, by depth; the
    final configuration q^d (after the A motion) is counted as one more configuration.
    """

    roles: JointRoles
    states: tuple[Group, ...]
    transitions: tuple[Transition, ...]
    _out: dict[Group, tuple[Transition, ...]] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        out: dict[Group, list[Transition]] = {}
        for tr in self.transitions:
            out.setdefault(tr.before, []).append(tr)
        self._out.update({k: tuple(v) for k, v in out.items()})

    def outgoing(self, state: Group) -> tuple[Transition, ...]:
        return self._out.get(state, ())

    def paths(self, limit: int | None = None) -> list[tuple[Transition, ...]]:
        """Every path from q(t0) to q^d, depth first (stops after ``limit`` paths)."""
        out: list[tuple[Transition, ...]] = []

        def walk(state: Group, prefix: tuple[Transition, ...]) -> None:
            for tr in self.outgoing(state):
                if limit is not None and len(out) >= limit:
                    return
                if tr.after is None:
                    out.append(prefix + (tr,))
                else:
                    walk(tr.after, prefix + (tr,))

        walk((), ())
        return out

    def counts(self) -> TreeCounts:
        """f, c and r counted on the tree itself (to compare with :func:`tree_counts`)."""
        ways: dict[Group, int] = {}

        def count(state: Group) -> int:          # paths from ``state`` to q^d
            if state not in ways:
                ways[state] = sum(1 if tr.after is None else count(tr.after)
                                  for tr in self.outgoing(state))
            return ways[state]

        depth = 0
        state: Group = ()
        while True:                                # every path has the same length
            tr = self.outgoing(state)[0]
            depth += 1
            if tr.after is None:
                break
            state = tr.after
        return TreeCounts(phases=depth, configurations=len(self.states) + 1, ways=count(()))


def transition_tree(roles: JointRoles) -> TransitionTree:
    """The transition tree of ``roles`` (any n_a, n_p), without costs."""
    n_a, passive = roles.n_a, roles.passive
    k1, k2 = divmod(len(passive), n_a)
    states: list[Group] = [()]
    transitions: list[Transition] = []
    layer: list[Group] = [()]
    for _ in range(k1):                                     # P motions of n_a joints each
        nxt: dict[Group, None] = {}
        for S in layer:
            rest = [i for i in passive if i not in S]
            for G in combinations(rest, n_a):
                after = tuple(sorted(S + G))
                transitions.append(Transition(S, after, G, Strategy.P))
                nxt.setdefault(after)
        layer = list(nxt)
        states += layer
    if k2:                                                  # one AP motion for the k2 left
        full = tuple(passive)
        for S in layer:
            G = tuple(i for i in passive if i not in S)
            transitions.append(Transition(S, full, G, Strategy.AP))
        states.append(full)
        layer = [full]
    transitions.append(Transition(layer[0], None, roles.active, Strategy.A))
    return TransitionTree(roles, tuple(states), tuple(transitions))


# ------------------------------------------------------------------- costs (4.42)
def _active_axes(arm: Arm, active: Group, grid: int) -> list[tuple[int, Array, Array]]:
    """(joint, samples, weights summing to 1) per active joint that M depends on.

    A joint spanning a full turn gets the periodic rule (``grid`` points, no repeated
    end), a limited one ``linspace`` over its limits with trapezoid weights (the rule of
    :func:`uarm_ros.analysis.coupling.coupling_stats`). Joint 1 is skipped: M does not
    depend on q1.
    """
    limits = arm.joint_limits()
    axes = []
    for j in active:
        if j == 0:
            continue
        x, w = quadrature_axis(float(limits[j, 0]), float(limits[j, 1]), grid)
        axes.append((j, x, w))
    return axes


def averaged_torque_coupling(arm: Arm, q: ArrayLike, active: Sequence[int],
                             unlocked: Sequence[int], grid: int = DEFAULT_SEQUENCE_GRID) -> float:
    """rhobar of (4.42): the mean of rho_tau^2 over the active joints' angles (within their
    limits), the passive joints held at q; ``unlocked`` free, the other passive joints locked."""
    q_ = np.asarray(q, dtype=float)
    if q_.shape != (arm.n,):
        raise SequenceError(f"q: expected {arm.n} joint angles, got shape {q_.shape}")
    if isinstance(grid, bool) or not isinstance(grid, int) or grid < 2:
        raise SequenceError(f"grid: {grid!r}; need an integer number of points >= 2")
    axes = _active_axes(arm, tuple(active), grid)
    if not axes:
        rho = coupling_index(arm.inertia(q_), active, unlocked, "torque")
        return float(rho) ** 2
    mesh = np.meshgrid(*[x for _, x, _ in axes], indexing="ij")
    weight = np.ones(mesh[0].shape)
    for k, (_, _, w) in enumerate(axes):
        shape = [1] * len(axes)
        shape[k] = w.size
        weight = weight * w.reshape(shape)
    Q = np.tile(q_, (weight.size, 1))
    for k, (j, _, _) in enumerate(axes):
        Q[:, j] = mesh[k].ravel()
    rho = coupling_index(arm.inertia_many(Q), active, unlocked, "torque")
    return float(np.sum(weight.ravel() * rho**2))


def _configuration(q0: Array, q_goal: Array, done: Group) -> Array:
    q = q0.copy()
    q[list(done)] = q_goal[list(done)]
    return q


def costed_tree(arm: Arm, roles: JointRoles, q0: ArrayLike, q_goal: ArrayLike,
                grid: int = DEFAULT_SEQUENCE_GRID) -> TransitionTree:
    """The transition tree with the costs of section 4.6 for the PTP motion q0 -> q_goal (rad)."""
    if roles.n != arm.n:
        raise SequenceError(f"roles {roles.label()} are for {roles.n} joints, the arm has {arm.n}")
    a = np.asarray(q0, dtype=float)
    b = np.asarray(q_goal, dtype=float)
    for name, v in (("q0", a), ("q_goal", b)):
        if v.shape != (arm.n,) or not np.all(np.isfinite(v)):
            raise SequenceError(f"{name}: expected {arm.n} finite joint angles in rad, got {v!r}")
    rhobar: dict[tuple[Group, Group], float] = {}

    def inverse(state: Group, G: Group) -> float:
        if (state, G) not in rhobar:
            rhobar[state, G] = averaged_torque_coupling(
                arm, _configuration(a, b, state), roles.active, G, grid)
        value = rhobar[state, G]
        return math.inf if value == 0.0 else 1.0 / value

    tree = transition_tree(roles)
    costed = []
    for tr in tree.transitions:
        if tr.after is None:
            cost = 0.0                                   # the A transition (section 4.6)
        else:
            cost = inverse(tr.before, tr.group) + inverse(tr.after, tr.group)
        costed.append(Transition(tr.before, tr.after, tr.group, tr.strategy, cost))
    return TransitionTree(roles, tree.states, tuple(costed))


# ------------------------------------------------------------------ sequences
@dataclass(frozen=True)
class ControlSequence:
    """An ordering of the joint groups: passive groups in control order, then the active joints.

    ``groups`` are 0-based; :attr:`joints` and :meth:`label` are 1-based (the text's
    {3,2,1}: joint 3 first, then 2, then the active joint 1).
    """

    groups: tuple[Group, ...]
    strategies: tuple[Strategy, ...]
    costs: tuple[float, ...] = ()
    cost: float = math.nan

    @property
    def joints(self) -> list[list[int]]:
        return [[i + 1 for i in g] for g in self.groups]

    def label(self) -> str:
        if all(len(g) == 1 for g in self.groups[:-1]) and len(self.groups[-1]) == 1:
            return "{" + ",".join(str(g[0]) for g in self.joints) + "}"
        return "{" + ",".join("(" + ",".join(map(str, g)) + ")" for g in self.joints) + "}"


def _sequence(path: tuple[Transition, ...]) -> ControlSequence:
    costs = tuple(tr.cost for tr in path)
    return ControlSequence(tuple(tr.group for tr in path), tuple(tr.strategy for tr in path),
                           costs, float(sum(costs)))


@dataclass(frozen=True)
class OptimalSequence:
    """The result of the search: ``best`` and every sequence (``alternatives``, cheapest
    first, including ``best``) with its cost; ``complete`` is False when there were more
    than ``max_alternatives`` sequences (then ``best`` is still the optimum, by DP)."""

    best: ControlSequence
    alternatives: tuple[ControlSequence, ...]
    counts: TreeCounts
    tree: TransitionTree
    complete: bool

    def cost_of(self, groups: Sequence[Sequence[int]]) -> float:
        """The cost of the sequence of 0-based ``groups`` (order inside a group free)."""
        key = [tuple(sorted(g)) for g in groups]
        state: Group = ()
        total = 0.0
        for g in key:
            match = [tr for tr in self.tree.outgoing(state) if tuple(sorted(tr.group)) == g]
            if not match:
                raise SequenceError(f"groups {[[i + 1 for i in x] for x in key]}: not a path of "
                                    f"the transition tree at group {[i + 1 for i in g]}")
            total += match[0].cost
            if match[0].after is None:
                return total
            state = match[0].after
        raise SequenceError(f"groups {[[i + 1 for i in x] for x in key]} stop before the A motion")


def optimal_sequence(arm: Arm, roles: JointRoles, q0: ArrayLike, q_goal: ArrayLike, *,
                     grid: int = DEFAULT_SEQUENCE_GRID,
                     max_alternatives: int = 10_000) -> OptimalSequence:
    """The minimum-cost control sequence of section 4.6 for q0 -> q_goal (rad), by dynamic
    programming over the transition tree, with every alternative when there are at most
    ``max_alternatives`` of them. Ties go to the sequence found first (lowest joints first)."""
    tree = costed_tree(arm, roles, q0, q_goal, grid)
    # DP backwards: cost-to-go of each state; the tree is layered, so a memoised recursion
    # visits each state once.
    best: dict[Group, tuple[float, tuple[Transition, ...]]] = {}

    def go(state: Group) -> tuple[float, tuple[Transition, ...]]:
        if state not in best:
            options = []
            for tr in tree.outgoing(state):
                rest = (0.0, ()) if tr.after is None else go(tr.after)
                options.append((tr.cost + rest[0], (tr,) + rest[1]))
            best[state] = min(options, key=lambda o: o[0])
        return best[state]

    _, path = go(())
    counts = tree.counts()
    paths = tree.paths(limit=max_alternatives + 1)
    complete = len(paths) <= max_alternatives
    alternatives = tuple(sorted((_sequence(p) for p in paths), key=lambda s: s.cost)) \
        if complete else ()
    return OptimalSequence(_sequence(path), alternatives, counts, tree, complete)


# ----------------------------------------------------------- sequences as motions
def parse_sequence(roles: JointRoles, joints: Sequence[int] | str) -> ControlSequence:
    """A sequence from 1-based joint numbers in control order, e.g. ``"2,3,1"`` (the CLI's
    ``--sequence``): the passive joints in order, grouped n_a at a time (the last group may
    be smaller: the AP motion), then every active joint (in any order) for the A motion."""
    if isinstance(joints, str):
        try:
            numbers = [int(x) for x in joints.split(",") if x.strip()]
        except ValueError:
            raise SequenceError(f"sequence {joints!r}: expected comma-separated joint numbers "
                                "such as '2,3,1'") from None
    else:
        numbers = [int(j) for j in joints]
    n, n_p, n_a = roles.n, roles.n_p, roles.n_a
    expected = f"every joint 1..{n} once: passive joints {roles.passive_joints} in the order " \
               f"to control them, then the active joints {roles.active_joints}"
    if sorted(numbers) != list(range(1, n + 1)):
        raise SequenceError(f"sequence {numbers}: expected {expected}")
    order = [j - 1 for j in numbers]
    if set(order[:n_p]) != set(roles.passive):
        raise SequenceError(f"sequence {numbers}: expected {expected}")
    passive_order = order[:n_p]
    groups = [tuple(passive_order[k:k + n_a]) for k in range(0, n_p, n_a)]
    strategies = [Strategy.P if len(g) == n_a else Strategy.AP for g in groups]
    return ControlSequence(tuple(groups) + (roles.active,), tuple(strategies) + (Strategy.A,))


def phase_motions(roles: JointRoles, sequence: ControlSequence,
                  ap_active: Sequence[int] | None = None) -> tuple[Motion, ...]:
    """The :class:`~uarm_ros.model.Motion` of each phase of ``sequence``.

    P phases control their passive group, the A phase the active joints. An AP phase
    controls its k2 passive joints plus n_a - k2 active joints: ``ap_active`` (0-based),
    by default the lowest-numbered active joints (Example 4.2 controls joints 1 and 2).
    """
    motions = []
    for g, st in zip(sequence.groups, sequence.strategies, strict=True):
        if st is Strategy.AP:
            extra = tuple(roles.active[: roles.n_a - len(g)]) if ap_active is None \
                else tuple(ap_active)
            if len(extra) != roles.n_a - len(g) or any(i not in roles.active for i in extra):
                raise SequenceError(
                    f"ap_active {[i + 1 for i in extra]}: the AP motion of passive joints "
                    f"{[i + 1 for i in g]} needs {roles.n_a - len(g)} of the active joints "
                    f"{roles.active_joints}")
            motions.append(roles.motion(controlled=extra + g))
        else:
            motions.append(roles.motion(controlled=g))
    return tuple(motions)
