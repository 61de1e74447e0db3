"""Gains files (config/gains/*.yaml): the tables' values, laws built from them, every error;
the controller's run-time gains table (GainsTable) with partial updates."""

from __future__ import annotations

import numpy as np
import pytest

from uarm_ros.control import (
    GainsError,
    PIDController,
    TorqueLimiter,
    VariableStructureController,
    VSCGains,
    gains_from_dict,
    load_gains,
    parse_sequence,
    phase_motions,
)
from uarm_ros.control.breakaway import BreakawayVSC
from uarm_ros.control.gains import DEFAULT_PID, GAIN_KINDS, GainsTable
from uarm_ros.model import JointRoles


@pytest.mark.parametrize("path, entries", [
    ("config/gains/table4_4.yaml", {"P": (10, 20, 0.2), "A": (10, 20, 0.2)}),
    ("config/gains/table4_6.yaml", {"P": (10, 20, 0.2), "A": (30, 60, 0.2)}),
    ("config/gains/table4_9.yaml", {"AP": ((10, 10), (10, 10), (0.2, 0.2)),
                                    "A": ((10, 2), (10, 10), (0.2, 0.2))}),
    ("config/gains/table4_11.yaml", {"P1": (10, 10, 0.2), "P2": (10, 10, 0.2),
                                     "A": (10, 10, 0.2)}),
    ("config/gains/table4_13.yaml", {"P1": (10, 10, 0.2), "P2": (10, 10, 0.2),
                                     "A": (30, 60, 0.2)}),
])
def test_gain_files_hold_the_tables(path, entries):
    """Tables 4.4, 4.6, 4.9, 4.11 and 4.13 (Gamma, P, eps per strategy)."""
    g = load_gains(path)
    assert set(g.entries) == set(entries)
    for key, (gamma, p, eps) in entries.items():
        assert g.entries[key] == VSCGains(gamma, p, eps)
    assert g.description.startswith("Table 4.")


def test_table_4_9_lists_follow_the_controlled_joints():
    """Example 4.2, A motion of joints [1, 3]: Gamma = diag(10, 2), so joint 3 gets 2."""
    g = load_gains("config/gains/table4_9.yaml")
    roles = JointRoles.parse("3APA")
    law = g.law(roles.motion(controlled=(0, 2)))
    assert isinstance(law, VariableStructureController)
    np.testing.assert_array_equal(law.gamma, [10.0, 2.0])
    np.testing.assert_array_equal(g.law(roles.motion(controlled=(0, 1))).p, [10.0, 10.0])


def test_scalars_apply_to_every_controlled_joint():
    g = gains_from_dict({"gains": {"A": {"gamma": 10, "p": 20, "eps": 0.2}}})
    law = g.law(JointRoles.parse("3AAP").motion(controlled=(0, 1)))
    np.testing.assert_array_equal(law.gamma, [10.0, 10.0])
    np.testing.assert_array_equal(law.eps, [0.2, 0.2])


def test_p_phases_use_their_own_entry_or_fall_back_to_p():
    g = gains_from_dict({"gains": {"P": {"gamma": 1, "p": 1, "eps": 1},
                                   "P2": {"gamma": 2, "p": 2, "eps": 2}}})
    assert g.key("P", phase=2) == "P2" and g.key("P", phase=1) == "P" and g.key("P") == "P"
    m = JointRoles.parse("3APP").motion(controlled=(1,))
    assert g.law(m, phase=2).gamma[0] == 2.0 and g.law(m, phase=3).gamma[0] == 1.0


def test_laws_of_a_sequence_number_the_p_phases():
    """Table 4.11 / 4.13: P1 for the first P motion, P2 for the second, then A."""
    g = load_gains("config/gains/table4_13.yaml")
    roles = JointRoles.parse("3APP")
    motions = phase_motions(roles, parse_sequence(roles, "3,2,1"))
    laws = g.laws(motions)
    assert [law.gamma[0] for law in laws] == [10.0, 10.0, 30.0]
    assert laws[2].p[0] == 60.0 and len({id(law) for law in laws}) == 3
    distinct = gains_from_dict({"gains": {"P1": {"gamma": 1, "p": 1, "eps": 1},
                                          "P2": {"gamma": 2, "p": 1, "eps": 1},
                                          "A": {"gamma": 3, "p": 1, "eps": 1}}})
    assert [law.gamma[0] for law in distinct.laws(motions)] == [1.0, 2.0, 3.0]


def test_pid_entries_build_the_pid_of_4_9():
    g = gains_from_dict({"gains": {"A": {"kp": 100, "kd": 20, "ki": 0}}})
    law = g.law(JointRoles.parse("2AP").motion(controlled=(0,)))
    assert isinstance(law, PIDController) and law.kp[0] == 100.0 and law.ki[0] == 0.0


def test_torque_limit_builds_a_limiter():
    g = gains_from_dict({"gains": {"A": {"gamma": 1, "p": 1, "eps": 1}}, "torque_limit": [2, 3]})
    lim = g.limiter(2)
    assert isinstance(lim, TorqueLimiter)
    np.testing.assert_array_equal(lim.limits, [2.0, 3.0])
    assert gains_from_dict({"gains": {"A": {"gamma": 1, "p": 1, "eps": 1}}}).limiter(2) is None
    with pytest.raises(GainsError, match=r"<dict>: torque_limit: 2 values for 1 active joints"):
        g.limiter(1)


VSC = {"gamma": 10, "p": 20, "eps": 0.2}


@pytest.mark.parametrize("data, match", [
    ([1, 2], r"<dict>: the file must hold a mapping with a 'gains' entry"),
    ({"gain": {}}, r"<dict>: unknown key\(s\) \['gain'\]; allowed"),
    ({"gains": {}}, r"<dict>: gains: expected a mapping from strategy"),
    ({"gains": {"B": VSC}}, r"<dict>: gains.B: unknown strategy; allowed: A, P, AP, P1"),
    ({"gains": {"P0": VSC}}, r"gains.P0: unknown strategy"),
    ({"gains": {"A": [10, 20, 0.2]}}, r"<dict>: gains.A: expected a mapping with keys"),
    ({"gains": {"A": {"gamma": 10, "p": 20}}},
     r"gains.A: keys \['gamma', 'p'\]; expected exactly \['gamma', 'p', 'eps'\] \(VSC\)"),
    ({"gains": {"A": {"gamma": 10, "p": 20, "eps": 0.2, "kp": 1}}}, r"gains.A: keys"),
    ({"gains": {"A": {"gamma": 0, "p": 20, "eps": 0.2}}},
     r"gains.A.gamma: 0; must be a finite number > 0"),
    ({"gains": {"A": {"gamma": 10, "p": -1, "eps": 0.2}}}, r"gains.A.p: -1; must be"),
    ({"gains": {"A": {"gamma": 10, "p": 20, "eps": "0.2"}}}, r"gains.A.eps: '0.2' is not a number"),
    ({"gains": {"A": {"gamma": True, "p": 20, "eps": 0.2}}}, r"gains.A.gamma: True is not a number"),
    ({"gains": {"A": {"gamma": [10, -2], "p": 20, "eps": 0.2}}},
     r"gains.A.gamma\[1\]: -2; must be a finite number > 0"),
    ({"gains": {"A": {"gamma": [], "p": 20, "eps": 0.2}}}, r"gains.A.gamma: an empty list"),
    ({"gains": {"AP": {"gamma": [10, 10], "p": [1, 2, 3], "eps": 0.2}}},
     r"gains.AP: lists of different lengths \[2, 3\]"),
    ({"gains": {"A": {"kp": 1, "kd": -1, "ki": 0}}}, r"gains.A.kd: -1; must be a finite number >= 0"),
    ({"gains": {"A": VSC}, "torque_limit": 0}, r"torque_limit: 0; must be a finite number > 0"),
    ({"gains": {"A": VSC}, "description": 3}, r"description: 3 is not a string"),
])
def test_bad_gains_mappings(data, match):
    with pytest.raises(GainsError, match=match):
        gains_from_dict(data)


def test_list_length_must_match_the_motion():
    g = gains_from_dict({"gains": {"AP": {"gamma": [10, 10, 10], "p": 10, "eps": 0.2}}},
                        source="my.yaml")
    with pytest.raises(GainsError, match=r"my.yaml: gains.AP.gamma: 3 values but the AP motion "
                                         r"controls 2 joints \[1, 2\]; give one number or one per"):
        g.law(JointRoles.parse("3APA").motion(controlled=(0, 1)))


def test_missing_strategy_names_what_the_file_has():
    g = load_gains("config/gains/table4_11.yaml")
    with pytest.raises(GainsError, match=r"table4_11.yaml: gains: no entry for strategy P; the "
                                         r"file defines \['A', 'P1', 'P2'\]"):
        g.law(JointRoles.parse("3APP").motion(controlled=(1,)))
    with pytest.raises(GainsError, match=r"no entry for strategy AP"):
        g.gains_for("AP")


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("gains: {A: {gamma: 10, p: 20, eps: [0.2\n")
    with pytest.raises(GainsError, match=r"bad.yaml: not valid YAML"):
        load_gains(bad)
    with pytest.raises(GainsError, match=r"missing.yaml: cannot read the gains file"):
        load_gains(tmp_path / "missing.yaml")
    neg = tmp_path / "neg.yaml"
    neg.write_text("gains:\n  P: {gamma: 10, p: 20, eps: -0.2}\n")
    with pytest.raises(GainsError, match=r"neg.yaml: gains.P.eps: -0.2; must be"):
        load_gains(neg)


UARM = JointRoles.parse("3APP")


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


def test_the_gain_names_and_strategy_keys_are_the_interfaces():
    """One vocabulary: the gains files, the wire and the command language use the same."""
    from uarm_msgs_py import controller_msgs
    from uarm_msgs_py.mode import CONTROLLERS, GAIN_NAMES, STRATEGY_KEY
    from uarm_ros.sequencing import validate

    assert tuple(GAIN_KINDS) == tuple(GAIN_NAMES) == CONTROLLERS
    assert controller_msgs.GAIN_NAMES is GAIN_NAMES and validate.STRATEGY_KEY is STRATEGY_KEY
    assert all(STRATEGY_KEY.fullmatch(k) for k in ("A", "P", "AP", "P1", "P12"))
    assert not any(STRATEGY_KEY.fullmatch(k) for k in ("P0", "B", "PA", "a"))
