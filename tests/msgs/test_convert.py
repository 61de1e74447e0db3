"""Converters between numpy arrays and messages: exact round trips, layouts, every refusal."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

import uarm_msgs_py as um
from uarm_msgs_py import MessageError
from uarm_msgs_py.convert import (
    actuation_to_msg,
    clock_to_msg,
    command_to_msg,
    controlled_names,
    counts_to_msg,
    coupling_to_msg,
    description_to_msg,
    joint_state_to_msg,
    mode_to_msg,
    msg_to_actuation,
    msg_to_counts,
    msg_to_coupling,
    msg_to_joint_state,
    msg_to_mode,
    msg_to_reference,
    msg_to_status,
    names_to_joints,
    reference_to_msg,
    stamp_from_ns,
    stamp_from_seconds,
    stamp_to_ns,
    stamp_to_seconds,
    status_to_msg,
)

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
T = stamp_from_seconds(12.25)


def vectors(n):
    return arrays(np.float64, n, elements=finite)


# ------------------------------------------------------------------ stamps
def test_an_integer_stamp_is_written_into_the_message_own_header():
    """Hot loops stamp with integer ns: no new Time object, the header's own one is set."""
    msg = joint_state_to_msg([0.1], [0.0], [0.0], 12_250_000_007)
    own = msg.header.stamp
    assert (own.sec, own.nanosec) == (12, 250_000_007)
    again = actuation_to_msg([0.5], [False], 13_000_000_000, JointState())
    assert stamp_to_ns(again.header.stamp) == 13_000_000_000
    joint_state_to_msg([0.2], [0.0], [0.0], 14_000_000_000, msg)
    assert msg.header.stamp is own and stamp_to_ns(own) == 14_000_000_000
    with pytest.raises(MessageError, match=r"stamp: -1 ns; must be >= 0"):
        counts_to_msg(np.array([1]), -1)


@settings(max_examples=60)
@given(st.integers(1, 6).flatmap(lambda n: st.tuples(vectors(n), vectors(n), vectors(n))),
       st.permutations(range(6)))
def test_one_stacked_conversion_equals_the_per_field_layout(qs, perm):
    """The message-to-array converters read every field into one (k, n) array: the same
    numbers, in any wire order of the names, as field by field."""
    q, qd, tau = qs
    n = q.size
    order = [i for i in perm if i < n]
    msg = JointState(name=[f"joint{i + 1}" for i in order], position=q[order].tolist(),
                     velocity=qd[order].tolist(), effort=tau[order].tolist())
    back = msg_to_joint_state(msg, n)
    assert back.q.tolist() == q.tolist() and back.qd.tolist() == qd.tolist()
    assert back.tau.tolist() == tau.tolist()
    act = msg_to_actuation(actuation_to_msg(tau, q > 0, T), n)
    assert act.tau.tolist() == tau.tolist() and act.brakes.tolist() == (q > 0).tolist()


def test_stamps_in_seconds_and_nanoseconds():
    s = stamp_from_seconds(1.5)
    assert (s.sec, s.nanosec) == (1, 500_000_000)
    assert stamp_to_seconds(s) == 1.5
    assert stamp_to_ns(stamp_from_ns(3_000_000_007)) == 3_000_000_007
    with pytest.raises(MessageError, match=r"stamp: -1 s; must be a finite time >= 0"):
        stamp_from_seconds(-1)
    with pytest.raises(MessageError, match="must be a finite time"):
        stamp_from_seconds(math.nan)
    with pytest.raises(MessageError, match=r"stamp: -5 ns; must be >= 0"):
        stamp_from_ns(-5)


@given(st.integers(0, 2**62))
def test_nanosecond_stamps_round_trip_exactly(ns):
    assert stamp_to_ns(stamp_from_ns(ns)) == ns


# ------------------------------------------------------------- joint states
@given(st.integers(2, 6).flatmap(lambda n: st.tuples(vectors(n), vectors(n), vectors(n))))
@settings(max_examples=50, deadline=None)
def test_joint_states_round_trip_exactly(qqt):
    q, qd, tau = qqt
    msg = joint_state_to_msg(q, qd, tau, T)
    assert list(msg.name) == [f"joint{i}" for i in range(1, q.size + 1)]
    back = msg_to_joint_state(msg, q.size)
    assert back.t == 12.25
    for a, b in ((back.q, q), (back.qd, qd), (back.tau, tau)):
        assert b.dtype == np.float64 and np.array_equal(a, b)


def test_joint_state_fields_are_copies_and_messages_can_be_reused():
    msg = joint_state_to_msg([1.0, 2.0], [0.0, 0.0], [0.5, 0.0], T)
    out = msg_to_joint_state(msg, 2)
    out.q[0] = 99.0
    assert msg.position[0] == 1.0
    again = joint_state_to_msg([3.0, 4.0], [1.0, 1.0], [0.0, 0.0], stamp_from_seconds(2.0), msg)
    assert again is msg and list(msg.position) == [3.0, 4.0] and msg.header.stamp.sec == 2


def test_joint_states_in_another_order_are_reordered():
    msg = JointState(name=["joint2", "joint1"], position=[2.0, 1.0], velocity=[20.0, 10.0],
                     effort=[0.0, 5.0])
    back = msg_to_joint_state(msg, 2)
    assert back.q.tolist() == [1.0, 2.0] and back.qd.tolist() == [10.0, 20.0]
    assert back.tau.tolist() == [5.0, 0.0]


@pytest.mark.parametrize(("msg", "match"), [
    (JointState(name=["joint1", "elbow"], position=[0.0, 0.0], velocity=[0.0, 0.0],
                effort=[0.0, 0.0]), r"joint names \['joint1', 'elbow'\]; expected 2 joints"),
    (JointState(name=["joint1"], position=[0.0], velocity=[0.0], effort=[0.0]),
     r"expected 2 joints"),
    (JointState(name=["joint1", "joint2"], position=[0.0, 0.0], velocity=[], effort=[0.0, 0.0]),
     r"joint state velocity: 0 values for 2 joints"),
])
def test_malformed_joint_states_are_refused(msg, match):
    with pytest.raises(MessageError, match=match):
        msg_to_joint_state(msg, 2)


def test_joint_state_arrays_must_match():
    with pytest.raises(MessageError, match=r"qd: expected 3 values \(one per joint\), got shape"):
        joint_state_to_msg([0, 0, 0], [0, 0], [0, 0, 0], T)


# ------------------------------------------------------------------ counts
def test_counts_round_trip_as_integers():
    counts = np.array([0, -4096, 2**40], dtype=np.int64)
    msg = counts_to_msg(counts, T)
    assert list(msg.velocity) == [] and list(msg.effort) == []
    back = msg_to_counts(msg, 3)
    assert back.counts.dtype == np.int64 and np.array_equal(back.counts, counts)
    assert back.t == 12.25 and back.tau is None


def test_counts_carry_the_applied_torque_when_given():
    msg = counts_to_msg(np.array([3, 0], dtype=np.int64), T, tau=[1.5, 0.0])
    assert list(msg.effort) == [1.5, 0.0]
    assert msg_to_counts(msg, 2).tau.tolist() == [1.5, 0.0]
    with pytest.raises(MessageError, match=r"tau: expected 2 values \(one per joint\)"):
        counts_to_msg(np.array([3, 0], dtype=np.int64), T, tau=[1.5])


def test_bad_counts_are_refused():
    with pytest.raises(MessageError, match="expected a 1-D integer array, got float64"):
        counts_to_msg(np.array([0.5, 1.0]), T)
    with pytest.raises(MessageError, match=r"beyond 2\*\*53"):
        counts_to_msg(np.array([2**60, 0]), T)
    msg = JointState(name=["joint1", "joint2"], position=[1.0, 2.5])
    with pytest.raises(MessageError, match=r"\[1.0, 2.5\] are not whole counts"):
        msg_to_counts(msg, 2)


# --------------------------------------------------------------- actuation
def test_actuation_carries_torque_and_brakes_per_joint():
    msg = actuation_to_msg([0.7, 0.0, 0.0], [False, True, False], T)
    assert list(msg.effort) == [0.7, 0.0, 0.0] and list(msg.position) == [0.0, 1.0, 0.0]
    back = msg_to_actuation(msg, 3)
    assert back.tau.tolist() == [0.7, 0.0, 0.0]
    assert back.brakes.dtype == np.bool_ and back.brakes.tolist() == [False, True, False]
    assert msg_to_actuation(actuation_to_msg([0, 0], np.array([1, 0]), T), 2).brakes.tolist() \
        == [True, False]


def test_bad_brake_commands_are_refused():
    with pytest.raises(MessageError, match=r"brakes: \[0.5, 1.0\]; each flag must be True/False"):
        actuation_to_msg([0, 0], [0.5, 1.0], T)
    with pytest.raises(MessageError, match="expected 2 flags"):
        actuation_to_msg([0, 0], [True], T)
    msg = JointState(name=["joint1", "joint2"], effort=[0.0, 0.0], position=[0.0, 0.3])
    with pytest.raises(MessageError, match=r"each must be 1.0 \(engage\) or 0.0"):
        msg_to_actuation(msg, 2)


# --------------------------------------------------------------- reference
def test_references_of_joints_and_of_the_tip():
    names = controlled_names((1, 2))
    assert names == ("joint2", "joint3") and names_to_joints(names) == (1, 2)
    msg = reference_to_msg(names, [0.1, 0.2], [1.0, 2.0], [-1.0, 0.5], T)
    assert isinstance(msg, JointTrajectory) and len(msg.points) == 1
    back = msg_to_reference(msg)
    assert back.names == names and back.t == 12.25
    assert back.q.tolist() == [0.1, 0.2] and back.qdd.tolist() == [-1.0, 0.5]
    again = reference_to_msg(("x",), [0.3], [0.0], [0.0], T, msg)
    assert again is msg and msg_to_reference(msg).names == ("x",)


@pytest.mark.parametrize(("names", "match"), [
    ((), "no controlled coordinate"),
    (("joint1", "joint1"), "names a coordinate twice"),
    (("x", "joint1"), "mixes joints and Cartesian coordinates"),
    (("elbow",), "'elbow' is not a joint name"),
    (("joint0",), "'joint0' is not a joint name"),
])
def test_bad_reference_names_are_refused(names, match):
    with pytest.raises(MessageError, match=match):
        reference_to_msg(names, [0.0] * len(names), [0.0] * len(names), [0.0] * len(names), T)


def test_malformed_references_are_refused():
    msg = reference_to_msg(("joint1",), [0.0], [0.0], [0.0], T)
    msg.points[0].accelerations = []
    with pytest.raises(MessageError, match="reference accelerations: 0 values for 1"):
        msg_to_reference(msg)
    msg.points = []
    with pytest.raises(MessageError, match="0 points; expected exactly one"):
        msg_to_reference(msg)


# ---------------------------------------------------------------- coupling
def test_coupling_index_as_a_stamped_scalar():
    back = msg_to_coupling(coupling_to_msg(0.0123, T))
    assert back == (12.25, 0.0123)
    assert math.isnan(msg_to_coupling(coupling_to_msg(math.nan, T)).rho_tau)
    with pytest.raises(MessageError, match=r"expected name \['rho_tau'\] and one position"):
        msg_to_coupling(JointState(name=["joint1"], position=[0.0]))


# ---------------------------------------------------------------- text topics
def test_text_topics_round_trip():
    ev = um.StatusEvent(4, "ptp(90, 90, 90)", um.State.FAILED, "M_ua singular", "1:1 ptp")
    assert msg_to_status(status_to_msg(ev)) == ev
    mode = um.Mode(controller="vsc", strategy="P", controlled=(1,), locked=(2,))
    assert msg_to_mode(mode_to_msg(mode)) == mode
    assert command_to_msg("wait(1)").data == "wait(1)"
    with pytest.raises(MessageError, match="command: 3 is not a string"):
        command_to_msg(3)  # type: ignore[arg-type]
    assert description_to_msg("<robot/>").data == "<robot/>"
    assert stamp_to_seconds(clock_to_msg(T).clock) == 12.25


# ------------------------------------------------------------------- names
def test_the_fixed_topic_names_of_issue_4():
    assert um.JOINT_STATES == "/uarm/joint_states"
    assert um.SEQUENCER_COMMAND == "/uarm/sequencer/command"
    assert um.SEQUENCER_STATUS == "/uarm/sequencer/status"
    spec = um.topic(um.JOINT_STATES)
    assert (spec.msgtype, spec.qos) == ("sensor_msgs/msg/JointState", "state")
    assert um.topic(um.SEQUENCER_COMMAND).qos == "command"
    assert um.topic(um.SEQUENCER_STATUS).qos == "status"


def test_every_topic_is_unique_typed_and_recordable():
    from rosbags.typesys import Stores, get_typestore

    from uarm_msgs_py.qos import PROFILES

    store = get_typestore(Stores.ROS2_JAZZY)
    names = [t.name for t in um.TOPICS]
    assert len(set(names)) == len(names)
    for spec in um.TOPICS:
        assert spec.name.startswith(("/uarm/", "/lockstep/")) or spec.name == "/clock"
        assert spec.qos in PROFILES
        assert spec.msgtype in store.fielddefs, spec.msgtype    # rosbags can write it
        package, _, name = spec.msgtype.split("/")
        module = __import__(f"{package}.msg", fromlist=[name])
        assert hasattr(module, name)
    table = um.topic_table_markdown().splitlines()
    assert len(table) == 2 + len(um.TOPICS)
    assert all(row.count("|") == 7 for row in table)      # no stray '|' inside a cell
    with pytest.raises(KeyError, match="'/uarm/nope' is not a topic of the graph"):
        um.topic("/uarm/nope")


def test_joint_names():
    assert um.joint_names(3) == ("joint1", "joint2", "joint3") and um.joint_name(0) == "joint1"
    with pytest.raises(ValueError, match="must be an integer >= 1"):
        um.joint_names(0)


def test_vocabularies_match_the_core():
    from uarm_ros.model import Strategy

    assert um.STRATEGIES == tuple(s.value for s in Strategy)


def test_importing_the_package_loads_no_ros_until_asked():
    code = ("import sys, uarm_msgs_py, uarm_msgs_py.status, uarm_msgs_py.mode\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'sensor_msgs', 'std_msgs')))\n"
            "uarm_msgs_py.STATE_QOS\n"
            "print('rclpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "True"]
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        um.nope  # noqa: B018
