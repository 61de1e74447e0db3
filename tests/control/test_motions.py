"""What the controller and sequencer nodes agree on (uarm_ros.control.motions): the motion of a
move and of a brake command (section 4.2: unlocked passive joints are controlled, the others
locked) and Cartesian control's free joints (section 4.7)."""

from __future__ import annotations

import pytest

from uarm_ros.control.motions import brake_motion, cartesian_motion, move_motion
from uarm_ros.model import JointRoles, JointRolesError, Strategy

UARM = JointRoles.parse("3APP")
TWO = JointRoles.parse("3AAP")


def test_move_of_the_active_joint_is_the_A_motion_with_every_brake():
    m = move_motion(UARM, 0)
    assert m.strategy is Strategy.A and m.controlled == (0,) and m.locked == (1, 2)


def test_move_of_a_passive_joint_controls_it_through_the_active_ones():
    m = move_motion(UARM, 2)
    assert m.strategy is Strategy.P and m.controlled == (2,) and m.locked == (1,)
    m = move_motion(TWO, 2)                  # two actuators: AP with the lowest active joint
    assert m.strategy is Strategy.AP and m.controlled == (2, 0) and m.unlocked == (2,)
    m = move_motion(TWO, 1)
    assert m.strategy is Strategy.A and m.controlled == (0, 1)
    with pytest.raises(JointRolesError, match=r"joint 4: the arm has joints 1..3"):
        move_motion(UARM, 3)


def test_brake_commands_change_the_unlocked_and_so_the_controlled_joints():
    a = UARM.motion(controlled=(0,))
    p = brake_motion(UARM, a, unlock=(1,))
    assert p.strategy is Strategy.P and p.controlled == (1,) and p.locked == (2,)
    assert brake_motion(UARM, p, lock=(1,)) == a
    assert brake_motion(UARM, a, lock=(1, 2)) == a            # locking locked joints: no-op
    with pytest.raises(JointRolesError, match=r"at most n_a = 1 passive joint\(s\) may be "
                                              r"unlocked"):
        brake_motion(UARM, p, unlock=(2,))
    with pytest.raises(JointRolesError, match=r"joints \[1\] have no brake"):
        brake_motion(UARM, a, lock=(0,))
    ap = brake_motion(TWO, TWO.motion(controlled=(0, 1)), unlock=(2,))
    assert ap.strategy is Strategy.AP and set(ap.controlled) == {2, 0}


def test_cartesian_control_frees_two_joints():
    m = cartesian_motion(UARM, "x")
    assert m.free == (0, 1) and m.unlocked == (1,)           # joint 3 stays locked
    assert cartesian_motion(UARM, "y", unlocked=(2,)).free == (0, 2)
    assert cartesian_motion(JointRoles.parse("2AP"), "x").unlocked == (1,)
    with pytest.raises(JointRolesError, match=r"exactly 2 free joints"):
        cartesian_motion(UARM, "x", unlocked=(1, 2))
