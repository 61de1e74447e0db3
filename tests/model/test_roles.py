"""Joint roles, motions and the partitions of (3.3)-(3.7)."""

from __future__ import annotations

import numpy as np
import pytest

from uarm_ros.model import Arm, JointRoles, JointRolesError, Strategy


@pytest.mark.parametrize("spec, active, passive", [
    ("2AP", (0,), (1,)), ("3PAP", (1,), (0, 2)), ("3APP", (0,), (1, 2)), ("3aap", (0, 1), (2,)),
])
def test_configuration_strings_of_appendix_b(spec, active, passive):
    roles = JointRoles.parse(spec)
    assert roles.active == active and roles.passive == passive
    assert roles.label() == spec.upper()


def test_active_joint_lists_are_one_based():
    roles = JointRoles.parse([1, 3], n=3)
    assert roles.active == (0, 2) and roles.passive_joints == [2]
    assert JointRoles.parse("1,3", n=3) == roles


@pytest.mark.parametrize("spec, n, match", [
    ("3AP", None, "3 links but 2 letters"),
    ("3APP", 2, "is for 3 links, arm has 2"),
    ([4], 3, "active joint 4 does not exist; joints are numbered 1..3"),
    ([1, 1], 3, "list a joint twice"),
    ("3PPP", None, "at least one joint must be active"),
    ("hello", 3, "expected a configuration such as '3PAP'"),
])
def test_bad_role_specs(spec, n, match):
    with pytest.raises(JointRolesError, match=match):
        JointRoles.parse(spec, n)


def test_strategies_and_sets_of_table_4_1():
    roles = JointRoles.parse("3APP")
    a = roles.motion(controlled=(0,))
    assert a.strategy is Strategy.A and a.locked == (1, 2) and a.remaining == ()
    p = roles.motion(controlled=(1,))
    assert p.strategy is Strategy.P and p.unlocked == (1,) and p.locked == (2,) and p.remaining == (0,)
    ap = JointRoles.parse("3APA").motion(controlled=(0, 1))   # Example 4.2: I_a={1,3}, I_p={2}
    assert ap.strategy is Strategy.AP and ap.remaining == (2,) and ap.locked == ()


@pytest.mark.parametrize("controlled, unlocked, match", [
    ((0, 2), None, r"exactly n_a = 1 joints are controlled"),
    ((1,), (1, 2), r"2 unlocked passive joints \[2, 3\] but only 1 actuators"),
    ((0,), (0,), r"joints \[1\] cannot be unlocked: only passive joints \[2, 3\]"),
    ((0,), (1,), r"unlocked joints \[2\] must be controlled"),
    ((1, 2), None, r"2 unlocked passive joints \[2, 3\] but only 1 actuators"),
])
def test_invalid_motions_are_refused(controlled, unlocked, match):
    roles = JointRoles.parse("3APP")
    with pytest.raises(JointRolesError, match=match):
        roles.motion(controlled=controlled, unlocked=unlocked)


def test_locked_passive_joints_cannot_be_controlled():
    with pytest.raises(JointRolesError, match=r"\[3\] are locked passive joints"):
        JointRoles.parse("3APP").motion(controlled=(2,), unlocked=())


def test_blocks_are_the_rows_and_columns_of_3_4_and_3_6():
    arm = Arm.uniform(3)
    q, qd = np.array([0.1, 0.5, -0.3]), np.array([0.2, 0.1, 0.0])
    M, b = arm.inertia(q), arm.bias(q, qd)
    motion = JointRoles.parse("3APA").motion(controlled=(0, 1))
    B = motion.blocks(M, b)
    np.testing.assert_array_equal(B.M_aa, M[np.ix_([0, 2], [0, 2])])
    np.testing.assert_array_equal(B.M_au, M[np.ix_([0, 2], [1])])
    np.testing.assert_array_equal(B.M_ua, M[np.ix_([1], [0, 2])])
    np.testing.assert_array_equal(B.M_uu, M[np.ix_([1], [1])])
    np.testing.assert_array_equal(B.M_ac, M[np.ix_([0, 2], [0, 1])])
    np.testing.assert_array_equal(B.M_ar, M[np.ix_([0, 2], [2])])
    np.testing.assert_array_equal(B.M_uc, M[np.ix_([1], [0, 1])])
    np.testing.assert_array_equal(B.M_ur, M[np.ix_([1], [2])])
    np.testing.assert_array_equal(B.b_a, b[[0, 2]])
    np.testing.assert_array_equal(B.b_u, b[[1]])
    stack = motion.blocks(np.stack([M, 2 * M]), np.stack([b, 2 * b]))
    np.testing.assert_array_equal(stack.M_ur[1], 2 * B.M_ur)
