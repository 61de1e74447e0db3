"""Coupling indices (section 3.3) against Tables 3.2/3.3, closed forms and independent algebra."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from uarm_ros.analysis.coupling import (
    G_ua,
    W_ua,
    W_uu,
    check_subsets,
    coupling_index,
    coupling_stats,
    example_3_3_arm,
    global_index_sweep,
    index_at,
    rho_alpha,
    rho_tau,
    singular_value_product,
)
from uarm_ros.model import Arm, JointRolesError, Link

ARMS = Path(__file__).resolve().parents[2] / "config" / "arms"
TABLE_3_1 = Arm.from_yaml(str(ARMS / "table3_1.yaml"))

# Example 3.2, Tables 3.2 and 3.3 (0-based active, unlocked; max, min, avg, std; global).
TABLE_3_2 = {
    ((0, 1), (2,)): (2.2088, 0.6860, 1.4137, 0.4060),
    ((0, 2), (1,)): (1.4776, 0.6807, 1.0581, 0.2740),
    ((1, 2), (0,)): (0.7454, 0.4619, 0.5682, 0.0712),
}
TABLE_3_3 = {((0, 1), (2,)): 2.2106, ((0, 2), (1,)): 1.2200, ((1, 2), (0,)): 0.3300}
PRINTED = 0.5e-4 + 1e-12    # "to the printed digits": half a unit in the 4th decimal


def random_arm(rng: np.random.Generator, n: int) -> Arm:
    links = []
    for _ in range(n):
        length = rng.uniform(0.1, 1.0)
        links.append(Link(mass=rng.uniform(0.2, 3.0), inertia=rng.uniform(0.001, 0.2),
                          length=length, com=rng.uniform(0.0, length)))
    return Arm(links=tuple(links))


@st.composite
def arm_and_sets(draw, n_min: int = 2, n_max: int = 6):
    """A random arm, a configuration, and active/unlocked sets with n_u <= n_a
    (every other joint held/locked)."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(n_min, n_max))
    perm = [int(i) for i in rng.permutation(n)]
    n_a = draw(st.integers(1, n - 1))
    n_u = draw(st.integers(1, min(n_a, n - n_a)))
    return (random_arm(rng, n), rng.uniform(-np.pi, np.pi, n),
            tuple(sorted(perm[:n_a])), tuple(sorted(perm[n_a:n_a + n_u])))


# -------------------------------------------------------------- Table 3.2 / 3.3
@pytest.mark.parametrize("sets", list(TABLE_3_2))
def test_max_and_min_match_table_3_2_on_a_1_deg_grid(sets):
    """Table 3.2's max/min to +-0.0005 on the default grid (360 points per joint, 1 deg),
    and the grid extreme is within 0.0005 of the true extreme found by a local optimiser
    started from it (so the grid is fine enough)."""
    active, unlocked = sets
    s = coupling_stats(TABLE_3_1, active, unlocked)
    t_max, t_min = TABLE_3_2[sets][:2]
    assert s.grid == 360 and s.values.shape == (360, 360)
    assert s.max == pytest.approx(t_max, abs=5e-4)
    assert s.min == pytest.approx(t_min, abs=5e-4)
    for sign, q0, grid_value, printed in ((-1, s.q_max, s.max, t_max), (1, s.q_min, s.min, t_min)):
        def f(x, sign=sign):
            return sign * rho_alpha(TABLE_3_1, [0.0, *x], active, unlocked)
        res = minimize(f, np.asarray(q0[1:]), method="Nelder-Mead",
                       options={"xatol": 1e-7, "fatol": 1e-12})
        refined = sign * res.fun
        assert sign * (refined - grid_value) <= 1e-12      # the optimiser only improves
        assert abs(refined - grid_value) < 5e-4
        assert abs(refined - printed) < 5e-4


@pytest.mark.parametrize("sets", list(TABLE_3_2))
def test_dissertation_rule_on_a_10_deg_grid_reproduces_table_3_2(sets):
    """Table 3.2's avg/std depend on the grid: the printed numbers are those of
    q2, q3 in -180:10:180 deg (37 points, both ends), plain mean and sample std (N-1),
    all four to the printed digits."""
    s = coupling_stats(TABLE_3_1, *sets, grid=37, rule="dissertation")
    got = (s.max, s.min, s.avg, s.std)
    np.testing.assert_allclose(got, TABLE_3_2[sets], rtol=0, atol=PRINTED)


@pytest.mark.parametrize("sets", list(TABLE_3_3))
def test_dissertation_rule_on_a_1_deg_grid_reproduces_table_3_3(sets):
    """Table 3.3's global index (3.28) is the Riemann sum over -180:1:180 deg (361 points
    both ends, the +-180 edge counted twice) divided by (2 pi)^2: to the printed digits."""
    s = coupling_stats(TABLE_3_1, *sets, grid=361, rule="dissertation")
    assert s.global_index == pytest.approx(TABLE_3_3[sets], abs=PRINTED)


@pytest.mark.parametrize("sets", list(TABLE_3_2))
def test_default_rule_gives_the_integral_and_stays_near_the_printed_tables(sets):
    """The default (periodic trapezoid) rule converges spectrally: 60 and 360 points agree to
    1e-9, so it is the integral of (3.28); it differs from the printed Table 3.2/3.3 numbers
    (grid artefacts of the text) by less than 0.015 (avg), 0.0025 (std), 0.009 (global)."""
    fine = coupling_stats(TABLE_3_1, *sets)
    coarse = coupling_stats(TABLE_3_1, *sets, grid=60)
    for f in ("avg", "std", "global_index"):
        assert getattr(coarse, f) == pytest.approx(getattr(fine, f), abs=1e-9)
    _, _, t_avg, t_std = TABLE_3_2[sets]
    assert abs(fine.avg - t_avg) < 0.015
    assert abs(fine.std - t_std) < 0.0025
    assert abs(fine.global_index - TABLE_3_3[sets]) < 0.009
    # global index = mean of rho^2 = avg^2 + std^2 (population moments, same weights)
    assert fine.global_index == pytest.approx(fine.avg**2 + fine.std**2, rel=1e-12)


def test_case_1_equals_the_rows_of_3_30_that_carry_no_typo():
    """Example 3.2 case 1 (I_a = {1,2}, I_p = {3}): rho_alpha = |(M31, M32)| / M33 with
    M13, M23, M33 from (3.30) (those rows print correctly; M12 has the typo)."""
    m3, I3, l1, l2, lc3 = 1.0, 0.1, 0.3, 0.3, 0.15
    for q2, q3 in np.random.default_rng(7).uniform(-np.pi, np.pi, (50, 2)):
        M13 = m3 * (lc3**2 + l1 * lc3 * np.cos(q2 + q3) + l2 * lc3 * np.cos(q3)) + I3
        M23 = m3 * (lc3**2 + l2 * lc3 * np.cos(q3)) + I3
        M33 = m3 * lc3**2 + I3
        expected = np.hypot(M13, M23) / M33
        assert rho_alpha(TABLE_3_1, [0.4, q2, q3], (0, 1), (2,)) == pytest.approx(
            expected, rel=1e-12)


def test_index_does_not_depend_on_q1():
    """The statistics grid only q2..qn because M (hence G_ua, W_ua) does not depend on q1."""
    rng = np.random.default_rng(3)
    arm = random_arm(rng, 4)
    q = rng.uniform(-np.pi, np.pi, 4)
    for kind in ("acceleration", "torque"):
        base = index_at(arm, q, (0, 1), (2, 3), kind)
        for q1 in np.linspace(-np.pi, np.pi, 7):
            assert index_at(arm, [q1, *q[1:]], (0, 1), (2, 3), kind) == pytest.approx(
                base, rel=1e-12)


# ------------------------------------------------------------ closed forms
@settings(max_examples=60, deadline=None)
@given(m2=st.floats(0.1, 5), I2=st.floats(0.001, 1), l1=st.floats(0.1, 2),
       frac=st.floats(0.0, 1.0), q=st.tuples(st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi)))
def test_G_ua_equals_closed_form_3_26_for_two_links(m2, I2, l1, frac, q):
    """(3.26): G_ua = -[1 + m2 l1 lc2 c2 / (m2 lc2^2 + I2)] (joint 1 active, 2 passive)."""
    lc2 = frac * 0.8
    arm = Arm(links=(Link(1.0, 0.05, l1, 0.5 * l1), Link(m2, I2, 0.8, lc2)))
    expected = -(1 + m2 * l1 * lc2 * np.cos(q[1]) / (m2 * lc2**2 + I2))
    G = G_ua(arm.inertia(q), (0,), (1,))
    assert G.shape == (1, 1)
    assert G[0, 0] == pytest.approx(expected, rel=1e-10, abs=1e-12)
    assert rho_alpha(arm, q, (0,), (1,)) == pytest.approx(abs(expected), rel=1e-10, abs=1e-12)


def test_example_3_3_sweep_follows_closed_form_3_31_with_maximum_2_250_at_0_316():
    """Example 3.3: rho_alpha^g(lc2) = (1 + 70 lc2^2 + 100 lc2^4) / (1 + 20 lc2^2 + 100 lc2^4)
    (3.31), written here from the text, to 1e-9 (the periodic rule integrates the trig
    polynomial exactly); the maximum 2.250 at lc2 = 0.316 m (to the printed digits)."""
    values = np.round(np.arange(0.0, 1.0 + 1e-9, 0.001), 3)
    sweep = global_index_sweep(example_3_3_arm, values, (0,), (1,), grid=8)
    x = values**2
    closed = (1 + 70 * x + 100 * x**2) / (1 + 20 * x + 100 * x**2)
    np.testing.assert_allclose(sweep.global_index, closed, rtol=0, atol=1e-9)
    assert sweep.best_value == pytest.approx(0.316, abs=5e-4)
    assert sweep.best_global_index == pytest.approx(2.250, abs=5e-4)


def test_example_3_3_arm_matches_its_config_file():
    """example_3_3_arm() and config/arms/example3_3.yaml describe the same arm."""
    assert example_3_3_arm().links == Arm.from_yaml(str(ARMS / "example3_3.yaml")).links


# ---------------------------------------------------- independent algebra
@settings(max_examples=80, deadline=None)
@given(arm_and_sets())
def test_W_ua_and_W_uu_are_blocks_of_the_inverse_of_the_subsystem_inertia(case):
    """(3.34)-(3.35) against an independent computation: with held joints removed,
    W_uu = (M_S^-1)_uu and W_ua = (M_S^-1)_ua; rho_tau is then the product of the
    singular values of that block (numpy SVD)."""
    arm, q, active, unlocked = case
    M = arm.inertia(q)
    S = sorted(active + unlocked)
    inv = np.linalg.inv(M[np.ix_(S, S)])
    pos = {j: k for k, j in enumerate(S)}
    iu = [pos[j] for j in unlocked]
    ia = [pos[j] for j in active]
    np.testing.assert_allclose(W_uu(M, active, unlocked), inv[np.ix_(iu, iu)],
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(W_ua(M, active, unlocked), inv[np.ix_(iu, ia)],
                               rtol=1e-9, atol=1e-9)
    expected = np.prod(np.linalg.svd(inv[np.ix_(iu, ia)], compute_uv=False))
    assert rho_tau(arm, q, active, unlocked) == pytest.approx(expected, rel=1e-8, abs=1e-12)


@settings(max_examples=80, deadline=None)
@given(arm_and_sets())
def test_G_ua_solves_the_constraint_3_5_and_rho_alpha_is_the_singular_value_product(case):
    """G_ua maps qdd_a to the qdd_u that satisfies M_ua qdd_a + M_uu qdd_u = 0 (3.5, b = 0),
    and rho_alpha is the product of its n_u singular values (3.27, numpy SVD)."""
    arm, q, active, unlocked = case
    M = arm.inertia(q)
    G = G_ua(M, active, unlocked)
    qdd_a = np.random.default_rng(0).normal(size=len(active))
    residual = M[np.ix_(unlocked, active)] @ qdd_a + M[np.ix_(unlocked, unlocked)] @ (G @ qdd_a)
    np.testing.assert_allclose(residual, 0.0, atol=1e-10)
    expected = np.prod(np.linalg.svd(G, compute_uv=False))
    assert rho_alpha(arm, q, active, unlocked) == pytest.approx(expected, rel=1e-9, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(arm_and_sets(n_min=3))
def test_rank_of_W_ua_equals_rank_of_M_ua_4_13(case):
    """(4.13) at random configurations and, for a 2-link arm, at the configuration where
    M_ua = 0 (the bracket of (3.26) vanishes)."""
    arm, q, active, unlocked = case
    M = arm.inertia(q)
    M_ua = M[np.ix_(unlocked, active)]
    assert np.linalg.matrix_rank(W_ua(M, active, unlocked)) == np.linalg.matrix_rank(M_ua)


def test_rank_of_W_ua_drops_with_M_ua_where_3_26_vanishes():
    arm = example_3_3_arm(0.5)      # M_21 = 0 where cos q2 = -(m2 lc2^2 + I2)/(m2 l1 lc2)
    q = [0.0, np.arccos(-(0.25 + 0.1) / 0.5)]
    M = arm.inertia(q)
    assert abs(M[1, 0]) < 1e-15
    # numerical rank relative to the size of M (resp. M^-1): a 1 x 1 block has no scale of its own
    tol_M = 1e-9 * np.linalg.norm(M, 2)
    tol_W = 1e-9 * np.linalg.norm(np.linalg.inv(M), 2)
    assert np.linalg.matrix_rank(M[1:, :1], tol=tol_M) == 0
    assert np.linalg.matrix_rank(W_ua(M, (0,), (1,)), tol=tol_W) == 0
    q_ok = [0.0, q[1] + 0.1]
    M = arm.inertia(q_ok)
    assert np.linalg.matrix_rank(M[1:, :1], tol=tol_M) == 1
    assert np.linalg.matrix_rank(W_ua(M, (0,), (1,)), tol=tol_W) == 1
    assert rho_tau(arm, q, (0,), (1,)) < 1e-14
    assert rho_alpha(arm, q, (0,), (1,)) < 1e-14


def test_subsets_of_active_and_unlocked_joints_follow_section_3_3_1():
    """The index between a subset of the active joints keeps only their columns of G_ua;
    between active joint a_i and passive joint p_j it is |G_ua(i, j)| (section 3.3.1)."""
    rng = np.random.default_rng(11)
    arm = random_arm(rng, 4)
    M = arm.inertia(rng.uniform(-np.pi, np.pi, 4))
    full = G_ua(M, (0, 1, 2), (3,))
    np.testing.assert_allclose(G_ua(M, (1, 2), (3,)), full[:, [1, 2]], rtol=1e-12)
    for i in (0, 1, 2):
        assert float(coupling_index(M, (i,), (3,))) == pytest.approx(abs(full[0, i]),
                                                                     rel=1e-12)


def test_locked_joints_are_eliminated():
    """A locked passive joint drops out: the index on the n-link arm with joint 3 locked
    equals the index of the sub-matrix of M without joint 3."""
    rng = np.random.default_rng(5)
    arm = random_arm(rng, 3)
    q = rng.uniform(-np.pi, np.pi, 3)
    M = arm.inertia(q)
    sub = M[np.ix_([0, 1], [0, 1])]
    for kind in ("acceleration", "torque"):
        assert index_at(arm, q, (0,), (1,), kind) == pytest.approx(
            float(coupling_index(sub, (0,), (1,), kind)), rel=1e-12)


# ---------------------------------------------------------- stacks vs single
def test_stacked_and_single_matrix_paths_agree():
    rng = np.random.default_rng(2)
    arm = random_arm(rng, 5)
    Q = rng.uniform(-np.pi, np.pi, (40, 5))
    Ms = arm.inertia_many(Q)
    for active, unlocked in (((0, 2), (1, 3)), ((0, 1, 4), (2,)), ((1, 2, 3), (0, 4))):
        for f in (G_ua, W_ua, W_uu):
            stacked = f(Ms, active, unlocked)
            single = np.stack([f(M, active, unlocked) for M in Ms])
            np.testing.assert_allclose(stacked, single, rtol=1e-12, atol=1e-14)
        for kind in ("acceleration", "torque"):
            stacked = coupling_index(Ms.reshape(8, 5, 5, 5), active, unlocked, kind)
            assert stacked.shape == (8, 5)
            single = [index_at(arm, q, active, unlocked, kind) for q in Q]
            np.testing.assert_allclose(stacked.ravel(), single, rtol=1e-12)


def test_singular_value_product_shortcuts_equal_the_svd():
    rng = np.random.default_rng(4)
    for shape in ((6, 1, 3), (6, 3, 1), (6, 3, 3), (6, 2, 4)):
        X = rng.normal(size=shape)
        expected = np.prod(np.linalg.svd(X, compute_uv=False), axis=-1)
        np.testing.assert_allclose(singular_value_product(X), expected, rtol=1e-12)


def test_grid_values_equal_pointwise_indices_and_limits_are_honoured():
    """Each grid value is the index at its configuration; a limited region (uarm3, +-120 deg)
    is sampled with both ends; a periodic one without repeating +180 = -180."""
    arm = Arm.from_yaml(str(ARMS / "uarm3.yaml"))
    s = coupling_stats(arm, (0,), (1,), "torque", grid=25)
    np.testing.assert_allclose(s.axes[0][[0, -1]], np.deg2rad([-120, 120]))
    for i, j in ((0, 0), (3, 17), (24, 24), (12, 5)):
        q = [0.0, s.axes[0][i], s.axes[1][j]]
        assert s.values[i, j] == pytest.approx(rho_tau(arm, q, (0,), (1,)), rel=1e-12)
    p = coupling_stats(TABLE_3_1, (0, 1), (2,), grid=8)
    np.testing.assert_allclose(np.rad2deg(p.axes[0]), np.arange(-180, 180, 45))
    assert s.q_max.shape == (3,) and s.values[np.unravel_index(s.values.argmax(),
                                                              s.values.shape)] == s.max
    with pytest.raises(ValueError, match="read-only"):
        s.values[0, 0] = 1.0


def test_limited_region_uses_trapezoid_weights():
    """On a limited interval the default rule is the trapezoid rule: for a 2-link arm the mean
    of rho_alpha^2 = (1 + k c2)^2 over [-60, 60] deg is 1 + 2k sin(a)/a + k^2 (1/2 +
    sin(2a)/(4a)) with a = pi/3, k = m2 l1 lc2 / (m2 lc2^2 + I2); the error falls as h^2
    (trapezoid), 4x per halving of h, and is < 2e-5 with 401 points."""
    arm = example_3_3_arm(0.4)
    a = np.pi / 3
    k = 1.0 * 1.0 * 0.4 / (0.16 + 0.1)
    expected = 1 + 2 * k * np.sin(a) / a + k**2 * (0.5 + np.sin(2 * a) / (4 * a))
    limits = np.array([[-a, a], [-a, a]])
    err = {}
    for grid in (201, 401):
        s = coupling_stats(arm, (0,), (1,), grid=grid, limits=limits)
        err[grid] = s.global_index - expected
    assert abs(err[401]) < 2e-5
    assert err[201] / err[401] == pytest.approx(4.0, rel=0.02)
    assert limits.flags.writeable        # the caller's array is not touched
    assert s.as_dict() == {"max": s.max, "min": s.min, "avg": s.avg, "std": s.std,
                           "global": s.global_index, "grid": 401}


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(("active", "unlocked", "match"), [
    ((0, 0), (2,), r"active joints \[1, 1\] list a joint twice"),
    ((0, 1), (3,), r"unlocked joints \[4\] do not exist; joints are numbered 1..3"),
    ((0, 1), (1,), r"joints \[2\] are both active and unlocked passive"),
    ((0,), (1, 2), r"2 unlocked passive joints \[2, 3\] but 1 active .* n_u <= n_a"),
    ((), (1,), r"active joints: empty"),
    ((0, 1), (), r"unlocked joints: empty"),
    (("x",), (2,), r"active joints .*expected a sequence of 0-based joint indices"),
])
def test_bad_joint_sets_are_refused(active, unlocked, match):
    with pytest.raises(JointRolesError, match=match):
        check_subsets(3, active, unlocked)
    with pytest.raises(JointRolesError, match=match):
        rho_alpha(TABLE_3_1, [0, 0, 0], active, unlocked)
    with pytest.raises(JointRolesError, match=match):
        coupling_stats(TABLE_3_1, active, unlocked, grid=4)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match=r"kind: 'speed'; allowed: 'acceleration'"):
        index_at(TABLE_3_1, [0, 0, 0], (0, 1), (2,), kind="speed")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"kind: 'jerk'"):
        coupling_stats(TABLE_3_1, (0, 1), (2,), kind="jerk")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"rule: 'simpson'; allowed"):
        coupling_stats(TABLE_3_1, (0, 1), (2,), rule="simpson")  # type: ignore[arg-type]
    for grid in (1, 0, 2.5, True):
        with pytest.raises(ValueError, match=r"grid: .* integer number of points per joint >= 2"):
            coupling_stats(TABLE_3_1, (0, 1), (2,), grid=grid)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"limits: expected one \(lower, upper\) pair .* \(3, 2\)"):
        coupling_stats(TABLE_3_1, (0, 1), (2,), limits=[[-1, 1], [-1, 1]])
    with pytest.raises(ValueError, match=r"limits\[joint 3\]: span 400.0 deg exceeds a full turn"):
        coupling_stats(TABLE_3_1, (0, 1), (2,), limits=np.deg2rad([[-1, 1], [-1, 1], [-200, 200]]))
    with pytest.raises(ValueError, match=r"limits\[joint 2\]: .* need finite lower < upper"):
        coupling_stats(TABLE_3_1, (0, 1), (2,), limits=[[-1, 1], [1, -1], [-1, 1]])
    with pytest.raises(ValueError, match=r"M: expected an \(n, n\) matrix"):
        G_ua(np.ones((3, 2)), (0,), (1,))
    with pytest.raises(ValueError, match=r"q: expected a vector of 3 values"):
        rho_tau(TABLE_3_1, [0, 0], (0, 1), (2,))
    with pytest.raises(ValueError, match=r"values: expected a non-empty 1-D sequence"):
        global_index_sweep(example_3_3_arm, [], (0,), (1,))


# ----------------------------------------------------------------- figures
def test_figures_3_3_and_3_4_and_plot_stats_write_pngs(tmp_path):
    """Smoke test of the drawings (checked by eye in development): files are PNGs and the
    returned statistics / sweep are those drawn."""
    from uarm_ros.analysis.figures_coupling import figure_3_3, figure_3_4, plot_stats

    png = b"\x89PNG\r\n\x1a\n"
    stats = figure_3_3(TABLE_3_1, tmp_path / "f33.png", grid=36)   # 10 deg, q = 0 sampled
    assert [(s.active, s.unlocked) for s in stats] == list(TABLE_3_2)
    assert stats[0].max == pytest.approx(TABLE_3_2[((0, 1), (2,))][0], abs=5e-4)
    sweep = figure_3_4(tmp_path / "f34.png", lc2=np.linspace(0.2, 0.4, 21), grid=8)
    assert sweep.best_value == pytest.approx(0.32)
    arm2 = Arm.from_yaml(str(ARMS / "uarm2.yaml"))
    for name, s in (("p2.png", coupling_stats(arm2, (0,), (1,), grid=19)),
                    ("p4.png", coupling_stats(Arm.uniform(4), (0, 1), (2, 3), grid=9))):
        plot_stats(s, tmp_path / name)
    for name in ("f33.png", "f34.png", "p2.png", "p4.png"):
        assert (tmp_path / name).read_bytes()[:8] == png
    with pytest.raises(ValueError, match=r"figure 3.3 .* needs a 3-link arm, got 2"):
        figure_3_3(arm2, tmp_path / "x.png")
    with pytest.raises(ValueError, match=r"figure 3.4 sweeps a 2-link arm, got 3"):
        figure_3_4(tmp_path / "x.png", base=TABLE_3_1)
