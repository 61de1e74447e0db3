"""Dexterity of chapter 2: Table 2.1, Examples 2.1-2.3, Figures 2.2/2.4/2.5/2.8, the
numerical workspace of arms with joint limits, and every error path.

Grids used (the text gives none): locking angles scanned on 721 points over the joint
range (0.5 deg) and refined; the average (2.3) on a midpoint grid of 360 angles per
averaged joint (1 deg; joint 1 is not averaged, w does not depend on it).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from uarm_ros.analysis import dexterity as D
from uarm_ros.analysis import figures_dexterity as F
from uarm_ros.analysis.effective_chain import EffectiveChain, Workspace
from uarm_ros.model import Arm, Link

PI = np.pi
DEG = PI / 180


@pytest.fixture(scope="module")
def arm21() -> Arm:
    """Examples 2.1-2.3: three 0.3 m links, joints free over [-pi, pi]."""
    arm = Arm.from_yaml("config/arms/table3_1.yaml")
    assert np.allclose(arm.lengths, 0.3) and arm.limits is None
    return arm


@pytest.fixture(scope="module")
def uarm3() -> Arm:
    """The UARM (Table 4.17), joint limits +-120 deg on every joint."""
    return Arm.from_yaml("config/arms/uarm3.yaml")


def arm_of(lengths, limits=None) -> Arm:
    return Arm(links=tuple(Link(1.0, 0.1, float(x), float(x) / 2) for x in lengths),
               limits=limits)


lengths3 = st.lists(st.floats(0.05, 2.0), min_size=3, max_size=3)
angle = st.floats(-PI, PI)


# ------------------------------------------------------------------ Table 2.1
@settings(max_examples=60, deadline=None)
@given(lengths3, angle)
def test_table_2_1_radii_and_areas_match_the_general_chain(ls, q):
    """Table 2.1 with (2.8) (l12 uses l2, docs/errata.md#eq-2-8) against the effective-segment
    chain, for random link lengths and locking angles, to 1e-12 (relative)."""
    l1, l2, l3 = ls
    arm = arm_of(ls)
    l12 = np.sqrt(l1 ** 2 + l2 ** 2 + 2 * l1 * l2 * np.cos(q))
    l23 = np.sqrt(l2 ** 2 + l3 ** 2 + 2 * l2 * l3 * np.cos(q))
    table = {0: (abs(l2 - l3), l2 + l3, 4 * PI * l2 * l3),
             1: (abs(l12 - l3), l12 + l3, 4 * PI * l12 * l3),
             2: (abs(l1 - l23), l1 + l23, 4 * PI * l1 * l23)}
    for p, (r_i, r_o, v) in table.items():
        chain = D.effective_chain(arm, (p,), [q])
        assert chain.is_free
        inner = max(0.0, 2 * chain.lengths.max() - chain.lengths.sum())
        assert chain.lengths.sum() == pytest.approx(r_o, rel=1e-12, abs=1e-14)
        assert inner == pytest.approx(r_i, rel=1e-12, abs=1e-12)
        assert D.workspace_area(arm, (p,), [q]) == pytest.approx(v, rel=1e-12, abs=1e-14)
    # joint 1 passive: the workspace is centred on joint 2, at l1 (cos q1, sin q1)
    assert D.effective_chain(arm, (0,), [q]).base == pytest.approx(
        [l1 * np.cos(q), l1 * np.sin(q)], abs=1e-12)


def test_printed_2_8_with_l3_differs_when_l2_differs_from_l3():
    """(2.8) as printed (l3 in l12) is a typo hidden by equal lengths (docs/errata.md#eq-2-8)."""
    arm = arm_of([0.4, 0.2, 0.3])
    q2 = 1.0
    printed = np.sqrt(0.4 ** 2 + 0.3 ** 2 + 2 * 0.4 * 0.3 * np.cos(q2))
    right = np.sqrt(0.4 ** 2 + 0.2 ** 2 + 2 * 0.4 * 0.2 * np.cos(q2))
    r = D.effective_chain(arm, (1,), [q2]).lengths
    assert r[0] == pytest.approx(right, rel=1e-12)
    assert abs(r[0] - printed) > 0.05


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 6).flatmap(lambda n: st.tuples(
    st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n),
    st.lists(angle, min_size=n, max_size=n),
    st.sets(st.integers(0, n - 1), min_size=1, max_size=n - 1))))
def test_effective_chain_tip_equals_the_model_forward_kinematics(case):
    """The chain of effective segments moves the tip exactly as Arm.tip (any n, n_p),
    and that tip lies in the computed workspace; to 1e-12 m."""
    ls, q, passive = case
    arm = arm_of(ls)
    p = tuple(sorted(passive))
    active = [j for j in range(arm.n) if j not in p]
    chain = D.effective_chain(arm, p, np.array(q)[list(p)])
    _, _, offset = D.effective_segments(arm.lengths, p, np.array(q)[list(p)][None, :])
    u = np.array(q)[active] + offset[0]
    if chain.n == len(active):       # no zero-length segment merged away
        U = np.cumsum(u)
        tip = chain.base + (chain.lengths[:, None] * np.stack([np.cos(U), np.sin(U)], 1)).sum(0)
        assert tip == pytest.approx(arm.tip(q), abs=1e-12)
    s = Workspace(chain).signed_distance(arm.tip(q)[None, :])
    assert s[0] >= -1e-12


# ----------------------------------------------------------------- Example 2.1
def test_example_2_1_full_workspace_is_0_81_pi(arm21):
    """(2.6): V = pi (l1 + l2 + l3)^2 = 0.81 pi m^2."""
    assert D.full_workspace_area(arm21) == pytest.approx(0.81 * PI, rel=1e-12)


@pytest.mark.parametrize("p", [1, 2])
def test_example_2_1_lock_joint_2_or_3_at_zero(arm21, p):
    """Figure 2.2: joints 2 or 3 are best locked at 0 rad (loss 1 - 0.72/0.81 = 1/9) and
    the workspace vanishes at pi."""
    r = D.optimal_lock(arm21, (p,), "workspace")
    assert r.optimal_lock[0] == pytest.approx(0.0, abs=1e-9)
    assert r.loss_at_optimum == pytest.approx(1 / 9, rel=1e-12)
    assert not r.indifferent
    assert D.relative_workspace_loss(arm21, (p,), [PI]) == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(r.loss[r.grid[0] >= 0]) > 0)   # grows monotonically towards pi


def test_example_2_1_joint_1_area_is_constant(arm21):
    """Joint 1 passive: V_1 = 4 pi l2 l3 whatever q1 (loss 5/9): any angle is optimal."""
    r = D.optimal_lock(arm21, (0,), "workspace")
    assert r.indifferent
    assert np.ptp(r.loss) < 1e-12
    assert r.loss_at_optimum == pytest.approx(1 - 0.36 / 0.81, rel=1e-12)
    assert r.optimal_lock[0] == 0.0      # ties go to the angle closest to 0


# ----------------------------------------------------------------- Example 2.2
def test_example_2_2_reachable_range_and_optimum(arm21):
    """X = (0.3, 0.3), joint 1 passive: reachable for q1 in pi/4 -+ acos(-sqrt(2)/4)
    (|X - l1 e^{i q1}| <= l2 + l3), i.e. [-65.70, 155.70] deg; the text's rounded
    [-65, 155] agrees to 1 deg. Optimum q1* = pi/4 (Figure 2.4)."""
    r = D.optimal_lock(arm21, (0,), "reachability", [(0.3, 0.3)])
    half = np.arccos(-np.sqrt(2) / 4)
    assert len(r.reachable) == 1
    lo, hi = r.reachable[0]
    assert lo == pytest.approx(PI / 4 - half, abs=1e-9)
    assert hi == pytest.approx(PI / 4 + half, abs=1e-9)
    assert abs(lo / DEG - (-65)) < 1 and abs(hi / DEG - 155) < 1
    assert r.optimal_lock[0] == pytest.approx(PI / 4, abs=1e-6)
    assert r.loss_at_optimum == pytest.approx(0.0, abs=1e-12)
    # Figure 2.4 is continuous: it reaches 1 at the ends of the range
    assert np.max(np.abs(np.diff(r.loss))) < 0.05
    assert D.relative_reachability_loss(arm21, (0,), [lo], [(0.3, 0.3)]) == pytest.approx(
        1.0, abs=1e-6)


def _independent_range(points, l1=0.3, reach=0.6):
    """Intersection over the points of the q1 ranges with |X - l1 e^{iq1}| <= reach."""
    lo, hi = -np.inf, np.inf
    for x, y in points:
        rho, th = np.hypot(x, y), np.arctan2(y, x)
        half = np.arccos((rho ** 2 + l1 ** 2 - reach ** 2) / (2 * l1 * rho))
        lo, hi = max(lo, th - half), min(hi, th + half)
    return lo, hi


def test_figure_2_5_four_points(arm21):
    """Figure 2.5's four points: q1* = 3 pi / 4; the reachable range equals an
    independent derivation (to 1e-9 rad); the curve is discontinuous at its ends."""
    pts = F.POINTS_2_5
    r = D.optimal_lock(arm21, (0,), "reachability", pts)
    assert r.optimal_lock[0] == pytest.approx(3 * PI / 4, abs=1e-6)
    assert r.reachable[0] == pytest.approx(_independent_range(pts), abs=1e-9)
    assert np.max(np.abs(np.diff(r.loss))) > 0.5
    # d_Ip at the optimum, from the disk of radius 0.6 around joint 2, against d of the full disk
    base = 0.3 * np.array([np.cos(3 * PI / 4), np.sin(3 * PI / 4)])
    d_ip = sum(0.6 - np.hypot(*(np.array(x) - base)) for x in pts)
    d = sum(0.9 - np.hypot(*x) for x in pts)
    assert r.loss_at_optimum == pytest.approx(1 - d_ip / d, abs=1e-12)
    assert D.reachability(arm21, (0,), [3 * PI / 4], pts) == pytest.approx(d_ip, abs=1e-12)
    assert D.full_reachability(arm21, pts) == pytest.approx(d, abs=1e-12)


def test_disk_centre_is_interior_not_boundary(arm21):
    """Inner radius 0 (l2 = l3): the workspace is a disk whose centre is reached with
    room all around: its distance to the boundary is the outer radius, not 0."""
    base = D.effective_chain(arm21, (0,), [0.4]).base
    assert D.boundary_distance(arm21, (0,), [0.4], base[None, :])[0] == pytest.approx(0.6)
    # joint 2 locked at 0: annulus 0.3 <= |x| <= 0.9 (l12 = 0.6, l3 = 0.3): base 0.3 outside
    assert D.boundary_distance(arm21, (1,), [0.0], [(0.0, 0.0)])[0] == pytest.approx(-0.3)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.1, 1.0), min_size=3, max_size=4), st.data())
def test_reachability_never_exceeds_the_full_arm(ls, data):
    """Law: W_Ip is a subset of W, so d_Ip <= d and 0 <= loss <= 1 (2.10), and
    V_Ip <= V (2.4)."""
    arm = arm_of(ls)
    p = data.draw(st.sets(st.integers(0, arm.n - 1), min_size=1, max_size=arm.n - 1))
    p = tuple(sorted(p))
    q = np.array(data.draw(st.lists(angle, min_size=len(p), max_size=len(p))))
    qa = np.array(data.draw(st.lists(angle, min_size=arm.n, max_size=arm.n)))
    qa[list(p)] = q
    x = arm.tip(qa)[None, :]                       # a point the locked arm reaches
    d_ip = D.boundary_distance(arm, p, q, x)[0]
    d = D.full_workspace(arm).signed_distance(x)[0]
    assert -1e-12 <= d_ip <= d + 1e-12
    assert 0.0 <= D.relative_workspace_loss(arm, p, q) <= 1.0 + 1e-12


# ----------------------------------------------------------------- Example 2.3
@settings(max_examples=60, deadline=None)
@given(lengths3, st.lists(angle, min_size=3, max_size=3))
def test_manipulability_closed_forms(ls, q):
    """(2.17) and (2.21)-(2.23) against w, w_Ip with the passive columns deleted, 1e-12."""
    l1, l2, l3 = ls
    arm = arm_of(ls)
    s2, s3, s23 = np.sin(q[1]), np.sin(q[2]), np.sin(q[1] + q[2])
    w = np.sqrt((l2 * l3 * s3) ** 2 + (l2 * l3 * s3 + l1 * l3 * s23) ** 2
                + (l1 * l2 * s2 + l1 * l3 * s23) ** 2)
    assert D.manipulability(arm, q) == pytest.approx(w, abs=1e-12)
    assert D.manipulability(arm, q, (0,)) == pytest.approx(abs(l2 * l3 * s3), abs=1e-12)
    assert D.manipulability(arm, q, (1,)) == pytest.approx(abs(l2 * l3 * s3 + l1 * l3 * s23),
                                                           abs=1e-12)
    assert D.manipulability(arm, q, (2,)) == pytest.approx(abs(l1 * l2 * s2 + l1 * l3 * s23),
                                                           abs=1e-12)


def test_manipulability_matches_the_model_jacobian():
    """w_Ip(q) = sqrt(det(J_Ip J_Ip^T)) with J from Arm.jacobian (2.12)-(2.13), 5 links."""
    rng = np.random.default_rng(3)
    arm = arm_of(rng.uniform(0.1, 0.5, 5))
    Q = rng.uniform(-PI, PI, (20, 5))
    for p in [(), (1,), (0, 3), (1, 2, 4)]:
        keep = [j for j in range(5) if j not in p]
        ref = [np.sqrt(np.linalg.det(arm.jacobian(q)[:, keep] @ arm.jacobian(q)[:, keep].T))
               for q in Q]
        assert D.manipulability_many(arm, Q, p) == pytest.approx(ref, abs=1e-10)


def test_example_2_3_joints_2_and_3_best_locked_at_zero(arm21):
    """Figure 2.8 / (2.24): q2* = 0 and q3* = 0 (the grid holds 0; 1e-9 rad). The averaged
    loss equals the mean over the same midpoint grid of the closed forms (2.17), (2.22),
    (2.23) (to 1e-12), and the 1 deg grid is within 1e-3 of a 0.25 deg one."""
    l = 0.3
    g = -PI + (np.arange(360) + 0.5) * 2 * PI / 360

    def closed(p, qp, grid):
        q2, q3 = (qp, grid) if p == 1 else (grid, qp)
        s2, s3, s23 = np.sin(q2), np.sin(q3), np.sin(q2 + q3)
        w = l * l * np.sqrt(s3 ** 2 + (s3 + s23) ** 2 + (s2 + s23) ** 2)
        wp = l * l * np.abs(s3 + s23) if p == 1 else l * l * np.abs(s2 + s23)
        return np.mean(1 - wp / w)

    for p in (1, 2):
        r = D.optimal_lock(arm21, (p,), "manipulability")
        assert r.average_grid == 360
        assert r.optimal_lock[0] == pytest.approx(0.0, abs=1e-9)
        assert r.loss_at_optimum == pytest.approx(closed(p, 0.0, g), abs=1e-12)
        for qp in (-2.0, 0.7, 2.9):
            assert D.averaged_manipulability_loss(arm21, (p,), [qp]) == pytest.approx(
                closed(p, qp, g), abs=1e-12)
        fine = D.averaged_manipulability_loss(arm21, (p,), [0.7], points_per_joint=1440)
        assert fine == pytest.approx(closed(p, 0.7, g), abs=1e-3)


def test_example_2_3_joint_1_loss_does_not_depend_on_q1(arm21):
    """w_1 = |l2 l3 s3| and w do not depend on q1 (Figure 2.7): pointwise (2.14) at random
    configurations with q1 varied is the same to 1e-12, so the average is flat."""
    rng = np.random.default_rng(5)
    for q23 in rng.uniform(-3.0, 3.0, (10, 2)):
        losses = [D.relative_manipulability_loss(arm21, [q1, *q23], (0,))
                  for q1 in rng.uniform(-PI, PI, 6)]
        assert np.ptp(losses) < 1e-12
    r = D.optimal_lock(arm21, (0,), "manipulability")
    assert r.indifferent
    # the same average from scratch, over q2, q3 (q1 random), 90 x 90 midpoint grid
    g = -PI + (np.arange(90) + 0.5) * 2 * PI / 90
    Q = np.stack(np.meshgrid(rng.uniform(-PI, PI, 1), g, g, indexing="ij"), -1).reshape(-1, 3)
    ref = np.mean(1 - D.manipulability_many(arm21, Q, (0,)) / D.manipulability_many(arm21, Q))
    assert D.averaged_manipulability_loss(arm21, (0,), [1.3], points_per_joint=90) == \
        pytest.approx(ref, abs=1e-12)


def test_singular_configurations_are_left_out_of_the_average():
    """Joint 2 locked at 0 and a grid over q3 in [-90, 90] deg whose middle point is
    q3 = 0: the stretched arm, w = 0. That configuration is left out of (2.3): the result
    is the mean of the closed forms (2.17), (2.22) over the other 180 points (1e-12)."""
    arm = arm_of([0.3, 0.3, 0.3], limits=((-PI, PI), (-PI, PI), (-PI / 2, PI / 2)))
    # midpoints of [-pi/2, pi/2] with an odd count hold q3 = 0; q2 locked at 0: w = 0 there
    loss = D.averaged_manipulability_loss(arm, (1,), [0.0], points_per_joint=181)
    assert np.isfinite(loss)
    g = -PI / 2 + (np.arange(181) + 0.5) * PI / 181
    g = g[np.abs(g) > 1e-9]
    s3, s23 = np.sin(g), np.sin(g)
    ref = np.mean(1 - np.abs(s3 + s23) / np.sqrt(s3 ** 2 + (s3 + s23) ** 2 + s23 ** 2))
    assert loss == pytest.approx(ref, abs=1e-12)


# -------------------------------------------------------------- joint limits
def _tips(arm: Arm, Q: np.ndarray) -> np.ndarray:
    phi = np.cumsum(Q, axis=1)
    return np.stack([(arm.lengths * np.cos(phi)).sum(1), (arm.lengths * np.sin(phi)).sum(1)], 1)


def _occupancy_area(tips: np.ndarray, h: float) -> float:
    """Monte Carlo-like estimate: pixels of side h hit by the tip, Richardson-extrapolated
    from h and h/2 (the boundary overcount is linear in h)."""
    def area(step: float) -> float:
        ij = np.floor(tips / step).astype(np.int64)
        return np.unique(ij[:, 0] * 1_000_003 + ij[:, 1]).size * step * step
    return 2 * area(h / 2) - area(h)


@pytest.mark.parametrize("p, q", [((1,), 0.5), ((2,), -1.2)])
def test_limited_workspace_area_against_tip_occupancy(uarm3, p, q):
    """UARM (+-120 deg): V_Ip from the exact two-segment quadrature against the area the
    tip covers over a 1500 x 1500 grid of the active joints' box (4 / 2 mm pixels,
    extrapolated); 0.5 %."""
    active = [j for j in range(3) if j not in p]
    lim = uarm3.joint_limits()
    axes = np.meshgrid(*[np.linspace(lim[j, 0], lim[j, 1], 1500) for j in active], indexing="ij")
    Q = np.full((axes[0].size, 3), q)
    for j, a in zip(active, axes, strict=True):
        Q[:, j] = a.ravel()
    estimate = _occupancy_area(_tips(uarm3, Q), 0.004)
    assert D.workspace_area(uarm3, p, [q]) == pytest.approx(estimate, rel=5e-3)
    assert "two-segment" in D.workspace(uarm3, p, [q]).method


def test_limited_full_workspace_raster_against_tip_occupancy(uarm3):
    """The 3-link UARM's V from the 400 x 1440 polar raster against the tip occupancy of
    a 150^3 joint grid (8 / 4 mm pixels, extrapolated); 1 %."""
    g = np.linspace(-120 * DEG, 120 * DEG, 150)
    Q = np.stack([x.ravel() for x in np.meshgrid(g, g, g, indexing="ij")], 1)
    estimate = _occupancy_area(_tips(uarm3, Q), 0.008)
    assert D.full_workspace(uarm3).kind == "raster"
    assert D.full_workspace_area(uarm3) == pytest.approx(estimate, rel=1e-2)


def test_nearly_free_limits_approach_the_closed_form():
    """Limits of +-(pi - 1e-4) take the numerical paths (two-segment exact, raster); the
    results approach the free closed forms: area to 1e-3 (two segments) and 1 % (raster),
    boundary distances to 1e-3 m."""
    free = arm_of([0.4, 0.3, 0.25])
    lim = arm_of([0.4, 0.3, 0.25], limits=((-PI + 1e-4, PI - 1e-4),) * 3)
    pts = np.array([(0.2, 0.1), (-0.3, 0.5), (0.6, -0.2)])
    for p, q in [((0,), [0.3]), ((1,), [1.1]), ((2,), [-2.0])]:
        assert D.workspace(lim, p, q).kind == "two-segment"
        assert D.workspace_area(lim, p, q) == pytest.approx(D.workspace_area(free, p, q),
                                                            rel=1e-3)
        assert D.boundary_distance(lim, p, q, pts) == pytest.approx(
            D.boundary_distance(free, p, q, pts), abs=1e-3)
    assert D.full_workspace_area(lim) == pytest.approx(D.full_workspace_area(free), rel=1e-2)


def test_two_segment_distance_against_a_fine_membership_grid():
    """Boundary distances of a limited two-segment chain against a Euclidean distance
    transform of its workspace drawn from tip samples on a 0.5 mm grid; within 2 mm."""
    from scipy.ndimage import binary_closing, distance_transform_edt

    chain = EffectiveChain(np.zeros(2), np.array([0.3, 0.25]), np.array([-2.0, -2.0]),
                           np.array([4.0, 4.0]))
    ws = Workspace(chain)
    u = np.linspace(-2.0, 2.0, 3000)
    U0, U1 = (x.ravel() for x in np.meshgrid(u, u, indexing="ij"))
    tip = (0.3 * np.stack([np.cos(U0), np.sin(U0)], 1)
           + 0.25 * np.stack([np.cos(U0 + U1), np.sin(U0 + U1)], 1))
    h, half = 0.0005, 0.57
    ij = np.floor((tip + half) / h).astype(int)
    occupied = np.zeros((int(2 * half / h) + 1,) * 2, dtype=bool)
    occupied[ij[:, 0], ij[:, 1]] = True
    occupied = binary_closing(occupied, iterations=2)
    d_in, d_out = distance_transform_edt(occupied) * h, distance_transform_edt(~occupied) * h
    rng = np.random.default_rng(7)
    cells = rng.integers(200, occupied.shape[0] - 200, (400, 2))
    pts = (cells + 0.5) * h - half
    ref = np.where(occupied[cells[:, 0], cells[:, 1]], d_in[cells[:, 0], cells[:, 1]],
                   -d_out[cells[:, 0], cells[:, 1]])
    assert ws.signed_distance(pts) == pytest.approx(ref, abs=2e-3)


def test_raster_distance_against_tip_occupancy(uarm3):
    """The 3-link UARM's boundary distances from the polar raster (3 limited joints)
    against a distance transform of the pixels (3 mm) its tip covers over a 150^3 joint
    grid; within 6 mm (one pixel plus one raster cell, 1.8 x 3.2 mm at the rim)."""
    from scipy.ndimage import binary_closing, distance_transform_edt

    g = np.linspace(-120 * DEG, 120 * DEG, 150)
    Q = np.stack([x.ravel() for x in np.meshgrid(g, g, g, indexing="ij")], 1)
    h, half = 0.003, 0.75
    ij = np.floor((_tips(uarm3, Q) + half) / h).astype(int)
    occupied = np.zeros((int(2 * half / h) + 1,) * 2, dtype=bool)
    occupied[ij[:, 0], ij[:, 1]] = True
    occupied = binary_closing(occupied, iterations=3)
    d_in, d_out = distance_transform_edt(occupied) * h, distance_transform_edt(~occupied) * h
    cells = np.random.default_rng(7).integers(40, occupied.shape[0] - 40, (300, 2))
    pts = (cells + 0.5) * h - half
    ref = np.where(occupied[cells[:, 0], cells[:, 1]], d_in[cells[:, 0], cells[:, 1]],
                   -d_out[cells[:, 0], cells[:, 1]])
    assert D.full_workspace(uarm3).signed_distance(pts) == pytest.approx(ref, abs=6e-3)


def test_uarm_reachability_search_stays_inside_the_joint_limits(uarm3):
    """The locking search covers only [-120, 120] deg, and the reachable ranges found
    reach the points (their midpoints) and stop reaching them just outside."""
    pts = [(0.3, 0.3), (0.2, -0.1)]
    r = D.optimal_lock(uarm3, (1,), "reachability", pts)
    assert r.grid[0][0] == pytest.approx(-120 * DEG) and r.grid[0][-1] == pytest.approx(120 * DEG)
    assert -120 * DEG <= r.optimal_lock[0] <= 120 * DEG
    for lo, hi in r.reachable:
        assert np.all(D.boundary_distance(uarm3, (1,), [(lo + hi) / 2], pts) > 0)
        for edge, step in ((lo, -1e-4), (hi, 1e-4)):
            if -120 * DEG < edge + step < 120 * DEG:
                assert np.min(D.boundary_distance(uarm3, (1,), [edge + step], pts)) < 0
    with pytest.raises(D.DexterityError, match=r"joint 2 locked at 150 deg, outside its limits"):
        D.workspace_area(uarm3, (1,), [150 * DEG])


# ------------------------------------------------------- several passive joints
def test_two_passive_joints_grid_and_refinement():
    """4 links, joints 2 and 3 passive: the workspace is largest stretched, (0, 0)
    (segments l1 + l2 + l3 and l4); loss 1 - 4 l123 l4 / (sum l)^2."""
    arm = arm_of([0.3, 0.2, 0.25, 0.15])
    r = D.optimal_lock(arm, (2, 1), "workspace")
    assert r.passive == (1, 2)
    assert r.optimal_lock == pytest.approx([0.0, 0.0], abs=1e-9)
    assert r.loss.shape == (121, 121)
    assert r.loss_at_optimum == pytest.approx(1 - 4 * 0.75 * 0.15 / 0.9 ** 2, rel=1e-12)


def test_three_passive_joints_multistart_beats_a_brute_force_grid():
    """5 links, joints 2-4 passive with limits [0.3, 2.5] rad: the multi-start optimiser
    is at least as good as a 25^3 brute-force grid of the closed form, within the limits."""
    lim = ((-PI, PI), (0.3, 2.5), (0.3, 2.5), (0.3, 2.5), (-PI, PI))
    arm = arm_of([0.3, 0.25, 0.2, 0.2, 0.15], limits=lim)
    r = D.optimal_lock(arm, (1, 2, 3), "workspace")
    assert r.grid == () and r.loss is None
    g = np.linspace(0.3, 2.5, 25)
    Q = np.stack([x.ravel() for x in np.meshgrid(g, g, g, indexing="ij")], 1)
    phi = np.cumsum(Q, axis=1)
    z = 0.3 + (np.array([0.25, 0.2, 0.2]) * np.exp(1j * phi)).sum(1)
    brute = 1 - 4 * np.abs(z) * 0.15 / 1.1 ** 2
    assert r.loss_at_optimum <= brute.min() + 1e-9
    assert np.all(r.optimal_lock >= 0.3 - 1e-12) and np.all(r.optimal_lock <= 2.5 + 1e-12)


# --------------------------------------------------------------- error paths
def test_passive_errors(arm21):
    with pytest.raises(D.DexterityError, match=r"no passive joint given; give 1\.\.2"):
        D.workspace_area(arm21, (), [])
    with pytest.raises(D.DexterityError, match=r"all 3 joints are passive"):
        D.workspace_area(arm21, (0, 1, 2), [0, 0, 0])
    with pytest.raises(D.DexterityError, match=r"joint index 3 out of range; 0-based .*0\.\.2"):
        D.optimal_lock(arm21, (3,), "workspace")
    with pytest.raises(D.DexterityError, match=r"lists a joint twice"):
        D.workspace_area(arm21, (1, 1), [0, 0])
    with pytest.raises(D.DexterityError, match=r"q_lock: 2 angle\(s\) for 1 passive joint"):
        D.workspace_area(arm21, (1,), [0.0, 0.1])
    with pytest.raises(D.DexterityError, match=r"q_lock: .* must be finite"):
        D.relative_workspace_loss(arm21, (1,), [np.nan])


def test_measure_and_grid_errors(arm21):
    with pytest.raises(D.DexterityError, match=r"measure: 'volume'; allowed: workspace, "):
        D.optimal_lock(arm21, (1,), "volume")
    with pytest.raises(D.DexterityError, match=r"points are used only with measure='reach"):
        D.optimal_lock(arm21, (1,), "workspace", points=[(0.1, 0.1)])
    with pytest.raises(D.DexterityError, match=r"grid: 1 angles per passive joint"):
        D.optimal_lock(arm21, (1,), "workspace", grid=1)
    with pytest.raises(D.DexterityError, match=r"q_locks: shape \(3, 2\); expected \(K, 1\)"):
        D.lock_losses(arm21, (1,), "workspace", np.zeros((3, 2)))
    with pytest.raises(D.DexterityError, match=r"q: shape \(2,\); expected \(3,\)"):
        D.manipulability(arm21, [0.0, 0.0])
    with pytest.raises(D.DexterityError, match=r"singular configuration of the full arm"):
        D.relative_manipulability_loss(arm21, [0.3, 0.0, 0.0], (1,))


def test_reachability_errors(arm21):
    with pytest.raises(D.DexterityError, match=r"points: reachability needs the Cartesian"):
        D.optimal_lock(arm21, (0,), "reachability")
    with pytest.raises(D.DexterityError, match=r"points: no points given"):
        D.reachability(arm21, (0,), [0.0], np.zeros((0, 2)))
    with pytest.raises(D.DexterityError, match=r"points: shape \(2, 3\); expected \(P, 2\)"):
        D.reachability(arm21, (0,), [0.0], np.zeros((2, 3)))
    with pytest.raises(D.DexterityError,
                       match=r"point\(s\) 2 \(0\.95, 0\) m outside the full arm's workspace"):
        D.reachable_ranges(arm21, (1,), [(0.1, 0.1), (0.95, 0.0)])
    with pytest.raises(D.DexterityError, match=r"on the full arm's workspace boundary \(d = 0"):
        D.relative_reachability_loss(arm21, (0,), [0.0], [(0.9, 0.0)])
    with pytest.raises(D.DexterityError, match=r"ranges are for one passive joint"):
        D.reachable_ranges(arm21, (1, 2), [(0.1, 0.1)])


def test_not_fault_tolerant_names_the_points_never_reached_together(arm21):
    """Section 2.3: points that no single locking angle reaches together make the arm
    non-fault-tolerant. Joint 3 passive: the annulus |0.3 - l23| <= |x| <= 0.3 + l23 holds
    (0.5, 0.5) only if l23 >= 0.407, i.e. R_i >= 0.107 > |(0.1, 0)|; (0.4, 0.1) goes with
    either, so the pair named is points 1 and 2."""
    with pytest.raises(D.NotFaultTolerantError, match=r"points 1 \(0\.5, 0\.5\), 2 \(0\.1, 0\) m "
                       r"are each reachable, but no locking angle .* reaches both") as info:
        D.reachable_ranges(arm21, (2,), [(0.5, 0.5), (0.1, 0.0), (0.4, 0.1)])
    assert info.value.points == (0, 1)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(0.1, 1.0), min_size=3, max_size=3), st.integers(0, 2),
       st.lists(angle, min_size=3, max_size=3))
def test_a_single_point_of_the_full_workspace_is_always_reachable(ls, p, q):
    """Law: the full arm reaches X at some q, so locking joint p at q_p reaches X too;
    the reachable ranges are never empty and contain q_p (to the 0.5 deg scan)."""
    arm = arm_of(ls)
    x = arm.tip(q)
    assume(D.full_workspace(arm).signed_distance(x[None, :])[0] > 1e-9)   # d = 0: (2.10) undefined
    ranges = D.reachable_ranges(arm, (p,), [x])
    assert any(lo - 1e-9 <= q[p] <= hi + 1e-9 for lo, hi in ranges)


def test_plot_errors(arm21, tmp_path):
    r = D.optimal_lock(arm21, (1,), "workspace")
    with pytest.raises(D.DexterityError, match=r"plot_reachability draws a reachability result"):
        F.plot_reachability(r, tmp_path / "x.png")
    r5 = D.optimal_lock(arm_of([0.3] * 5), (1, 2, 3), "workspace", starts=2)
    with pytest.raises(D.DexterityError, match=r"3 passive joints were searched without a grid"):
        F.plot_result(arm21, r5, tmp_path / "y.png")


# ------------------------------------------------------------------- figures
def test_figures_write_pngs(arm21, tmp_path):
    """Figures 2.2, 2.4, 2.5, 2.8 and plot_result write PNG files with the results above."""
    paths = {k: tmp_path / f"{k}.png" for k in ("2_2", "2_4", "2_5", "2_8", "r")}
    res22 = F.figure_2_2(arm21, paths["2_2"])
    assert [r.indifferent for r in res22] == [True, False, False]
    assert F.figure_2_4(arm21, paths["2_4"]).optimal_lock[0] == pytest.approx(PI / 4, abs=1e-6)
    assert F.figure_2_5(arm21, paths["2_5"]).optimal_lock[0] == pytest.approx(3 * PI / 4,
                                                                              abs=1e-6)
    assert [r.optimal_lock[0] for r in F.figure_2_8(arm21, paths["2_8"])] == \
        pytest.approx([0.0, 0.0], abs=1e-9)
    F.plot_result(arm21, D.optimal_lock(arm_of([0.3, 0.2, 0.25, 0.15]), (1, 2), "workspace",
                                        grid=31), paths["r"])
    for path in paths.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
