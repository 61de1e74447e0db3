"""The lockstep protocol's rules (uarm_ros.lockstep.protocol), tick by tick, on the graph of
issue 4: plant and servo chain at 1 kHz, trajectory at 100 Hz, sequencer at 50 Hz."""

from __future__ import annotations

import pytest

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    CONTROLLER_ACTUATION,
    ENCODER_COUNTS,
    JOINT_STATES,
    MODE_REQUEST,
    REFERENCE,
    TRAJECTORY_GOAL,
    TRAJECTORY_STATUS,
)
from uarm_ros.lockstep.protocol import (
    MASTER,
    Done,
    Epoch,
    Join,
    Member,
    Schedule,
    delay0_cycle,
    first_due,
    period_of,
)

ACT, CTRL, COUNTS, JS = ACTUATOR_ACTUATION, CONTROLLER_ACTUATION, ENCODER_COUNTS, JOINT_STATES
DT = 1_000_000


def graph(enc=1, ctl=1, act=1, with_controller=True, since=0):
    members = [
        Member(MASTER, 1, 0, {ACT: 0}, (COUNTS,)),
        Member("encoder", enc, 0, {COUNTS: 0}, (JS,)),
        Member("actuator", act, 0, {CTRL: 0}, (ACT,)),
        Member("trajectory", 10, since, {JS: 0}, (REFERENCE,), (TRAJECTORY_STATUS,),
               (TRAJECTORY_GOAL, MODE_REQUEST)),
        Member("sequencer", 20, 0, {JS: 1}, (), (TRAJECTORY_GOAL, MODE_REQUEST),
               (TRAJECTORY_STATUS,)),
    ]
    if with_controller:
        members.append(Member("controller", ctl, 0, {JS: 0, REFERENCE: 0}, (CTRL,)))
    return Schedule(Epoch(1, 0, 0, DT, {m.name: m for m in members}))


def test_a_cycle_reads_the_producers_message_of_the_right_tick():
    s = graph()
    assert s.required_tick(REFERENCE, 37, 0) == 30     # the 100 Hz reference of t = 30 ms
    assert s.required_tick(REFERENCE, 40, 0) == 40     # same tick: waits for the new one
    assert s.required_tick(JS, 40, 1) == 39            # delay 1: the previous tick's
    assert s.required_tick(JS, 0, 1) is None           # nothing before tick 0
    assert s.required_tick("/uarm/nobody", 5, 0) is None
    late = graph(since=30)                              # trajectory due from tick 30 only
    assert late.required_tick(REFERENCE, 25, 0) is None and late.required_tick(REFERENCE, 31, 0) == 30


def test_the_servo_chain_sends_no_done_and_event_producers_only_when_counts_are_read():
    """The servo chain's completion is implied by the actuation the plant waits for. The
    trajectory's statuses are read by the 50 Hz sequencer only: its Done is owed at its
    cycles just before a sequencer cycle (10, 30, 50), not at 0, 20, 40 (its reference,
    read by the controller at the same tick, implies its completion there). The
    sequencer's goals are read by the trajectory at its next cycle: one Done per cycle."""
    s = graph()
    for k in range(0, 60):
        assert s.implied("encoder", k) and s.implied("controller", k) and s.implied("actuator", k)
        expected = {"sequencer"} if k % 20 == 0 else {"trajectory"} if k % 20 == 10 else set()
        assert s.waits_for(k) == expected, k
    assert s.implied("trajectory", 10) and not s.implied("sequencer", 20)
    assert s.owes_done("trajectory", 30) and not s.owes_done("trajectory", 40)


def test_a_1khz_controller_with_statuses_owes_one_done_per_sequencer_cycle():
    """Issue 12: the controller's per-tick Done carried nothing; now it is sent at the tick
    before each 50 Hz sequencer cycle, where its status counts must be known."""
    members = [
        Member(MASTER, 1, 0, {ACT: 0}, (COUNTS,)),
        Member("encoder", 1, 0, {COUNTS: 0}, (JS,)),
        Member("actuator", 1, 0, {CTRL: 0}, (ACT,)),
        Member("controller", 1, 0, {JS: 0}, (CTRL,), ("/status",), ("/goal",)),
        Member("sequencer", 20, 0, {JS: 1}, (), ("/goal",), ("/status",)),
    ]
    s = Schedule(Epoch(1, 0, 0, DT, {m.name: m for m in members}))
    owed = [k for k in range(100) if s.owes_done("controller", k)]
    assert owed == [19, 39, 59, 79, 99]
    assert all(s.implied("controller", k) for k in range(100))
    assert [k for k in range(100) if s.owes_done("sequencer", k)] == [0, 20, 40, 60, 80]
    assert s.waits_for(19) == {"controller"} and s.waits_for(18) == set()


def test_a_faster_encoder_owes_a_done_at_the_ticks_no_consumer_reads_it():
    s = graph(enc=1, ctl=2, act=2)
    assert s.implied("encoder", 4) and s.waits_for(4) == set()
    assert not s.implied("encoder", 5) and s.waits_for(5) == {"encoder"}
    assert s.waits_for(10) == {"trajectory"}


def test_without_a_controller_the_actuator_needs_a_tick_signal():
    s = graph()
    assert all(s.signalled(n) for n in ("encoder", "controller", "actuator", "trajectory"))
    assert not s.signalled("sequencer")                # delay-1 input only
    assert [k for k in range(41) if s.tick_signal(k)] == [0, 20, 40]
    s = graph(with_controller=False)
    assert not s.signalled("actuator")                 # nobody produces its input
    assert all(s.tick_signal(k) for k in range(5))


def test_delay0_cycles_are_found_and_the_plant_breaks_the_servo_loop():
    s = graph()
    assert delay0_cycle(s.members) is None             # plant -> ... -> actuator -> plant
    a = Member("a", 1, 0, {"/y": 0}, ("/x",))
    b = Member("b", 1, 0, {"/x": 0}, ("/y",))
    assert delay0_cycle({"a": a, "b": b}) in (["a", "b", "a"], ["b", "a", "b"])
    b1 = Member("b", 1, 0, {"/x": 1}, ("/y",))
    assert delay0_cycle({"a": a, "b": b1}) is None


def test_periods_must_divide_the_plant_rate():
    assert period_of(1000.0, DT) == 1 and period_of(500.0, DT) == 2 and period_of(50.0, DT) == 20
    with pytest.raises(MessageError, match=r"rate 300 Hz does not divide the plant rate 1000 Hz"):
        period_of(300.0, DT)
    with pytest.raises(MessageError, match=r"rate 2000 Hz does not divide"):
        period_of(2000.0, DT)
    assert first_due(10, 0) == 0 and first_due(10, 1) == 10 and first_due(10, 20) == 20


def test_messages_round_trip_and_refuse_garbage():
    j = Join("encoder", "s1", 500.0, {COUNTS: 0}, (JS,), (), ("/e",), leave=True)
    assert Join.from_json(j.to_json()) == j
    e = graph().epoch
    back = Epoch.from_json(e.to_json())
    assert back.members == dict(e.members) and back.dt_ns == DT
    d = Done("sequencer", "s2", 40, 3, {TRAJECTORY_GOAL: 2}, hold=True)
    assert Done.from_json(d.to_json()) == d
    with pytest.raises(MessageError, match="lockstep join: not JSON"):
        Join.from_json("{")
    with pytest.raises(MessageError, match=r"lockstep join: rate_hz -1.0; must be > 0"):
        Join.from_json('{"node": "a", "session": "s", "rate_hz": -1}')
    with pytest.raises(MessageError, match=r"inputs \{'/x': 2\}; expected topic -> delay 0 or 1"):
        Join.from_json('{"node": "a", "session": "s", "rate_hz": 1, "inputs": {"/x": 2}}')
    with pytest.raises(MessageError, match="lockstep epoch"):
        Epoch.from_json('{"version": 1}')
    with pytest.raises(MessageError, match="lockstep done"):
        Done.from_json('{"node": "a"}')
