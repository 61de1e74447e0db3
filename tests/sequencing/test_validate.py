"""Validation against the arm: values and units, every rejection kind, the parallel rule.

Arms: the UARM of Table 4.17 (config/arms/uarm3.yaml, limits +-120 deg, section 4.8.1) as
3APP (Example 4.3: I_a = {1}) and as 3APA (Example 4.2: I_a = {1, 3}); the 2-link UARM of
Table 4.18 as 2AP (Example 4.1).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_msgs_py.mode import ObjectItem
from uarm_ros.model import Arm, JointRolesError
from uarm_ros.sequencing import (
    ArmSpec,
    Cartesian,
    CommandError,
    Lock,
    Move,
    Par,
    Plan,
    Ptp,
    Seq,
    SetController,
    SetGains,
    SetTrajectory,
    Unlock,
    Wait,
    claims,
    compile_command,
)
from uarm_ros.units import deg_to_rad

ROOT = Path(__file__).resolve().parents[2]
UARM3 = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")
UARM2 = Arm.from_yaml(ROOT / "config/arms/uarm2.yaml")
APP = ArmSpec.from_arm(UARM3, "3APP")
APA = ArmSpec.from_arm(UARM3, "3APA")
AP2 = ArmSpec.from_arm(UARM2, "2AP")
DEG = math.pi / 180


def test_arm_spec_takes_limits_roles_and_reach_from_the_arm():
    assert APP.n == 3 and APP.roles.active == (0,) and APP.roles.passive == (1, 2)
    np.testing.assert_allclose(APP.limits, [[-120 * DEG, 120 * DEG]] * 3, rtol=0, atol=1e-15)
    assert APP.reach == pytest.approx(0.262 + 0.208 + 0.256, abs=1e-12)   # Table 4.17
    assert ArmSpec.from_arm(UARM3, [1, 3]).roles == APA.roles
    with pytest.raises(JointRolesError, match="configuration '2AP' is for 2 links, arm has 3"):
        ArmSpec.from_arm(UARM3, "2AP")


# ------------------------------------------------------------------ accepted
def test_ptp_in_degrees_becomes_radians():
    cmd = compile_command("ptp(90, 90, 90)", APP)          # Example 4.3's set-point
    assert isinstance(cmd, Ptp) and cmd.sequence is None
    np.testing.assert_allclose(cmd.target, deg_to_rad([90, 90, 90]), rtol=1e-15, atol=0)
    cmd = compile_command("ptp(1.5rad, -30deg, 0, sequence=[2, 3, 1])", APP)
    assert cmd.target == pytest.approx((1.5, -30 * DEG, 0.0), rel=1e-15)
    assert cmd.sequence == (1, 2, 0)                          # {2,3,1}, 0-based


def test_every_command_kind_is_built_with_si_values():
    got = {
        "move(2, 45, 500ms, quintic)": Move,
        "lock(2, 3)": Lock, "unlock(3)": Unlock, "wait(1.5)": Wait,
        "controller(pid)": SetController, "trajectory(cubic)": SetTrajectory,
        "gains(P, gamma=10, p=20, eps=0.2)": SetGains, "plan(10, 20, 30)": Plan,
        "cartesian(x, 40cm, 2)": Cartesian,
    }
    for text, kind in got.items():
        assert isinstance(compile_command(text, APP), kind), text
    move = compile_command("move(2, 45, 500ms, quintic)", APP)
    assert (move.joint, move.duration, move.profile) == (1, 0.5, "quintic")
    assert move.target == pytest.approx(45 * DEG, rel=1e-15)
    assert compile_command("move(joint=3, angle=-10, duration=2)", APP).profile is None
    assert compile_command("lock(2, 3)", APP).joints == (1, 2)
    cart = compile_command("cartesian(x, 40cm, 2)", APP)
    assert (cart.axis, cart.target, cart.duration, cart.sinusoid) == ("x", 0.4, 2.0, False)
    # a trajectory object with parameters: its text goes on (the library checks it)
    assert compile_command("trajectory(offset(offset=0.25))", APP).kind == "offset(offset=0.25)"
    assert compile_command("move(1, 10, 1, offset(offset=-0.1))", APP).profile == \
        "offset(offset=-0.1)"


def test_gains_scalars_lists_and_pid_keys():
    g = compile_command("gains(A, 10, 20, 0.2)", APP)
    assert g.values == {"gamma": 10.0, "p": 20.0, "eps": 0.2} and g.strategy == "A"
    g = compile_command("gains(AP, gamma=[10, 10], p=[10, 10], eps=[0.2, 0.2])", APA)  # Table 4.9
    assert g.values == {"gamma": (10.0, 10.0), "p": (10.0, 10.0), "eps": (0.2, 0.2)}
    g = compile_command("gains(P2, kp=100, kd=20)", APP)
    assert g.values == {"kp": 100.0, "kd": 20.0} and g.strategy == "P2"


def test_cartesian_sinusoid_of_example_4_5():
    # Example 4.5: x follows a sinusoid of amplitude 0.26 m and period 1 s (2-link UARM)
    c = compile_command("cartesian(x, amplitude=0.26, period=1, duration=5)", AP2)
    assert (c.amplitude, c.period, c.duration, c.center, c.sinusoid) == (0.26, 1.0, 5.0, None,
                                                                          True)
    c = compile_command("cartesian(y, amplitude=26mm, period=500ms, duration=2, center=0.3)", AP2)
    assert c.amplitude == pytest.approx(0.026, rel=1e-15) and c.period == 0.5 and c.center == 0.3


def test_several_commands_make_a_sequence():
    cmd = compile_command("wait(1); seq(wait(2), par(wait(3), lock(2)))", APP)
    assert isinstance(cmd, Seq) and [type(c) for c in cmd.children] == [Wait, Seq]
    inner = cmd.children[1]
    assert isinstance(inner.children[1], Par)
    assert inner.children[1].children[1].label == "1:36 lock(2)"


def test_unlimited_joints_default_to_plus_minus_180_deg():
    free = ArmSpec.from_arm(Arm.uniform(3), "3APP")
    assert compile_command("ptp(180, -180, 0)", free).target[0] == pytest.approx(math.pi)
    with pytest.raises(CommandError, match=r"181 deg is outside the limits of joint 1, "
                                           r"\[-180, 180\] deg"):
        compile_command("ptp(181, 0, 0)", free)


@given(st.lists(st.floats(-120, 120, allow_nan=False), min_size=3, max_size=3))
@settings(max_examples=60, deadline=None)
def test_any_angle_inside_the_limits_is_accepted_exactly(q_deg):
    text = "ptp(" + ", ".join(repr(x) for x in q_deg) + ")"
    np.testing.assert_allclose(compile_command(text, APP).target, deg_to_rad(q_deg),
                               rtol=1e-15, atol=0)


@given(st.integers(0, 2), st.floats(120.001, 1e6) | st.floats(-1e6, -120.001))
@settings(max_examples=60, deadline=None)
def test_any_angle_outside_the_limits_is_rejected_at_its_column(joint, bad):
    q = ["0", "0", "0"]
    q[joint] = repr(bad)
    text = "ptp(" + ", ".join(q) + ")"
    with pytest.raises(CommandError, match="outside the limits of joint") as info:
        compile_command(text, APP)
    assert info.value.column == text.index(repr(bad), 4 + 3 * joint) + 1


def _tree_text(tree):
    kind, children = tree
    if kind == "wait":
        return "wait(1)"
    return f"{kind}(" + ", ".join(_tree_text(c) for c in children) + ")"


def _tree_shape(cmd):
    if isinstance(cmd, Wait):
        return ("wait", [])
    return ("seq" if isinstance(cmd, Seq) else "par", [_tree_shape(c) for c in cmd.children])


_trees = st.recursive(st.just(("wait", [])),
                      lambda kids: st.tuples(st.sampled_from(["seq", "par"]),
                                             st.lists(kids, min_size=1, max_size=3)),
                      max_leaves=12)


@given(_trees)
@settings(max_examples=80, deadline=None)
def test_nested_lists_keep_their_structure(tree):
    tree = tree if tree[0] != "wait" else ("seq", [tree])
    cmd = compile_command(_tree_text(tree), APP)
    assert _tree_shape(cmd) == _tree_shape_of(tree)


def _tree_shape_of(t):
    return ("wait", []) if t[0] == "wait" else (t[0], [_tree_shape_of(c) for c in t[1]])


def test_ptp_sequence_rule_is_the_control_core_rule():
    control = pytest.importorskip("uarm_ros.control.optimal_sequence")
    for spec in (APP, APA):
        for perm in itertools.permutations([1, 2, 3]):
            text = f"ptp(0, 0, 0, sequence=[{', '.join(map(str, perm))}])"
            try:
                control.parse_sequence(spec.roles, list(perm))
                core_ok = True
            except ValueError:
                core_ok = False
            try:
                compile_command(text, spec)
                ours = True
            except CommandError:
                ours = False
            assert ours == core_ok, (spec.roles.label(), perm)


# ------------------------------------------------------------------ rejected
@pytest.mark.parametrize(("text", "line", "column", "match"), [
    # unknown names
    ("ptpp(1, 2, 3)", 1, 1, r"unknown command 'ptpp' \(did you mean 'ptp'\?\); allowed: abort"),
    ("wait(1);\n  jump(2)", 2, 3, r"unknown command 'jump'"),
    ("ptp(0, 0, 0, seq=[3, 2, 1])", 1, 14, r"unknown keyword 'seq'.*allowed: sequence"),
    ("move(1, 10, 1, speed=2)", 1, 16, r"unknown keyword 'speed'"),
    ("controller(2)", 1, 12, r"controller: law: expected a control object's name or "
                             r"name\(key=value, \.\.\.\), got '2'"),
    ("controller(pid, torque_limiter(2))", 1, 32, r"parameters are given by name"),
    ("controller(mylaw(kp=1, kp=2))", 1, 24, r"parameter kp given twice"),
    ("trajectory(3)", 1, 12, r"trajectory: expected a trajectory object \(setpoint, "
                            r"linear, cubic, quintic or a plug-in, written name or "
                            r"name\(key=value, \.\.\.\)\), got '3'"),
    ("trajectory(offset(0.1))", 1, 19, r"parameters are given by name"),
    ("move(1, 10, 1, [2])", 1, 16, r"profile: expected a trajectory object"),
    ("cartesian(z, 0.1, 1)", 1, 11, r"axis: 'z' is not allowed; allowed: x, y"),
    ("gains(B, gamma=1)", 1, 7, r"strategy: 'B'; allowed: A, P, AP, or P1, P2"),
    # arity
    ("ptp(90, 90)", 1, 11, r"expected 3 angles \(one per joint, degrees\), got 2; usage: ptp\(q1"),
    ("ptp(1, 2, 3, 4)", 1, 14, r"expected 3 angles.*got 4"),
    ("plan(1, 2)", 1, 10, r"plan: expected 3 angles"),
    ("move(1, 10)", 1, 11, r"move: missing duration; usage: move\(joint, angle, duration"),
    ("move(1, 10, 1, cubic, 5)", 1, 23, r"too many arguments \(4 at most\)"),
    ("wait()", 1, 6, r"wait: missing duration"),
    ("abort(1)", 1, 7, r"abort: too many arguments \(0 at most\)"),
    ("lock()", 1, 6, r"name at least one passive joint \[2, 3\]"),
    ("gains(P)", 1, 8, r"give at least one gain"),
    ("seq()", 1, 5, r"seq: list at least one command"),
    ("move(joint=1, 10, 1)", 1, 15, r"a positional argument cannot follow a keyword argument"),
    ("move(1, 10, 1, joint=2)", 1, 16, r"joint given twice"),
    ("", 1, 1, r"empty command"),
    # out of range (joint limits +-120 deg, section 4.8.1)
    ("ptp(0, 121, 0)", 1, 8, r"ptp: target: 121 deg is outside the limits of joint 2, \[-120, 120\]"),
    ("ptp(0, 0, 2.1rad)", 1, 11, r"120.321 deg is outside the limits of joint 3"),
    ("move(3, -130, 1)", 1, 9, r"move: angle: -130 deg is outside the limits of joint 3"),
    ("plan(0, 0, 125)", 1, 12, r"outside the limits of joint 3"),
    ("cartesian(x, 0.8, 1)", 1, 14, r"0.8 m is beyond the arm's reach \(\|x\| <= 0.726 m\)"),
    ("cartesian(x, amplitude=0.5, period=1, duration=1, center=0.3)", 1, 58,
     r"center: 0.3 m is beyond the arm's reach"),
    # bad units and values
    ("ptp(1kg, 0, 0)", 1, 5, r"unit 'kg' is not an angle unit; allowed: deg \(the default\), rad"),
    ("wait(2m)", 1, 6, r"unit 'm' is not a time unit; allowed: s \(the default\), ms"),
    ("cartesian(x, 3s, 1)", 1, 14, r"unit 's' is not a length unit; allowed: m \(the default\)"),
    ("wait(-1)", 1, 6, r"-1 must be a positive duration"),
    ("wait(0)", 1, 6, r"must be a positive duration"),
    ("move(1, 10, 0ms)", 1, 13, r"must be a positive duration"),
    ("wait(x)", 1, 6, r"expected a number, got the name 'x'"),
    ("wait([1])", 1, 6, r"expected a number, got the list \[1\]"),
    ("ptp(1e999, 0, 0)", 1, 5, r"1e999 is not a finite number"),
    ("move(4, 10, 1)", 1, 6, r"joint 4 does not exist; joints are numbered 1..3"),
    ("move(1.5, 10, 1)", 1, 6, r"1.5 is not a joint number"),
    ("lock(2deg)", 1, 6, r"2deg is not a joint number"),
    ("gains(P, gamma=-1)", 1, 16, r"gamma: -1 must be > 0"),
    ("gains(P, eps=0.2rad)", 1, 14, r"0.2rad takes no unit"),
    ("gains(P, gamma=[1, 2])", 1, 16, r"2 values; give one number.*n_a = 1"),
    ("gains(P, gamma=1, kd=2)", 1, 19, r"VSC gains .* and PID gains .* cannot be mixed"),
    ("cartesian(x, amplitude=-0.1, period=1, duration=1)", 1, 24, r"amplitude: -0.1 must be > 0"),
    ("cartesian(x, amplitude=0.1, duration=1)", 1, 39, r"the sinusoid needs period="),
    ("cartesian(x, 0.1, 1, period=1)", 1, 22, r"period belongs to the sinusoid form"),
    ("cartesian(x, 0.1, 1, amplitude=0.1, period=1)", 1, 14, r"target belongs to the set-point"),
    ("cartesian(x, 0.1)", 1, 17, r"missing duration"),
    ("cartesian(x, duration=1)", 1, 24, r"give a target or amplitude= and period="),
    ("ptp(0, 0, 0, sequence=[1, 2, 3])", 1, 23, r"expected every joint 1..3 once: the passive "
     r"joints \[2, 3\] in the order to control them, then the active joints \[1\]"),
    ("ptp(0, 0, 0, sequence=[2, 3])", 1, 23, r"expected every joint 1..3 once"),
    ("ptp(0, 0, 0, sequence=3)", 1, 23, r"expected a list such as \[2, 3, 1\]"),
    # roles: brakes only on passive joints; strategies the arm can run
    ("lock(1)", 1, 6, r"joint 1 has a motor, not a brake; lock takes the passive joints \[2, 3\]"),
    ("unlock(2, 1)", 1, 11, r"joint 1 has a motor"),
    ("lock(2, 2)", 1, 9, r"joint 2 listed twice"),
    ("gains(AP, gamma=1)", 1, 7, r"strategy AP .* needs at least 2 actuators; this arm \(3APP\)"),
    # lists
    ("seq(1)", 1, 5, r"seq: takes commands such as move\(\.\.\.\), got '1'"),
    ("par(a=wait(1))", 1, 5, r"takes commands, not keyword arguments"),
    ("seq(wait(1), abort())", 1, 14, r"abort\(\) stands alone"),
    ("wait(1); abort()", 1, 10, r"abort\(\) stands alone: send it as its own command"),
])
def test_rejections_say_where_and_why(text, line, column, match):
    with pytest.raises(CommandError, match=match) as info:
        compile_command(text, APP)
    assert (info.value.line, info.value.column) == (line, column), str(info.value)


def test_rejections_that_depend_on_the_arm():
    with pytest.raises(CommandError, match=r"gains: gamma: 1 values; .*n_a = 2") as info:
        compile_command("gains(A, gamma=[1])", APA)
    assert info.value.column == 16
    with pytest.raises(CommandError, match=r"cartesian: .* this arm \(3APA\) has n_a = 2"):
        compile_command("cartesian(x, 0.1, 1)", APA)
    fully = ArmSpec.from_arm(UARM2, "2AA")
    with pytest.raises(CommandError, match=r"strategy P needs passive joints; this arm has none"):
        compile_command("gains(P, gamma=1)", fully)
    with pytest.raises(CommandError, match=r"lock takes the passive joints \[\]"):
        compile_command("lock(1)", fully)


# ------------------------------------------------------------------ parallel
@pytest.mark.parametrize(("spec", "text", "column", "match"), [
    (APP, "par(move(1, 10, 1), move(2, 10, 1))", 21,
     r"branches 1 \(move\(1, 10, 1\)\) and 2 \(move\(2, 10, 1\)\) both drive joint 1"),
    (APP, "par(ptp(0, 0, 0), move(3, 10, 1))", 19, r"both drive joint 1, joint 3"),
    (APP, "par(lock(2), lock(2, 3))", 14, r"both drive joint 2"),
    (APP, "par(move(1, 10, 1), unlock(2))", 21,
     r"branch 2 \(unlock\(2\)\) changes joint 2, which branch 1 \(move\(1, 10, 1\)\) needs held"),
    (APP, "par(unlock(3), move(2, 10, 1))", 16,
     r"branch 1 \(unlock\(3\)\) changes joint 3, which branch 2 \(move\(2, 10, 1\)\) needs held"),
    (APP, "par(controller(pid), ptp(0, 0, 0))", 22, r"changes controller, which branch 2"),
    (APP, "par(gains(P, gamma=1), gains(A, gamma=2))", 24, r"both drive gains"),
    (APP, "par(trajectory(cubic), move(1, 10, 1))", 24, r"changes trajectory"),
    (APP, "par(seq(wait(1), move(2, 5, 1)), move(1, 10, 1))", 34, r"both drive joint 1"),
    (APP, "seq(wait(1), par(wait(2), cartesian(x, 0.3, 1), ptp(0, 0, 0)))", 49,
     r"branches 2 .* and 3 .* both drive joint 1, joint 2, joint 3"),
    (APA, "par(move(1, 10, 1), move(2, 10, 1))", 21, r"both drive joint 1"),
])
def test_parallel_branches_driving_the_same_joint_are_rejected(spec, text, column, match):
    with pytest.raises(CommandError, match=match) as info:
        compile_command(text, spec)
    assert (info.value.line, info.value.column) == (1, column)


def test_parallel_branches_on_separate_joints_are_accepted():
    # Example 4.2's arm has two actuators: two A moves on joints 1 and 3 share nothing
    cmd = compile_command("par(move(1, 10, 1), move(3, 20, 2))", APA)
    assert isinstance(cmd, Par) and len(cmd.children) == 2
    for text in ("par(wait(1), ptp(0, 0, 0))", "par(lock(2), lock(3))",
                 "par(controller(pid), trajectory(cubic), wait(1))",
                 "par(seq(lock(2), wait(1)), seq(lock(3), wait(2)))"):
        assert isinstance(compile_command(text, APP), Par), text


def test_claims_of_motions_follow_the_joint_roles():
    move_passive = compile_command("move(2, 10, 1)", APP)
    c = claims(move_passive, APP)
    assert c.drives == {"joint 1", "joint 2"}          # P motion: joint 1 drives joint 2
    assert c.holds == {"joint 3", "controller", "trajectory", "gains"}   # 3 stays locked
    c = claims(compile_command("move(3, 10, 1)", APA), APA)
    assert c.drives == {"joint 3"} and "joint 2" in c.holds
    c = claims(compile_command("wait(1)", APP), APP)
    assert c.drives == frozenset() and c.holds == frozenset()


def test_controller_names_a_law_with_its_parameters_and_the_chain_after_it():
    cmd = compile_command("controller(mylaw(kp=[1, 2], kd=0.5), torque_limiter(limit=2), lp)", APP)
    assert isinstance(cmd, SetController)
    assert (cmd.kind, cmd.params) == ("mylaw", (("kp", (1.0, 2.0)), ("kd", 0.5)))
    assert cmd.elements == (ObjectItem("torque_limiter", (("limit", 2.0),)), ObjectItem("lp"))
    assert cmd.describe() == "mylaw(kp=[1, 2], kd=0.5), torque_limiter(limit=2), lp"
    law_only = compile_command("controller(pid)", APP)
    assert (law_only.kind, law_only.params, law_only.elements) == ("pid", (), None)


# ------------------------------------------------------------------ Cartesian points, tours
def test_ptp_xy_takes_metres_or_units_and_refuses_a_point_out_of_reach():
    from uarm_ros.sequencing import PtpXy

    cmd = compile_command("ptp_xy(0.3, 0.4)", APP)
    assert isinstance(cmd, PtpXy) and cmd.point == (0.3, 0.4) and cmd.sequence is None
    cmd = compile_command("ptp_xy(300mm, y=40cm, sequence=[2, 3, 1])", APP)
    assert cmd.point == pytest.approx((0.3, 0.4), rel=1e-15) and cmd.sequence == (1, 2, 0)
    with pytest.raises(CommandError, match=r"ptp_xy: point \(0\.9, 0\.1\) m is out of reach: "
                       r"it is 0\.905539 m from the base and the tip reaches the disk "
                       r"r <= 0\.726 m around it") as exc:
        compile_command("ptp_xy(0.9, 0.1)", APP)
    assert (exc.value.line, exc.value.column) == (1, 1)
    with pytest.raises(CommandError, match=r"ptp_xy: missing"):
        compile_command("ptp_xy(0.3)", APP)
    assert claims(compile_command("ptp_xy(0.3, 0.4)", APP), APP) == \
        claims(compile_command("ptp(0, 0, 0)", APP), APP)


def test_a_tour_is_a_sequence_of_ptp_xy_one_per_point_of_its_file():
    from uarm_ros.sequencing import PtpXy
    from uarm_ros.simulation.cartesian_tour import load_tour

    cmd = compile_command("tour(set_a_symmetric)", APP)
    tour = load_tour(ROOT / "config/tours/set_a_symmetric.yaml")
    assert isinstance(cmd, Seq) and len(cmd.children) == len(tour.points) == 21
    assert all(isinstance(c, PtpXy) for c in cmd.children)
    assert [c.point for c in cmd.children] == [tuple(p) for p in tour.points.tolist()]
    assert cmd.children[2].text == "ptp_xy(0.4677, 0.27) [tour set_a_symmetric point 3]"
    with pytest.raises(CommandError, match=r"tour: no tour 'nowhere': config/tours/nowhere\.yaml: "
                       r"no such file"):
        compile_command("tour(nowhere)", APP)
    with pytest.raises(CommandError, match=r"tour: name: expected the name of a tour file"):
        compile_command("tour(3)", APP)
