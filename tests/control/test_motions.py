"""What the controller and sequencer nodes agree on (uarm_ros.control.motions): the motion of a
move and of a brake command (section 4.2: unlocked passive joints are controlled, the others
locked), Cartesian control's free joints (section 4.7), and the gains table with partial
updates."""

from __future__ import annotations

import pytest

from uarm_ros.control import GainsError, PIDController, load_gains
from uarm_ros.control.breakaway import BreakawayVSC
from uarm_ros.control.motions import (
    DEFAULT_PID,
    GainsTable,
    brake_motion,
    cartesian_motion,
    move_motion,
)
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


def test_the_gains_table_of_the_files_and_the_pid_default():
    t = GainsTable.from_files("config/gains/table4_11.yaml")
    assert set(t.entries["vsc"]) == {"P1", "P2", "A"}
    assert t.entries["pid"] == {k: DEFAULT_PID for k in ("A", "P", "AP")}
    law = t.gain_set("vsc").law(UARM.motion(controlled=(1,)), phase=1)
    assert isinstance(law, BreakawayVSC)            # the file's breakaway section is kept
    assert t.gain_set("vsc").breakaway == load_gains("config/gains/table4_11.yaml").breakaway
    assert isinstance(t.gain_set("pid").law(UARM.motion(controlled=(0,))), PIDController)
    assert "table4_11.yaml + default PID" in t.source


def test_partial_gains_are_completed_from_the_current_entry():
    """gains(A, gamma=5): p and eps stay Table 4.11's; gains(P3, p=30): from P (fallback)."""
    t = GainsTable.from_files("config/gains/table4_4.yaml")
    assert t.merged("vsc", "A", {"gamma": 5.0}) == {"gamma": 5.0, "p": 20.0, "eps": 0.2}
    assert t.merged("vsc", "P3", {"p": 30.0}) == {"gamma": 10.0, "p": 30.0, "eps": 0.2}
    assert t.merged("pid", "A", {"ki": (1.0,)}) == {"kp": 100.0, "kd": 20.0, "ki": (1.0,)}
    t.set("vsc", "AP", {"gamma": 1, "p": 2, "eps": 3})
    assert t.gain_set("vsc").entries["AP"].p == 2.0 and t.source.endswith("(changed)")


@pytest.mark.parametrize(("kind", "key", "values", "match"), [
    ("vsc", "AP", {"gamma": 5.0}, r"no vsc entry for AP yet, so give every gain; missing "
                                  r"\['p', 'eps'\]"),
    ("vsc", "A", {"kp": 5.0}, r"\['kp'\] are not vsc gains"),
    ("vsc", "B", {"gamma": 5.0}, r"strategy 'B'; allowed: A, P, AP, P1"),
    ("vsc", "A", {"gamma": -5.0}, r"gains.A.gamma: -5.0; must be a finite number > 0"),
])
def test_bad_gains_are_refused(kind, key, values, match):
    t = GainsTable.from_files("config/gains/table4_4.yaml")
    with pytest.raises(GainsError, match=match):
        t.merged(kind, key, values)


def test_a_kind_without_entries():
    t = GainsTable({"vsc": {}, "pid": {}})
    with pytest.raises(GainsError, match=r"no pid gains: set them with gains\(strategy, kp=, "
                                         r"kd=, ki=\)"):
        t.gain_set("pid")
