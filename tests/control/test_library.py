"""The control-object library: built-ins and entry points found by name, parameters checked
against their declared ranges, refusals that say why, the chain after the law."""

from __future__ import annotations

import numpy as np
import pytest

from tests.control import plugins
from uarm_msgs_py.mode import ObjectItem, parse_object
from uarm_ros.control import TorqueLimiter
from uarm_ros.control.gains import GainsTable
from uarm_ros.control.library import Chain, Library, LibraryError, PluginLaws, parse_chain, probe
from uarm_ros.model import JointRoles

ROLES = JointRoles.parse("3APP", n=3)
GAINS = GainsTable.from_files("config/gains/table4_11.yaml")


@pytest.fixture
def lib():
    return Library(plugins.entry_points)


def test_the_built_ins_and_the_plug_ins_are_found_by_name(lib):
    assert lib.names("control_laws") == ["vsc", "pid", "build_fails", "missing", "not_a_law",
                                         "update_fails", "zero"]
    assert lib.names("chain") == ["torque_limiter", "element_fails", "scale"]
    assert lib.names("trajectories") == ["setpoint", "linear", "cubic", "quintic", "offset"]
    spec = lib.spec("control_laws", "zero")
    assert spec.origin == "entry point tests.control.plugins:ZeroLaw"
    assert spec.doc.startswith("u = qdd_d + kd (qd_d - qd) + kp (q_d - q): a PD law")
    assert Library(lambda group: []).names("chain") == ["torque_limiter"]   # no plug-ins


def test_an_unknown_name_is_refused_with_the_names_known(lib):
    with pytest.raises(LibraryError, match=r"lqr: no control law of that name; known: vsc, pid, "
                                           r"build_fails, .*zero \(plug-ins: entry points of "
                                           r"group 'uarm_ros.control_laws'\)"):
        lib.spec("control_laws", "lqr")


def test_an_entry_point_that_does_not_load_is_refused(lib):
    with pytest.raises(LibraryError, match=r"missing: its entry point "
                                           r"'tests.control.plugins:NoSuchClass' does not load: "
                                           r"AttributeError"):
        lib.spec("control_laws", "missing")


@pytest.mark.parametrize("text, why", [
    ("torque_limiter(limit=0)", r"torque_limiter: limit: 0 N m is out of range; allowed "
                                r"\(0, inf\] N m"),
    ("torque_limiter(limit=[1, 2, 3])", r"limit: 3 values; give one value or 1"),
    ("torque_limiter(max=3)", r"unknown parameter\(s\) \['max'\]; it takes limit \(\(0, inf\] N m\)"),
    ("scale(factor=[0.5, 0.5])", r"scale: factor: 2 values; give one value"),
    ("scale(factor=1.5)", r"scale: factor: 1.5 is out of range; allowed \[0, 1\]"),
])
def test_bad_parameters_are_refused_with_the_allowed_range(lib, text, why):
    with pytest.raises(LibraryError, match=why):
        lib.elements([parse_object(text)], 1)


def test_a_law_whose_constructor_raises_is_refused_with_its_error(lib):
    laws = lib.law_source(ObjectItem("build_fails"), GAINS)
    with pytest.raises(LibraryError, match=r"build_fails: refused when built: RuntimeError: no "
                                           r"hardware for this law"):
        laws.law(ROLES.motion(controlled=ROLES.active))
    with pytest.raises(LibraryError, match=r"not_a_law: built <.*NotALaw.*>, not a control law of "
                                           r"1 coordinates"):
        lib.law_source(ObjectItem("not_a_law"), GAINS).law(ROLES.motion(controlled=(0,)))
    with pytest.raises(LibraryError, match=r"vsc: takes its gains from the gains files"):
        lib.law_source(ObjectItem("vsc", (("gamma", 1.0),)), GAINS)


def test_a_plug_in_law_is_built_per_motion_with_its_parameters(lib):
    laws = lib.law_source(parse_object("zero(kp=[3, 5])"), GAINS)
    assert isinstance(laws, PluginLaws)
    two = JointRoles.parse("3AAP", n=3).motion(controlled=(0, 1))   # 2 controlled coordinates
    law = laws.law(two)
    assert law.n == 2 and law.kp.tolist() == [3.0, 5.0]
    assert laws.law(two) is not law                              # a fresh one each motion
    with pytest.raises(LibraryError, match=r"zero: kp: 2 values; give one value or 1"):
        laws.law(ROLES.motion(controlled=(0,)))
    assert laws.key("P", phase=2) == "P"                         # one law for every strategy


def test_the_chain_applies_its_elements_in_order_and_reports_the_limiter(lib):
    items = [parse_object("torque_limiter(limit=15)"), parse_object("scale(factor=0.5)")]
    chain = Chain(lib.elements(items, 1), items)
    tau, limited = chain.limit(np.array([20.0]), (1,), 0.0)
    assert tau.tolist() == [7.5] and limited == (1,) and chain.count == 1
    tau, limited = chain.limit(np.array([-4.0]), (1,), 0.001)
    assert tau.tolist() == [-2.0] and limited == () and chain.count == 1
    assert chain.describe() == "torque_limiter(limit=15), scale(factor=0.5)"
    chain.replace((TorqueLimiter(1.0),), [parse_object("torque_limiter(limit=1)")])
    assert chain.limit(np.array([20.0]), (1,), 0.002)[0].tolist() == [1.0]


def test_the_chains_torque_limit_is_the_smallest_of_its_limiters(lib):
    """What the guard is told the motors get: per active joint, the smallest limit."""
    assert Chain().torque_limit(2) is None
    chain = Chain((TorqueLimiter([15.0, 4.0]), TorqueLimiter(10.0)))
    assert chain.torque_limit(2).tolist() == [10.0, 4.0]


def test_the_probe_refuses_an_object_raising_in_its_first_update(lib):
    motion = ROLES.motion(controlled=(0,))
    q = np.zeros(3)
    probe(lib.law_source(ObjectItem("zero"), GAINS), lib.elements([ObjectItem("scale")], 1),
          motion, 0.0, q, q)                                     # fine: no error
    with pytest.raises(LibraryError, match=r"update_fails.*raised in its first update: "
                                           r"ZeroDivisionError: division by zero in the law"):
        probe(lib.law_source(ObjectItem("update_fails"), GAINS), (), motion, 0.0, q, q)
    with pytest.raises(LibraryError, match=r"raised in its first update: ValueError: filter "
                                           r"state corrupt"):
        probe(None, lib.elements([ObjectItem("element_fails")], 1), motion, 0.0, q, q)


def test_a_configured_chain_is_parsed_and_checked(lib):
    law, rest = parse_chain(["pid", "torque_limiter(limit=[2])", "scale"], lib, 1)
    assert law == ObjectItem("pid") and [r.text() for r in rest] == ["torque_limiter(limit=[2])",
                                                                     "scale"]
    with pytest.raises(LibraryError, match=r"chain: empty"):
        parse_chain([], lib, 1)
    with pytest.raises(LibraryError, match=r"scale: no control law of that name"):
        parse_chain(["scale"], lib, 1)      # the first is the law


def test_trajectory_objects_are_built_by_name(lib):
    cubic = lib.trajectory(ObjectItem("cubic"), [0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]])
    assert cubic.sample(1.0).q.tolist() == pytest.approx([1.0], abs=1e-12)
    quintic = lib.trajectory(ObjectItem("quintic"), [0.0, 2.0], [[0.0], [1.0]])
    assert quintic.sample(1.0).q.tolist() == pytest.approx([0.5], abs=1e-12)   # symmetric
    assert lib.trajectory(ObjectItem("setpoint"), [0.5], [[0.3]]).sample(0.0).q.tolist() == [0.3]
    with pytest.raises(LibraryError, match=r"linear: times must increase strictly: times\[0\] = "
                                           r"0.0 s, times\[1\] = 0.0 s"):
        lib.trajectory(ObjectItem("linear"), [0.0, 0.0], [[0.0], [1.0]])
