"""Controllability (sections 4.3-4.4): the rank conditions of Theorems 4.2/4.3 and rho_tau != 0."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.analysis.controllability import (
    DEFAULT_TOL,
    Controllability,
    NotControllableError,
    check_controllable,
    require_controllable,
)
from uarm_ros.analysis.coupling import example_3_3_arm, rho_tau
from uarm_ros.model import Arm, JointRoles, JointRolesError, Link, Strategy

# Example 3.3's arm with lc2 = 0.5 m: M_ua = M_21 = m2 (lc2^2 + l1 lc2 c2) + I2 (3.25) vanishes
# where cos q2 = -(m2 lc2^2 + I2) / (m2 l1 lc2) = -0.7 (the bracket of (3.26) is zero).
ARM2 = example_3_3_arm(0.5)
Q2_SINGULAR = float(np.arccos(-(1.0 * 0.5**2 + 0.1) / (1.0 * 1.0 * 0.5)))
ROLES_2AP = JointRoles.parse("2AP")
P_2 = ROLES_2AP.motion(controlled=(1,))          # P: control passive joint 2

# A 3-link arm, joints 1, 2 active, 3 passive (3AAP), whose AP motion controlling {1, 3}
# leaves q_r = {2}: M_ur = M_32 = m3 (lc3^2 + l2 lc3 c3) + I3 vanishes where
# cos q3 = -(m3 lc3^2 + I3) / (m3 l2 lc3).
M3, I3, L2, LC3 = 1.0, 0.001, 0.3, 0.15
ARM3 = Arm(links=(Link(1.0, 0.1, 0.3, 0.15), Link(1.0, 0.1, L2, 0.15), Link(M3, I3, 0.3, LC3)))
Q3_SINGULAR = float(np.arccos(-(M3 * LC3**2 + I3) / (M3 * L2 * LC3)))
ROLES_3AAP = JointRoles.parse("3AAP")
AP_13 = ROLES_3AAP.motion(controlled=(0, 2))


def mbar_ac(M: np.ndarray, motion) -> np.ndarray:
    """Table 4.1's M_ac - M_ar M_ur^-1 M_uc (P: M_au - M_aa M_ua^-1 M_uu), written here."""
    a, u, c, r = motion.roles.active, motion.unlocked, motion.controlled, motion.remaining
    if motion.strategy is Strategy.A:
        return M[np.ix_(a, a)]
    if motion.strategy is Strategy.P:
        return M[np.ix_(a, u)] - M[np.ix_(a, a)] @ np.linalg.solve(M[np.ix_(u, a)],
                                                                   M[np.ix_(u, u)])
    return M[np.ix_(a, c)] - M[np.ix_(a, r)] @ np.linalg.solve(M[np.ix_(u, r)], M[np.ix_(u, c)])


# ----------------------------------------------------------- singular cases
def test_P_motion_fails_where_M_ua_is_singular_with_a_message_naming_it():
    """Theorem 4.2 needs rank M_ua = n_a; at cos q2 = -0.7 M_ua = 0 and rho_tau = 0 (4.34)."""
    q = [0.3, Q2_SINGULAR]
    result = check_controllable(ARM2, q, P_2)
    assert isinstance(result, Controllability)
    assert not result.ok
    assert result.strategy is Strategy.P and result.block == "M_ua"
    assert (result.rank, result.required_rank) == (0, 1)
    assert result.rho_tau < 1e-14 and result.sigma_min <= DEFAULT_TOL
    with pytest.raises(NotControllableError,
                       match=r"^P motion controlling joints \[2\] \(active \[1\], unlocked \[2\], "
                             r"locked \[\]\) is not controllable at q = \[17\.19, 134\.43\] deg: "
                             r"M_ua \(rows \[2\], columns \[1\]\) has rank 0 < 1 \(Theorem 4\.2"):
        require_controllable(ARM2, q, P_2)
    assert issubclass(NotControllableError, ValueError)


def test_AP_motion_fails_where_M_ur_is_singular_with_a_message_naming_it():
    """Theorem 4.3 needs M_ur of full rank; for 3AAP controlling {1, 3}, q_r = {2}."""
    q = [0.0, 0.5, Q3_SINGULAR]
    result = check_controllable(ARM3, q, AP_13)
    assert not result.ok and result.strategy is Strategy.AP and result.block == "M_ur"
    assert result.rho_tau < 1e-13
    deg = np.rad2deg(Q3_SINGULAR)
    with pytest.raises(NotControllableError,
                       match=rf"^AP motion controlling joints \[1, 3\] .* locked \[\]\) is not "
                             rf"controllable at q = \[0\.00, 28\.65, {deg:.2f}\] deg: M_ur "
                             r"\(rows \[3\], columns \[2\]\) has rank 0 < 1 \(Theorem 4\.3"):
        require_controllable(ARM3, q, AP_13)
    # the same configuration is fine for the AP motion controlling {2, 3} (q_r = {1}) and A
    assert check_controllable(ARM3, q, ROLES_3AAP.motion(controlled=(1, 2))).ok
    assert check_controllable(ARM3, q, ROLES_3AAP.motion(controlled=(0, 1))).ok


def test_A_motion_is_always_controllable():
    """Strategy A: the arm with its passive joints locked is fully actuated (section 4.3)."""
    result = require_controllable(ARM2, [0.0, Q2_SINGULAR], ROLES_2AP.motion(controlled=(0,)))
    assert result.ok and result.strategy is Strategy.A and result.block == "M_aa"
    assert result.rank == result.required_rank == 1
    assert "is controllable" in result.message and "locked [2]" in result.message


def test_away_from_the_singular_configuration_P_is_controllable():
    q = [0.0, Q2_SINGULAR + 0.05]
    result = require_controllable(ARM2, q, P_2)
    assert result.ok and result.rank == 1
    assert result.rho_tau == pytest.approx(rho_tau(ARM2, q, (0,), (1,)), rel=1e-12)
    assert result.message.startswith("P motion controlling joints [2]")


def test_tolerance_is_relative_to_the_inertia_scale():
    """A singular value counts as zero when sigma <= tol * ||M_S||_2: close to the singular
    configuration, a strict tol passes, a loose one refuses; scaling every mass and inertia
    by 1000 (same geometry) does not change the verdict."""
    q = [0.0, Q2_SINGULAR + 1e-4]
    near = check_controllable(ARM2, q, P_2)
    assert near.ok and 1e-6 < near.sigma_min < 1e-4
    assert not check_controllable(ARM2, q, P_2, tol=1e-3).ok
    heavy = ARM2.replace(links=tuple(Link(1000 * k.mass, 1000 * k.inertia, k.length, k.com)
                                     for k in ARM2.links))
    h = check_controllable(heavy, q, P_2)
    assert h.sigma_min == pytest.approx(near.sigma_min, rel=1e-9)
    assert h.ok and not check_controllable(heavy, q, P_2, tol=1e-3).ok


# ------------------------------------------------- rho_tau vs Table 4.1, laws
@st.composite
def motions(draw):
    """A random arm of 2-5 links, random roles and a random A/P/AP motion."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(2, 5))
    n_a = draw(st.integers(1, n - 1))
    active = sorted(int(i) for i in rng.permutation(n)[:n_a])
    roles = JointRoles(n, tuple(active))
    n_u = draw(st.integers(0, min(n_a, roles.n_p)))
    unlocked = [int(i) for i in rng.permutation(roles.passive)[:n_u]]
    controlled = unlocked + [int(i) for i in rng.permutation(active)[: n_a - n_u]]
    links = []
    for _ in range(n):
        length = rng.uniform(0.1, 1.0)
        links.append(Link(rng.uniform(0.2, 3.0), rng.uniform(0.001, 0.2), length,
                          rng.uniform(0.0, length)))
    return Arm(links=tuple(links)), rng.uniform(-np.pi, np.pi, n), roles.motion(controlled)


@settings(max_examples=100, deadline=None)
@given(motions())
def test_rho_tau_is_the_inverse_determinant_of_table_4_1s_mbar_ac(case):
    """rho_tau is the product of the singular values of the map tau_a -> qdd_c; the map is
    Mbar_ac^-1 of Table 4.1 (derived here independently), so rho_tau = 1 / |det Mbar_ac|;
    for P it is also (4.32), the product of the singular values of W_ua."""
    arm, q, motion = case
    result = check_controllable(arm, q, motion)
    assert result.ok        # random configurations are generic: full rank
    M = arm.inertia(q)
    assert result.rho_tau * abs(np.linalg.det(mbar_ac(M, motion))) == pytest.approx(1.0,
                                                                                    rel=1e-7)
    if motion.strategy is Strategy.P:
        assert result.rho_tau == pytest.approx(
            rho_tau(arm, q, motion.roles.active, motion.unlocked), rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(0.05, 0.95))
def test_controllable_exactly_when_rho_tau_is_nonzero_4_34(q2, lc2):
    """(4.34): rank M_ua = n_a <=> rho_tau != 0, along the whole q2 range of the 2-link arm,
    including arms for which M_21 changes sign (a singular configuration exists)."""
    arm = example_3_3_arm(lc2)
    result = check_controllable(arm, [0.0, q2], P_2)
    M21 = arm.inertia([0.0, q2])[1, 0]
    assert result.ok == (abs(M21) > DEFAULT_TOL * np.linalg.norm(arm.inertia([0.0, q2]), 2))
    assert (result.rho_tau > 1e-8) == result.ok


def test_the_check_costs_one_inertia_evaluation(monkeypatch):
    calls = {"inertia": 0, "inertia_many": 0}
    original = Arm.inertia

    def counting(self, q):
        calls["inertia"] += 1
        return original(self, q)

    def forbidden(self, Q):
        calls["inertia_many"] += 1
        raise AssertionError("no grid work in check_controllable")

    monkeypatch.setattr(Arm, "inertia", counting)
    monkeypatch.setattr(Arm, "inertia_many", forbidden)
    check_controllable(ARM3, [0.1, 0.2, 0.3], AP_13)
    assert calls == {"inertia": 1, "inertia_many": 0}


# ------------------------------------------------------------------ errors
def test_bad_arguments_are_refused():
    with pytest.raises(JointRolesError, match=r"motion is for a 3-joint arm \(3AAP\), the arm has 2"):
        check_controllable(ARM2, [0.0, 0.0], AP_13)
    with pytest.raises(ValueError, match=r"q: expected 2 finite joint angles in radians"):
        check_controllable(ARM2, [0.0, 0.0, 0.0], P_2)
    with pytest.raises(ValueError, match=r"q: expected 2 finite joint angles"):
        check_controllable(ARM2, [0.0, np.nan], P_2)
    for tol in (-1e-9, 1.0, np.inf):
        with pytest.raises(ValueError, match=r"tol: .* relative tolerance on singular values"):
            require_controllable(ARM2, [0.0, 0.0], P_2, tol=tol)
