"""The executor tick by tick against a fake robot: lifecycle events, sequence and parallel
semantics (py_trees: a parallel fails when a branch fails and stops the others), queueing,
abort mid-motion, rejected commands, robot refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.sequencing.fake_robot import FakeRobot
from uarm_msgs_py.status import StatusEvent, parse_status
from uarm_ros.model import Arm
from uarm_ros.sequencing import ArmSpec, Executor, Robot
from uarm_ros.units import deg_to_rad

ROOT = Path(__file__).resolve().parents[2]
UARM3 = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")
APP = ArmSpec.from_arm(UARM3, "3APP")      # Example 4.3: joint 1 active, 2 and 3 passive
APA = ArmSpec.from_arm(UARM3, "3APA")      # Example 4.2: joints 1 and 3 active


class Rig:
    def __init__(self, arm: ArmSpec = APP) -> None:
        self.robot = FakeRobot()
        self.events: list[StatusEvent] = []
        self.ex = Executor(self.robot, arm, self.events.append)

    def take(self) -> list[tuple]:
        """Events since the last call, as (id, state, task, message)."""
        out = [(e.id, e.state.value, e.task, e.message) for e in self.events]
        self.events.clear()
        return out

    def states(self) -> list[tuple]:
        return [(i, s, t) for i, s, t, _ in self.take()]


def test_fake_robot_implements_the_protocol():
    assert isinstance(FakeRobot(), Robot)


def test_a_ptp_runs_through_its_lifecycle():
    rig = Rig()
    job = rig.ex.submit("ptp(90, 90, 90)")
    assert job == 1 and rig.take() == [(1, "accepted", None, "")]
    assert rig.robot.calls == []                       # nothing moves before a tick
    rig.ex.tick(0.0)
    assert rig.take() == [(1, "running", None, "")]
    (call,) = rig.robot.calls
    assert call[0] == "start_ptp" and call[2] is None
    assert call[1] == pytest.approx(tuple(deg_to_rad([90, 90, 90])), rel=1e-15)
    handle = rig.robot.running()[0]
    rig.ex.tick(0.01)
    assert rig.take() == []
    rig.robot.progress(handle, "phase 1/3: P motion of joint 2")
    rig.ex.tick(0.02)
    rig.ex.tick(0.03)                                  # the same message is reported once
    assert rig.take() == [(1, "running", "1:1 ptp(90, 90, 90)", "phase 1/3: P motion of joint 2")]
    rig.robot.finish(handle, "reached the set-point")
    rig.ex.tick(0.04)
    assert rig.take() == [(1, "succeeded", None, "reached the set-point")]
    assert rig.ex.idle and rig.ex.running is None


def test_every_event_follows_the_status_schema():
    rig = Rig()
    rig.ex.submit("seq(lock(2), move(2, 10, 1)); par(wait(1), unlock(3))")
    rig.ex.submit("ptp(1, 2)")
    for t in range(5):
        rig.ex.tick(t * 0.5)
        for h in rig.robot.running():
            rig.robot.finish(h)
    assert len(rig.events) > 8
    for event in rig.events:
        assert parse_status(event.to_json()) == event


def test_commands_queue_in_order_and_the_next_starts_when_one_ends():
    rig = Rig()
    rig.ex.submit("move(1, 10, 1)")
    rig.ex.tick(0.0)
    rig.ex.submit("wait(1)")
    rig.ex.submit("move(1, 20, 1)")
    assert rig.take()[2:] == [(2, "accepted", None, "queued behind 1 command(s)"),
                              (3, "accepted", None, "queued behind 2 command(s)")]
    assert rig.ex.running == 1 and rig.ex.queued == (2, 3)
    rig.ex.tick(0.5)
    assert rig.take() == [] and len(rig.robot.calls) == 1
    rig.robot.finish(rig.robot.running()[0])
    rig.ex.tick(1.0)                                   # 1 ends, 2 starts in the same tick
    assert rig.states() == [(1, "succeeded", None), (2, "running", None)]
    rig.ex.tick(1.99)
    assert rig.take() == []
    rig.ex.tick(2.0)                                   # wait(1) from t = 1.0
    assert rig.states() == [(2, "succeeded", None), (3, "running", None)]
    assert [c[0] for c in rig.robot.calls] == ["start_move", "start_move"]
    assert rig.robot.calls[1][2] == pytest.approx(deg_to_rad(20), rel=1e-15)


def test_instant_commands_chain_within_one_tick():
    rig = Rig()
    for text in ("controller(pid)", "gains(P, gamma=10, p=20, eps=0.2)", "trajectory(cubic)"):
        rig.ex.submit(text)
    rig.take()
    rig.ex.tick(0.0)
    assert rig.states() == [(1, "running", None), (1, "succeeded", None),
                            (2, "running", None), (2, "succeeded", None),
                            (3, "running", None), (3, "succeeded", None)]
    assert rig.robot.calls == [("set_controller", "pid"),
                               ("set_gains", "P", {"gamma": 10.0, "p": 20.0, "eps": 0.2}),
                               ("set_trajectory", "cubic")]


def test_a_sequence_runs_children_in_order_with_sub_task_events():
    rig = Rig()
    rig.ex.submit("lock(3); move(2, 10, 1); unlock(3)")
    rig.take()
    rig.ex.tick(0.0)
    assert rig.states() == [(1, "running", None),
                            (1, "running", "1:1 lock(3)"), (1, "succeeded", "1:1 lock(3)"),
                            (1, "running", "1:10 move(2, 10, 1)")]
    assert [c[0] for c in rig.robot.calls] == ["lock", "start_move"]
    rig.ex.tick(0.1)
    assert rig.take() == [] and ("unlock", (2,)) not in rig.robot.calls
    rig.robot.finish(rig.robot.running()[0], "at 10 deg")
    rig.ex.tick(0.2)
    assert rig.take() == [(1, "succeeded", "1:10 move(2, 10, 1)", "at 10 deg"),
                          (1, "running", "1:26 unlock(3)", ""),
                          (1, "succeeded", "1:26 unlock(3)", "unlocked joint(s) [3]"),
                          (1, "succeeded", None, "3 task(s) done")]
    assert rig.robot.calls[-1] == ("unlock", (2,))


def test_a_sequence_fails_at_its_first_failing_child():
    rig = Rig()
    rig.ex.submit("seq(move(2, 10, 1), unlock(3))")
    rig.ex.tick(0.0)
    rig.take()
    rig.robot.fail(rig.robot.running()[0], "M_ua is singular at q = [0, 0, 0] deg")
    rig.ex.tick(0.1)
    assert rig.take() == [
        (1, "failed", "1:5 move(2, 10, 1)", "M_ua is singular at q = [0, 0, 0] deg"),
        (1, "failed", None, "1:5 move(2, 10, 1) failed: M_ua is singular at q = [0, 0, 0] deg")]
    assert not any(c[0] == "unlock" for c in rig.robot.calls)


def test_a_parallel_succeeds_when_every_branch_has():
    rig = Rig(APA)
    rig.ex.submit("par(move(1, 10, 1), move(3, 20, 2), wait(0.5))")
    rig.take()
    rig.ex.tick(0.0)
    assert [c[:2] for c in rig.robot.calls] == [("start_move", 0), ("start_move", 2)]
    rig.take()
    rig.ex.tick(0.5)
    assert rig.states() == [(1, "succeeded", "1:37 wait(0.5)")]
    rig.robot.finish(rig.robot.handle_of("start_move", 2))
    rig.ex.tick(0.6)
    assert rig.states() == [(1, "succeeded", "1:21 move(3, 20, 2)")]
    rig.robot.finish(rig.robot.handle_of("start_move", 0))
    rig.ex.tick(0.7)
    assert rig.states() == [(1, "succeeded", "1:5 move(1, 10, 1)"), (1, "succeeded", None)]
    assert rig.robot.cancelled == []


def test_a_parallel_fails_when_a_branch_fails_and_stops_the_others():
    rig = Rig(APA)
    rig.ex.submit("par(move(1, 10, 1), move(3, 20, 2), wait(5))")
    rig.ex.tick(0.0)
    rig.take()
    first, second = rig.robot.handle_of("start_move", 0), rig.robot.handle_of("start_move", 2)
    rig.robot.fail(second, "joint 3 hit its limiter")
    rig.ex.tick(0.1)
    events = rig.take()
    assert events == [
        (1, "failed", "1:21 move(3, 20, 2)", "joint 3 hit its limiter"),
        (1, "aborted", "1:5 move(1, 10, 1)", "stopped: branch 2 (1:21 move(3, 20, 2)) failed"),
        (1, "aborted", "1:37 wait(5)", "stopped: branch 2 (1:21 move(3, 20, 2)) failed"),
        (1, "failed", None, "branch 2 (1:21 move(3, 20, 2)) failed: joint 3 hit its limiter; "
                            "stopped the other branches")]
    assert rig.robot.cancelled == [first]              # the running sibling motion is stopped
    assert rig.ex.idle


def test_nested_lists_run_as_written():
    rig = Rig()
    rig.ex.submit("seq(ptp(0, 0, 0), par(seq(wait(1), lock(2)), wait(2)), unlock(2))")
    rig.ex.tick(0.0)
    rig.robot.finish(rig.robot.running()[0])
    rig.take()
    rig.ex.tick(1.0)                       # ptp done: both par branches start now
    rig.ex.tick(2.0)                       # wait(1) done, lock(2) runs; wait(2) not yet
    assert ("lock", (1,)) in rig.robot.calls and ("unlock", (1,)) not in rig.robot.calls
    rig.ex.tick(3.0)                       # wait(2) done: par done, unlock runs, all done
    assert rig.robot.calls[-1] == ("unlock", (1,))
    assert rig.events[-1].state.value == "succeeded" and rig.events[-1].task is None


def test_abort_mid_motion_stops_the_running_and_the_queued_commands():
    rig = Rig()
    rig.ex.submit("seq(lock(3), move(2, 45, 2))")
    rig.ex.tick(0.0)
    rig.ex.submit("ptp(0, 0, 0)")
    handle = rig.robot.running()[0]
    rig.take()
    job = rig.ex.submit("abort()")
    assert job == 3
    # the abort is accepted and running first, then what it stops, then its end
    assert rig.take() == [
        (3, "accepted", None, ""), (3, "running", None, ""),
        (1, "aborted", "1:14 move(2, 45, 2)", "aborted by command 3 (abort())"),
        (1, "aborted", None, "aborted by command 3 (abort())"),
        (2, "aborted", None, "aborted by command 3 (abort()) before it started"),
        (3, "succeeded", None, "stopped 2 command(s); every brake engaged")]
    assert rig.robot.calls[-2:] == [("cancel", handle), ("hold",)]
    assert rig.ex.idle
    rig.ex.tick(0.1)
    assert rig.take() == [] and sum(c[0] == "start_ptp" for c in rig.robot.calls) == 0


def test_abort_when_idle_holds_the_arm():
    rig = Rig()
    rig.ex.submit("abort()")
    assert rig.take()[-1] == (1, "succeeded", None, "stopped 0 command(s); every brake engaged")
    assert rig.robot.held == 1


def test_abort_fails_when_the_arm_cannot_be_held():
    rig = Rig()
    rig.robot.refuse["hold"] = "actuator node not answering"
    rig.ex.submit("abort()")
    assert rig.take()[-1] == (1, "failed", None,
                              "could not hold the arm: actuator node not answering")


def test_executor_abort_without_a_command():
    rig = Rig()
    rig.ex.submit("wait(10)")
    rig.ex.submit("wait(10)")
    rig.ex.tick(0.0)
    rig.take()
    rig.ex.abort("sequencer shutting down")
    assert rig.take() == [(1, "aborted", None, "sequencer shutting down"),
                          (2, "aborted", None, "sequencer shutting down before it started")]
    assert rig.robot.held == 1 and rig.ex.idle


def test_a_rejected_command_reports_line_and_column_and_changes_nothing():
    rig = Rig()
    rig.ex.submit("wait(10)")
    rig.ex.tick(0.0)
    rig.take()
    job = rig.ex.submit("seq(wait(1),\n    ptp(0, 130, 0))")
    assert rig.take() == [(2, "rejected", None, "line 2, column 12: ptp: target: 130 deg is "
                                                "outside the limits of joint 2, [-120, 120] deg")]
    assert job == 2 and rig.ex.queued == () and rig.ex.running == 1
    assert rig.ex.submit("par(move(1, 1, 1), move(2, 1, 1))") == 3
    (event,) = rig.take()
    assert event[1] == "rejected" and "both drive joint 1" in event[3]
    assert event[3].startswith("line 1, column 20: ")


def test_a_robot_refusal_fails_the_command_and_the_queue_goes_on():
    rig = Rig()
    rig.robot.refuse["start_ptp"] = "joint 2 is not controllable from here (rho_tau = 0)"
    rig.ex.submit("ptp(10, 20, 30)")
    rig.ex.submit("lock(2)")
    rig.take()
    rig.ex.tick(0.0)
    assert rig.take() == [
        (1, "running", None, ""),
        (1, "failed", None, "joint 2 is not controllable from here (rho_tau = 0)"),
        (2, "running", None, ""), (2, "succeeded", None, "locked joint(s) [2]")]


def test_an_instant_refusal_fails_its_task():
    rig = Rig()
    rig.robot.refuse["unlock"] = "joint 3 brake does not answer"
    rig.ex.submit("unlock(3)")
    rig.ex.tick(0.0)
    assert rig.take()[-1] == (1, "failed", None, "joint 3 brake does not answer")


def test_an_internal_error_fails_the_command_holds_and_keeps_serving():
    rig = Rig()

    class Broken(FakeRobot):
        def motion_status(self, handle):
            raise KeyError(handle)

    rig.robot = Broken()
    rig.ex = Executor(rig.robot, APP, rig.events.append)
    rig.ex.submit("move(1, 10, 1)")
    rig.ex.submit("lock(2)")
    rig.take()
    rig.ex.tick(0.0)
    events = rig.take()
    assert events[1][:3] == (1, "failed", None)
    assert events[1][3].startswith("internal error: KeyError: ")
    assert events[1][3].endswith("; the arm is held on its brakes")
    assert ("hold",) in rig.robot.calls and rig.robot.cancelled != []
    assert events[-1] == (2, "succeeded", None, "locked joint(s) [2]")


def test_wait_counts_the_executor_clock():
    rig = Rig()
    rig.ex.submit("wait(50ms)")
    for t in (10.0, 10.02, 10.04):
        rig.ex.tick(t)
    assert rig.states()[-1] == (1, "running", None)
    rig.ex.tick(10.05)
    assert rig.take()[-1] == (1, "succeeded", None, "waited 0.050 s")
    assert rig.ex.now == 10.05


def test_cartesian_and_plan_reach_the_robot():
    rig = Rig()
    rig.ex.submit("cartesian(y, 0.2, 3)")
    rig.ex.submit("plan(0, 10, 20)")
    rig.ex.tick(0.0)
    kind, axis, cmd = rig.robot.calls[0]
    assert (kind, axis, cmd.target, cmd.duration) == ("start_cartesian", "y", 0.2, 3.0)
    rig.robot.finish(rig.robot.running()[0])
    rig.ex.tick(0.1)
    assert rig.robot.calls[1][0] == "start_plan"
    assert rig.robot.calls[1][1] == pytest.approx(tuple(deg_to_rad([0, 10, 20])), rel=1e-15)


# ---------------------------------------------------------------- every text answered, once
def test_a_duplicate_client_id_runs_once_and_gets_the_first_ones_latest_event_again():
    from uarm_msgs_py.status import tag_command

    rig = Rig()
    text = tag_command("wait(1)", "c1")
    assert rig.ex.submit(text) == 1
    assert rig.take() == [(1, "accepted", None, "")]
    assert rig.ex.submit(text) == 1                    # republished: not queued again
    assert rig.take() == [(1, "accepted", None, "")]
    assert rig.ex.queued == (1,)
    rig.ex.tick(0.0)
    rig.ex.tick(1.0)
    assert [e[1] for e in rig.take()] == ["running", "succeeded"]
    assert rig.ex.submit(text) == 1
    assert rig.take() == [(1, "succeeded", None, "waited 1.000 s")]
    assert rig.ex.idle
    # a rejected one answers with its rejection again; an abort() does not abort twice
    bad = tag_command("ptp(1, 2)", "c2")
    rig.ex.submit(bad)
    first = rig.take()
    rig.ex.submit(bad)
    assert rig.take() == first and first[0][1] == "rejected"
    stop = tag_command("abort()", "c3")
    rig.ex.submit(stop)
    assert [e[1] for e in rig.take()] == ["accepted", "running", "succeeded"]
    later = rig.ex.submit("wait(5)")
    rig.ex.submit(stop)
    assert rig.take() == [(later, "accepted", None, ""),
                          (3, "succeeded", None, "stopped 0 command(s); every brake engaged")]
    assert rig.ex.queued == (later,)                   # the later command was not aborted
    assert rig.robot.held == 1


def test_other_client_ids_and_untagged_texts_are_separate_commands():
    from uarm_msgs_py.status import tag_command

    rig = Rig()
    assert rig.ex.submit(tag_command("wait(1)", "a")) == 1
    assert rig.ex.submit(tag_command("wait(1)", "b")) == 2
    assert rig.ex.submit("wait(1)") == 3 and rig.ex.submit("wait(1)") == 4
    assert rig.ex.queued == (1, 2, 3, 4)


def test_nothing_a_text_holds_makes_submit_raise(monkeypatch):
    import uarm_ros.sequencing.executor as executor_module

    rig = Rig()
    assert rig.ex.submit(3) == 1                      # type: ignore[arg-type]
    assert rig.take() == [(1, "rejected", None,
                           "line 1, column 1: a command is text, got int")]

    def broken(text, arm, definitions=None):
        raise RecursionError("maximum recursion depth exceeded")

    monkeypatch.setattr(executor_module, "compile_command", broken)
    rig.ex.submit("wait(1)")
    ((_, state, _, message),) = rig.take()
    assert state == "rejected"
    assert message == ("internal error while reading the command: RecursionError: maximum "
                       "recursion depth exceeded")


def test_a_full_queue_refuses_one_more(monkeypatch):
    import uarm_ros.sequencing.executor as executor_module

    monkeypatch.setattr(executor_module, "MAX_QUEUED", 3)
    rig = Rig()
    for _ in range(4):
        rig.ex.submit("wait(1)")
    events = rig.take()
    assert [e[1] for e in events] == ["accepted"] * 3 + ["rejected"]
    assert events[-1][3].startswith("the queue is full: 3 commands wait already (the limit)")


def test_a_text_over_the_length_limit_is_echoed_by_its_ends():
    from uarm_msgs_py.status import ECHO_CHARS, is_tagged, tag_command

    rig = Rig()
    text = tag_command("lock(" + "2," * 100_000 + "2)", "big")
    rig.ex.submit(text)
    (event,) = rig.events
    assert event.state.value == "rejected" and is_tagged(event, "big")
    assert event.command == (f"{text[:ECHO_CHARS]} ...[{len(text)} characters]... "
                             f"{text[-ECHO_CHARS:]}")
    assert len(event.to_json()) < 600
