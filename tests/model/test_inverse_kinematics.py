"""Inverse kinematics with the passive joints locked (issue 14 item 1): round trips, the rule,
errors for unreachable points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.model import (
    Arm,
    JointRoles,
    Link,
    UnreachableError,
    cartesian_tolerance,
    inverse_kinematics,
)
from uarm_ros.model.inverse_kinematics import reach_radii

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")        # Table 4.17, +-120 deg on every joint
TABLE3_1 = Arm.from_yaml("config/arms/table3_1.yaml")  # Examples 2.1-2.3, free joints


def in_limits(arm: Arm, q: np.ndarray) -> bool:
    lim = arm.joint_limits(default=(-np.inf, np.inf))
    return bool(np.all(q >= lim[:, 0] - 1e-12) and np.all(q <= lim[:, 1] + 1e-12))


def dense_nearest_3_link(arm: Arm, x: np.ndarray, q_current: np.ndarray) -> float:
    """An independent brute force for 3 links: for q3 on a 0.001 deg grid over its limits, the
    elbow-up and elbow-down (q1, q2) of the 2-link arm l1, |l2 + l3 e^{i q3}| reaching x; the
    least joint-space distance to q_current among those within the limits."""
    l1, l2, l3 = arm.lengths
    lim = arm.joint_limits()
    q3 = np.linspace(lim[2, 0], lim[2, 1], 240_001)
    w = l2 + l3 * np.exp(1j * q3)                  # joint 2 -> tip, in link 2's frame
    r = np.hypot(*x)
    best = np.inf
    cos = (r ** 2 - l1 ** 2 - np.abs(w) ** 2) / (2 * l1 * np.abs(w))
    ok = np.abs(cos) <= 1
    for sign in (1.0, -1.0):
        gamma = sign * np.arccos(np.clip(cos, -1, 1))       # angle of w relative to link 1
        q2 = gamma - np.angle(w)
        q1 = math.atan2(x[1], x[0]) - np.angle(l1 + np.abs(w) * np.exp(1j * gamma))
        Q = np.stack([q1, q2, q3], axis=1)
        Q[:, :2] = np.mod(Q[:, :2] + np.pi, 2 * np.pi) - np.pi
        good = ok & np.all((Q >= lim[:, 0]) & (Q <= lim[:, 1]), axis=1)
        if good.any():
            best = min(best, float(np.linalg.norm(Q[good] - q_current, axis=1).min()))
    return best


@st.composite
def arm_roles_point(draw: st.DrawFn, links: tuple[int, int] = (2, 6)
                    ) -> tuple[Arm, JointRoles, np.ndarray, np.ndarray]:
    """A random arm (``links`` links, limits or free), roles, a reachable point (the tip at a
    random configuration within the limits) and a current configuration."""
    n = draw(st.integers(*links))
    links = []
    for _ in range(n):
        length = draw(st.floats(0.05, 1.0))
        links.append(Link(mass=1.0, inertia=0.01, length=length, com=length / 2))
    limited = draw(st.booleans())
    limits = tuple((-math.radians(w), math.radians(w)) for w in
                   draw(st.lists(st.floats(60.0, 170.0), min_size=n, max_size=n))) \
        if limited else None
    arm = Arm(links=tuple(links), limits=limits)
    n_a = draw(st.integers(1, n - 1))
    active = tuple(sorted(draw(st.permutations(range(n)))[:n_a]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lim = arm.joint_limits()
    q_true = rng.uniform(lim[:, 0], lim[:, 1])
    q_current = rng.uniform(lim[:, 0], lim[:, 1])
    return arm, JointRoles(n, active), arm.tip(q_true), q_current


@settings(max_examples=40, deadline=None)
@given(case=arm_roles_point(links=(2, 4)))
def test_round_trip_fk_of_ik_within_1e_9_m_within_the_limits(case):
    """The stated rule (either branch) on 2-4 links: FK(IK(x)) = x to 1e-9 m, within limits."""
    arm, roles, x, q_current = case
    sol = inverse_kinematics(arm, roles, x, q_current)
    assert np.hypot(*(arm.tip(sol.q) - x)) <= 1e-9
    assert sol.tip_error <= 1e-9 and in_limits(arm, sol.q)
    assert sol.rule in ("nearest", "reachability") and sol.locked == roles.passive


@settings(max_examples=40, deadline=None)
@given(case=arm_roles_point(links=(2, 6)))
def test_round_trip_of_the_nearest_member_up_to_6_links(case):
    arm, roles, x, q_current = case
    sol = inverse_kinematics(arm, roles, x, q_current, rule="nearest")
    assert np.hypot(*(arm.tip(sol.q) - x)) <= 1e-9 and in_limits(arm, sol.q)
    assert sol.rule == "nearest"


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_uarm_takes_the_reaching_configuration_nearest_the_current_one(seed):
    """The 3-link UARM (one active joint): rule 2. Its distance to q_current is never beaten by
    the dense brute force (to 1e-6 rad), and the point is reached to 1e-9 m."""
    rng = np.random.default_rng(seed)
    lim = UARM3.joint_limits()
    x = UARM3.tip(rng.uniform(lim[:, 0], lim[:, 1]))
    q_current = rng.uniform(lim[:, 0], lim[:, 1])
    sol = inverse_kinematics(UARM3, JointRoles.parse("3APP"), x, q_current)
    assert sol.rule == "nearest" and "circle" in sol.reason
    assert sol.distance <= dense_nearest_3_link(UARM3, x, q_current) + 1e-6
    assert sol.tip_error <= 1e-9 and in_limits(UARM3, sol.q)


def test_example_2_2_the_reachability_optimum_locks_joint_1_at_45_deg():
    """Table 3.1's arm with joint 1 passive, point (0.3, 0.3): chapter 2's optimal locking angle
    is q1* = pi/4 (Example 2.2); the active joints 2 and 3 then reach the point."""
    sol = inverse_kinematics(TABLE3_1, JointRoles.parse("3PAA"), (0.3, 0.3))
    assert sol.rule == "reachability" and sol.locked == (0,)
    assert sol.q[0] == pytest.approx(math.pi / 4, abs=1e-6)
    assert sol.tip_error <= 1e-12


def test_rule_1_picks_the_elbow_nearest_the_current_configuration():
    """With two active joints the passive lock is fixed by (2.10); of the two elbow solutions
    of the active joints the one nearer q_current is taken."""
    roles = JointRoles.parse("3PAA")
    up = inverse_kinematics(TABLE3_1, roles, (0.3, 0.3), np.radians([0, 60, 60]))
    down = inverse_kinematics(TABLE3_1, roles, (0.3, 0.3), np.radians([0, -60, -60]))
    assert up.q[0] == pytest.approx(down.q[0], abs=1e-12)          # the same lock
    assert up.q[2] > 0 > down.q[2]                                 # mirror elbows
    assert up.tip_error <= 1e-12 and down.tip_error <= 1e-12


def test_raster_workspaces_fall_back_to_the_nearest_unless_reachability_is_asked_for():
    """Three limited active joints: the locked workspace is a raster, (2.10)'s search takes
    minutes at the analysis's resolution; "auto" says so and takes the nearest member,
    "reachability" runs the search on the coarse raster (and still reaches x exactly)."""
    arm = Arm(links=tuple(Link(1.0, 0.01, l, l / 2) for l in (0.3, 0.25, 0.2, 0.15)),
              limits=((-2.0, 2.0),) * 4)
    roles = JointRoles(4, (0, 1, 2))
    x = arm.tip([0.3, 0.4, 0.5, 0.6])
    auto = inverse_kinematics(arm, roles, x)
    assert auto.rule == "nearest" and "known only on a raster" in auto.reason
    forced = inverse_kinematics(arm, roles, x, rule="reachability")
    assert forced.rule == "reachability" and forced.tip_error <= 1e-12 and in_limits(arm, forced.q)


def test_nearest_rule_can_be_asked_for_and_a_free_joint_stays_near_its_current_turn():
    """rule="nearest" skips (2.10). A joint without limits is compared modulo a turn: from
    q1 = 3 rad the answer's q1 stays within pi of 3 (not wrapped into [-pi, pi))."""
    roles = JointRoles.parse("3PAA")
    sol = inverse_kinematics(TABLE3_1, roles, (-0.5, -0.1), [3.0, 0.2, 0.2], rule="nearest")
    assert sol.rule == "nearest" and abs(sol.q[0] - 3.0) <= math.pi
    again = inverse_kinematics(TABLE3_1, roles, (-0.5, -0.1), [3.0 - 2 * math.pi, 0.2, 0.2],
                               rule="nearest")
    assert sol.distance == pytest.approx(again.distance, abs=1e-9)


def test_two_link_arm_has_two_elbows():
    arm = Arm.from_yaml("config/arms/uarm2.yaml")
    roles = JointRoles.parse("2AP")
    a = inverse_kinematics(arm, roles, (0.4, 0.3), np.radians([0, 60]))
    b = inverse_kinematics(arm, roles, (0.4, 0.3), np.radians([0, -60]))
    assert a.q[1] == pytest.approx(-b.q[1], abs=1e-12) and a.q[1] > 0
    assert max(a.tip_error, b.tip_error) <= 1e-12


def test_unreachable_points_name_the_point_and_the_reachable_radii():
    roles = JointRoles.parse("3APP")
    with pytest.raises(UnreachableError, match=r"point \(0\.8, 0\.1\) m is out of reach: it is "
                       r"0\.806226 m from the base and the tip reaches the disk r <= 0\.726 m") as e:
        inverse_kinematics(UARM3, roles, (0.8, 0.1))
    assert e.value.radii[1] == pytest.approx(0.726, abs=1e-12)
    # behind the base: within the radii, but joint 1's +-120 deg keep the arm from it
    with pytest.raises(UnreachableError, match=r"point \(-0\.7, 0\) m is 0\.7 m from the base, "
                       r"within the disk r <= 0\.726 m, but no configuration within the joint "
                       r"limits \(joint 1 in \[-120, 120\] deg"):
        inverse_kinematics(UARM3, roles, (-0.7, 0.0))
    ring = Arm(links=(Link(1, 0.1, 1.0, 0.5), Link(1, 0.1, 0.3, 0.15), Link(1, 0.1, 0.3, 0.15)))
    with pytest.raises(UnreachableError, match=r"the annulus 0\.4 m <= r <= 1\.6 m"):
        inverse_kinematics(ring, JointRoles.parse("3APP"), (0.1, 0.1))


def test_reach_radii_free_and_limited():
    """Free joints: Table 2.1's annulus. The UARM within +-120 deg: it stretches to the sum of
    its links and folds onto its base (a triangle 0.262/0.208/0.256 m whose exterior angles
    115.2 and 112.2 deg are within the limits), so r_min is 0 to the optimiser's 1e-8 m."""
    assert reach_radii(TABLE3_1) == pytest.approx((0.0, 0.9), abs=1e-15)
    r_min, r_max = reach_radii(UARM3)
    assert r_max == pytest.approx(0.726, abs=1e-12) and 0.0 <= r_min < 1e-8
    tight = UARM3.replace(limits=((-2.0, 2.0), (-0.5, 0.5), (-0.5, 0.5)))
    r_min, _ = reach_radii(tight)
    q = np.array([0.0, 0.5, 0.5])                  # the most folded within +-0.5 rad
    assert r_min == pytest.approx(np.hypot(*tight.tip(q)), abs=1e-9)


def test_cartesian_tolerance_bounds_the_tip_error_of_joint_errors():
    """tol * sum_j (l_j + ... + l_n): a property, checked on random errors of at most tol."""
    tol = math.radians(0.02)
    bound = cartesian_tolerance(UARM3, tol)
    assert bound == pytest.approx(tol * (0.726 + 0.464 + 0.256), rel=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.uniform(-2, 2, 3)
        dq = rng.choice([-tol, tol], 3)
        assert np.hypot(*(UARM3.tip(q + dq) - UARM3.tip(q))) <= bound


@pytest.mark.parametrize("kwargs, match", [
    ({"point": (0.3,)}, r"point: expected 2 finite values \(x, y in m\)"),
    ({"point": (0.3, math.nan)}, r"point: expected 2 finite values"),
    ({"point": (0.3, 0.4), "q_current": (0.0, 0.0)}, r"q_current: expected 3 finite values"),
    ({"point": (0.3, 0.4), "rule": "closest"}, r"rule: 'closest'; allowed: auto, nearest, reachability"),
])
def test_malformed_input_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        inverse_kinematics(UARM3, JointRoles.parse("3APP"), **kwargs)
    with pytest.raises(ValueError, match=r"roles 2AP are for 2 joints, the arm has 3"):
        inverse_kinematics(UARM3, JointRoles.parse("2AP"), (0.3, 0.4))
