"""The sequencer's Robot over the graph (uarm_ros.sequencing.graph_robot), without ROS: what each
call sends (goals, mode requests, trajectory goals as JSON), how the controller's statuses
end the motions, the answer timeout, the mirrors of the controller's mode and gains, and a
plan executed step by step with a re-plan when the arm ends off the goal."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from uarm_msgs_py.controller_msgs import ControllerStatus, parse_controller_goal
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import Mode, parse_mode
from uarm_msgs_py.trajectory_goal import parse_goal
from uarm_ros.control.gains import GainsTable
from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning import NoPathError, execution_steps, plan_path
from uarm_ros.sequencing import MotionState, RobotError
from uarm_ros.sequencing.commands import Cartesian
from uarm_ros.sequencing.graph_robot import GraphRobot
from uarm_ros.sequencing.syntax import Span

ARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ARM2 = Arm.from_yaml("config/arms/uarm2.yaml")


class Wire:
    """What the robot publishes, and a settable clock and joint state."""

    def __init__(self, arm: Arm, roles: str, planner=None) -> None:
        self.goals: list = []
        self.modes: list = []
        self.traj: list = []
        self.t = 0.0
        self.q = np.zeros(arm.n)
        self.robot = GraphRobot(arm, JointRoles.parse(roles), send_goal=lambda s: self.goals.append(
            parse_controller_goal(s)), send_mode=lambda s: self.modes.append(parse_mode(s)),
            send_trajectory=lambda s: self.traj.append(parse_goal(s)),
            joint_state=lambda: self.q, clock=lambda: self.t, planner=planner,
            ack_timeout=1.0, plan_tol=math.radians(0.5), plan_replans=1)

    def status(self, gid: int, state: str, message: str = "", kind: str = "follow",
               slipped: tuple[int, ...] = ()) -> None:
        self.robot.on_status(ControllerStatus(gid, kind, state, message, self.t,
                                              slipped=slipped))


@pytest.fixture
def w3():
    return Wire(ARM3, "3APP")


def test_ptp_sends_its_goal_and_the_set_point_reference_and_ends_with_the_status(w3):
    h = w3.robot.start_ptp([0.1, 0.2, 0.3], [2, 1, 0])
    (goal,) = w3.goals
    assert goal.kind == "ptp" and goal.target == (0.1, 0.2, 0.3) and goal.sequence == (2, 1, 0)
    (ref,) = w3.traj
    assert ref.joints == (0, 1, 2) and ref.profile == "setpoint" and ref.target == (0.1, 0.2, 0.3)
    r = w3.robot
    assert r.motion_status(h).state is MotionState.RUNNING
    w3.status(goal.id, "running", "phase 1 starts", "ptp")
    w3.status(goal.id, "running", "joint 3 locked", "ptp")
    st = r.motion_status(h)
    assert st.state is MotionState.RUNNING and st.message == "phase 1 starts; joint 3 locked"
    assert r.motion_status(h).message == "phase 1 starts; joint 3 locked"   # no news: same
    w3.status(goal.id, "succeeded", "every joint reached", "ptp")
    assert r.motion_status(h).state is MotionState.SUCCEEDED
    w3.status(goal.id, "failed", "late", "ptp")                 # after the end: ignored
    assert r.motion_status(h).message == "every joint reached"


def test_a_goal_the_controller_does_not_answer_fails(w3):
    h = w3.robot.start_ptp([0.0] * 3, None)
    w3.t = 1.0
    w3.robot.update()
    assert w3.robot.motion_status(h).state is MotionState.RUNNING
    w3.t = 1.01
    w3.robot.update()
    st = w3.robot.motion_status(h)
    assert st.state is MotionState.FAILED and "did not answer goal 1 within 1 s" in st.message


def test_a_goals_answer_is_not_due_before_a_controller_reader_has_matched(w3):
    """On a loaded machine the controller's goal reader matched more than the ack timeout
    after its heartbeat: "did not answer goal 1 within 1 s". The timeout starts once a
    reader is matched (the heartbeat check catches a dead controller); the goal is resent
    meanwhile."""
    readers = [0]
    w3.robot._goal_listeners = lambda: readers[0]
    h = w3.robot.start_ptp([0.0] * 3, None)
    for k in range(1, 31):                      # 3 s without a reader
        w3.t = 0.1 * k
        w3.robot.update()
    assert w3.robot.motion_status(h).state is MotionState.RUNNING
    assert len(w3.goals) > 10 and len({g.id for g in w3.goals}) == 1   # resent, one goal
    readers[0] = 1                              # matched at 3.0 s: due at 4.0 s
    w3.t = 3.99
    w3.robot.update()
    assert w3.robot.motion_status(h).state is MotionState.RUNNING
    w3.t = 4.02
    w3.robot.update()
    st = w3.robot.motion_status(h)
    assert st.state is MotionState.FAILED and "did not answer goal 1 within 1 s" in st.message


def test_an_unanswered_goal_is_sent_again_every_quarter_second_until_answered(w3):
    """A controller started again can beat before its goal reader matched: a goal published
    then is lost. The same goal (same id, same content) goes again until a status answers."""
    from uarm_ros.sequencing.graph_robot import RESEND_S

    h = w3.robot.start_ptp([0.0] * 3, None)
    first = w3.goals[0]
    for k in range(1, 8):
        w3.t = 0.1 * k
        w3.robot.update()
    assert w3.goals == [first] * (1 + int(0.7 / RESEND_S))      # at 0, 0.3 and 0.6 s
    w3.status(first.id, "running", "phase 1 starts", "ptp")
    for k in range(8, 20):
        w3.t = 0.1 * k
        w3.robot.update()
    assert len(w3.goals) == 3 and w3.robot.motion_status(h).state is MotionState.RUNNING


def test_move_sends_the_motion_as_a_follow_goal_and_a_trajectory_from_where_the_arm_is(w3):
    w3.q = np.array([0.5, 0.1, -0.2])
    w3.robot.start_move(1, 0.7, 2.0, "cubic")
    (goal,), (traj,) = w3.goals, w3.traj
    assert goal.kind == "follow" and goal.controlled == (1,) and goal.target == (0.7,)
    assert goal.trajectory_goal == traj.id and goal.duration == 2.0
    assert not goal.step                 # a move: the controller's move_lock_timeout_s
    assert traj.joints == (1,) and traj.start == (0.1,) and traj.target == (0.7,)
    assert traj.profile == "cubic" and traj.duration == 2.0
    assert w3.robot.motion.controlled == (1,)


def test_nothing_moves_without_a_joint_state(w3):
    w3.q = None
    with pytest.raises(RobotError, match=r"move: no joint state yet"):
        w3.robot.start_move(0, 0.5, 1.0, None)
    with pytest.raises(RobotError, match=r"plan: this sequencer has no planner"):
        w3.robot.start_plan([0.0] * 3)


def test_cartesian_set_point_and_sinusoid_goals(w3):
    span = Span(1, 1, 1, 2)
    w3.q = np.array([0.3, 0.6, 0.0])
    w3.robot.start_cartesian(Cartesian(span, "c", "x", 2.0, target=0.5, profile="quintic"))
    goal, traj = w3.goals[-1], w3.traj[-1]
    assert goal.kind == "cartesian" and goal.axis == "x" and goal.trajectory_goal == traj.id
    assert traj.names == ("x",) and traj.start == pytest.approx((ARM3.tip(w3.q)[0],))
    w3.robot.start_cartesian(Cartesian(span, "c", "y", 3.0, amplitude=0.1, period=1.0))
    goal = w3.goals[-1]
    assert goal.sinusoid is not None and goal.sinusoid.amplitude == 0.1 and len(w3.traj) == 1


def test_brake_commands_are_mode_requests_from_the_current_motion(w3):
    r = w3.robot
    r.unlock([1])
    m = w3.modes[-1]
    assert m.strategy == "P" and m.controlled == (1,) and m.locked == (2,)
    with pytest.raises(RobotError, match=r"at most n_a = 1"):
        r.unlock([2])
    r.lock([1])
    assert w3.modes[-1].controlled == (0,) and w3.modes[-1].locked == (1, 2)
    # the controller's latched mode: an older one is ignored, a newer one followed
    r.on_mode(Mode(id=0, strategy="P", controlled=(2,), locked=(1,)))
    assert r.motion.controlled == (0,)
    r.on_mode(Mode(id=99, strategy="P", controlled=(2,), locked=(1,)))
    assert r.motion.controlled == (2,)
    r.on_mode(Mode(id=100, controlled=(), locked=(1, 2)))        # the safe state
    assert r.motion.controlled == (0,)


def test_a_control_object_the_library_does_not_know_or_takes_no_such_value_is_refused(w3):
    """The sequencer checks a chain's names and parameters with the library before the mode
    request goes (the command fails; nothing is sent), as it checks trajectory names."""
    from uarm_msgs_py.mode import ObjectItem

    r = w3.robot
    with pytest.raises(RobotError, match=r"^controller: no_such_law: no control law of that "
                       r"name; known: vsc, pid"):
        r.set_controller("no_such_law")
    with pytest.raises(RobotError, match=r"^controller: .*limit"):
        r.set_controller("pid", elements=(ObjectItem("torque_limiter", (("limit", -1.0),)),))
    with pytest.raises(RobotError, match=r"^trajectory: spline: no trajectory"):
        r.set_trajectory("spline")
    with pytest.raises(RobotError, match=r"^trajectory: cubic: unknown parameter\(s\) \['k'\]"):
        r.set_trajectory("cubic(k=1)")
    assert w3.modes == []
    r.set_controller("pid", elements=(ObjectItem("torque_limiter", (("limit", 2.0),)),))
    assert w3.modes[-1].controller == "pid"


def test_settings(w3):
    r = w3.robot
    r.set_controller("pid")
    r.set_trajectory("linear")
    assert (w3.modes[0].controller, w3.modes[1].trajectory) == ("pid", "linear")
    # before the controller's latched table: the request waits for it (nothing sent, the
    # lockstep held), then is completed from it and sent
    wall = [0.0]
    r._wall = lambda: wall[0]
    h = r.set_gains("A", {"gamma": 5.0})
    bad = r.set_gains("P", {"gamma": 5.0})
    r.update()
    assert w3.goals == [] and r.planning
    assert r.motion_status(h).state is MotionState.RUNNING
    table = GainsTable.from_files("config/gains/table4_11.yaml")
    r.on_gains(table.to_json_table(), table.source)
    r.update()
    g = w3.goals[-1]
    assert g.kind == "gains" and g.controller == "vsc" and g.strategy == "A"
    assert g.values == {"gamma": 5.0, "p": 10.0, "eps": 0.2}
    st = r.motion_status(bad)
    assert st.state is MotionState.FAILED and "no vsc entry for P yet" in st.message
    w3.status(g.id, "succeeded", "vsc gains of A set", "gains")
    assert r.motion_status(h).state is MotionState.SUCCEEDED and not r.planning
    r.set_gains("A", {"gamma": 5.0})
    g = w3.goals[-1]
    assert g.values == {"gamma": 5.0, "p": 10.0, "eps": 0.2}
    r.set_gains("A", {"kp": 50.0})
    assert w3.goals[-1].values == {"kp": 50.0, "kd": 20.0, "ki": 0.0}
    with pytest.raises(RobotError, match=r"no vsc entry for P yet"):
        r.set_gains("P", {"gamma": 5.0})


def test_a_gains_request_fails_when_the_controllers_table_never_comes(w3):
    r = w3.robot
    wall = [0.0]
    r._wall = lambda: wall[0]
    h = r.set_gains("A", {"gamma": 5.0})
    wall[0] = 0.9
    r.update()
    assert r.motion_status(h).state is MotionState.RUNNING
    wall[0] = 1.01
    r.update()
    st = r.motion_status(h)
    assert st.state is MotionState.FAILED and w3.goals == []
    assert st.message == ("gains: the controller's gains are not known, and its latched "
                          "/uarm/controller/gains did not come within 1 s: is it running?")


def test_a_setting_ends_with_the_controllers_answer_to_its_request(w3):
    """controller(...), trajectory(...), gains(...), lock/unlock: a handle polled until the
    controller answers the request: succeeded, or failed with its reason (a control object
    that raises in its first update is refused there, not in the sequencer), or failed when
    no answer comes within the ack timeout. A gains request is resent meanwhile; a mode
    request is not (it is not idempotent)."""
    r = w3.robot
    h = r.set_controller("pid")
    mid = w3.modes[-1].id
    assert r.motion_status(h).state is MotionState.RUNNING
    w3.status(mid, "succeeded", "mode changed", "mode")
    assert r.motion_status(h).state is MotionState.SUCCEEDED
    h = r.set_controller("pid")
    w3.status(w3.modes[-1].id, "failed", "pid: its first update raised ZeroDivisionError",
              "mode")
    st = r.motion_status(h)
    assert st.state is MotionState.FAILED and st.message == \
        "pid: its first update raised ZeroDivisionError"
    h = r.lock([1])
    w3.t = 0.9
    r.update()
    assert len(w3.modes) == 3 and r.motion_status(h).state is MotionState.RUNNING
    w3.t = 1.01
    r.update()
    st = r.motion_status(h)
    assert st.state is MotionState.FAILED and \
        "did not answer request 3 within 1 s" in st.message, st.message
    table = GainsTable.from_files("config/gains/table4_11.yaml")
    r.on_gains(table.to_json_table(), table.source)
    h = r.set_gains("A", {"gamma": 5.0})
    w3.t = 1.3
    r.update()
    assert len(w3.goals) == 2 and w3.goals[0] == w3.goals[1]          # resent
    w3.status(w3.goals[0].id, "succeeded", "vsc gains of A set", "gains")
    assert r.motion_status(h).state is MotionState.SUCCEEDED


def test_cancel_and_hold(w3):
    r = w3.robot
    h1 = r.start_ptp([0.0] * 3, None)
    r.cancel(h1)
    assert w3.goals[-1].kind == "cancel" and w3.goals[-1].goal == w3.goals[0].id
    assert r.motion_status(h1) .state is MotionState.FAILED
    h2 = r.start_move(0, 0.2, 1.0, None)
    r.hold()
    assert w3.goals[-1].kind == "hold"
    st = r.motion_status(h2)
    assert st.state is MotionState.FAILED and "held on its brakes" in st.message
    r.cancel(h2)                                      # ended already: nothing sent
    assert w3.goals[-1].kind == "hold"


class Job:
    """A plan job already ended (the PlanJob protocol of the planner worker)."""

    def __init__(self, result=None, error=None, progress=()) -> None:
        self._result, self._error = result, error
        self._progress = list(progress)
        self.ended = progress == ()

    def done(self) -> bool:
        return self.ended

    def result(self):
        if self._error is not None:
            raise self._error
        return self._result

    def cancel(self) -> bool:
        return False

    def progress(self):
        if self._progress:
            return self._progress.pop(0)
        self.ended = True
        return None


def _plan_future(q0, goal):
    roles = JointRoles.parse("2AP")
    try:
        plan = plan_path(ARM2, roles, q0, goal, resolution=math.radians(2.0))
        return Job((plan, execution_steps(plan)))
    except NoPathError as exc:
        return Job(error=exc)


def test_a_plan_is_executed_step_by_step_and_re_planned_when_it_ends_off_the_goal():
    """[0, 0] -> [0, 20] deg in free space: P (two 10 deg steps) then A. The fake arm ends
    the first execution 1 deg off in q1: one re-plan, then within 0.5 deg: succeeded."""
    w = Wire(ARM2, "2AP", planner=_plan_future)
    r = w.robot
    h = r.start_plan(np.radians([0.0, 20.0]))
    assert r.planning
    r.update()                                        # the plan is ready: its first step
    assert not r.planning
    steps = [g for g in w.goals if g.kind == "follow"]
    assert len(steps) == 1 and steps[0].controlled == (1,)
    msg = r.motion_status(h).message
    assert "plan: 2 segment(s), 1 switch(es), 3 step(s)" in msg and "segment 1/2" in msg
    targets = [(1, 10.0), (1, 20.0), (0, 0.0)]
    for k, (joint, deg) in enumerate(targets):
        goal = w.goals[-1]
        assert goal.controlled == (joint,) and goal.step    # a step: its lock_timeout_s
        assert goal.target == pytest.approx((math.radians(deg),), abs=1e-9)
        assert w.traj[-1].profile == "quintic" and w.traj[-1].id == goal.trajectory_goal
        w.q = np.radians([1.0 if k == 2 else -5.0, min(20.0, 10.0 * (k + 1))])
        w.status(goal.id, "succeeded", "at rest", slipped=(2,) if k == 2 else ())
        r.update()
    assert r.planning                                 # 1 deg off in q1: planning again
    assert "re-planning (1/1)" in r.motion_status(h).message
    r.update()
    goal = w.goals[-1]
    assert goal.controlled == (0,)                    # the correction: an A step of joint 1
    w.q = np.radians([0.1, 20.0])
    w.status(goal.id, "succeeded", "at rest")
    r.update()
    st = r.motion_status(h)
    assert st.state is MotionState.SUCCEEDED and "4 step(s), 1 re-plan(s)" in st.message
    # the step whose braked joint 2 moved (the controller's status says so) is counted
    assert st.message.endswith("; the brake of joint(s) [2] slipped in 1 of 4 step(s)"), \
        st.message


def test_a_step_failing_fails_the_plan_and_an_impossible_plan_fails_before_moving():
    w = Wire(ARM2, "2AP", planner=_plan_future)
    r = w.robot
    h = r.start_plan(np.radians([0.0, 20.0]))
    r.update()
    w.status(w.goals[-1].id, "failed", "refused: not controllable")
    r.update()
    st = r.motion_status(h)
    assert st.state is MotionState.FAILED
    assert st.message == "segment 1 step 1/3 failed: refused: not controllable"

    def no_path(q0, goal):
        return Job(error=NoPathError("goal [90, 0] deg is enclosed by obstacles"))

    w = Wire(ARM2, "2AP", planner=no_path)
    h = w.robot.start_plan(np.radians([90.0, 0.0]))
    w.robot.update()
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED
    assert st.message == "no plan: goal [90, 0] deg is enclosed by obstacles"
    assert w.goals == [] and w.traj == []


def test_ids_never_collide():
    w = Wire(ARM3, "3APP")
    w.robot.start_move(0, 0.1, 1.0, None)
    w.robot.lock([1])
    w.robot.start_ptp([0.0] * 3, None)
    ids = [g.id for g in w.goals] + [m.id for m in w.modes] + [t.id for t in w.traj]
    assert len(ids) == len(set(ids)) == 5         # move: 2, lock: 1, ptp: 2
    assert json.loads(w.goals[0].to_json())["id"] == w.goals[0].id


# ---------------------------------------------------------------- a dead controller
def test_a_lost_controller_fails_the_running_motion_and_refuses_until_it_is_back(w3):
    r = w3.robot
    h = r.start_ptp([0.0] * 3, None)
    w3.status(w3.goals[-1].id, "running", "phase 1", "ptp")
    r.controller_lost("the controller stopped: no heartbeat for 3.2 s")
    st = r.motion_status(h)
    assert st.state is MotionState.FAILED
    assert st.message == "the controller stopped: no heartbeat for 3.2 s"
    for call in (lambda: r.start_ptp([0.0] * 3, None), lambda: r.start_move(0, 0.1, 1.0, None),
                 lambda: r.lock([1]), lambda: r.set_controller("pid"),
                 lambda: r.set_gains("A", {"gamma": 1.0})):
        with pytest.raises(RobotError, match=r": the controller stopped: no heartbeat"):
            call()
    sent = len(w3.goals) + len(w3.modes)
    r.hold()                                           # abort() still sends its hold
    assert len(w3.goals) + len(w3.modes) == sent + 1
    r.controller_back()
    r.start_ptp([0.0] * 3, None)
    assert w3.goals[-1].kind == "ptp"


# ---------------------------------------------------------------- power range
def test_motions_are_refused_outside_the_power_range_with_how_to_recover(w3):
    """Issue 13, reproduction 9: joint 1 (the UARM's motor, +-120 deg) outside its range."""
    w3.q = np.radians([-130.0, 20.0, -10.0])
    expected = (r"joint 1 at -130.000 deg is outside its power range \[-120, 120\] deg, where "
                r"its motor is off: to recover, put the simulated arm back with reset\(\.\.\.\) "
                r"\(e.g. reset\(0, 20, -10\)\), or on the real arm power it off")
    for call in (lambda: w3.robot.start_ptp([0.0] * 3, None),
                 lambda: w3.robot.start_move(1, 0.1, 1.0, None),
                 lambda: w3.robot.start_cartesian(Cartesian(Span(1, 1, 1, 2), "c", "x", 1.0,
                                                            target=0.3))):
        with pytest.raises(RobotError, match=expected):
            call()
    assert w3.goals == []
    # a motion failing out there says so too
    w3.q = np.zeros(3)
    h = w3.robot.start_ptp([0.0] * 3, None)
    w3.q = np.radians([121.0, 0.0, 0.0])
    w3.status(w3.goals[-1].id, "failed", "joint 1 at +121.000 deg left its power range", "ptp")
    msg = w3.robot.motion_status(h).message
    assert msg.startswith("joint 1 at +121.000 deg left its power range; joint 1 at +121.000 "
                          "deg is outside its power range") and "reset(0, 0, 0)" in msg


# ---------------------------------------------------------------- reset (simulation only)
class PlantWire(Wire):
    def __init__(self, listeners: int = 1) -> None:
        super().__init__(ARM3, "3APP")
        self.resets: list = []
        self.wall = 0.0
        self.qd = np.zeros(3)
        from uarm_msgs_py.plant_msgs import parse_reset_request

        self.robot = GraphRobot(
            ARM3, JointRoles.parse("3APP"), send_goal=lambda s: self.goals.append(
                parse_controller_goal(s)), send_mode=lambda s: self.modes.append(parse_mode(s)),
            send_trajectory=lambda s: self.traj.append(parse_goal(s)),
            joint_state=lambda: self.q, clock=lambda: self.t, ack_timeout=1.0,
            send_reset=lambda s: self.resets.append(parse_reset_request(s)),
            reset_listeners=lambda: listeners, velocity=lambda: self.qd,
            wall=lambda: self.wall)

    def plant(self, rid: int, state: str, message: str = "") -> None:
        from uarm_msgs_py.plant_msgs import ResetStatus

        self.robot.on_plant_status(ResetStatus(rid, state, message))


def test_reset_holds_the_arm_then_resets_the_plant_then_waits_for_the_measured_state():
    w = PlantWire()
    r = w.robot
    w.q = np.radians([-130.0, 20.0, 0.0])
    target = np.radians([0.0, 20.0, 0.0])
    h = r.start_reset(target)
    (hold,) = w.goals
    assert hold.kind == "hold" and w.resets == []
    assert not r.awaiting_plant
    w.status(hold.id, "succeeded", "every brake engaged, torque zero", "hold")
    (req,) = w.resets
    assert req.q == pytest.approx(tuple(target)) and r.awaiting_plant
    w.plant(req.id, "succeeded", "the simulated arm was put at [0, 20, 0] deg")
    assert not r.awaiting_plant
    r.update()
    assert r.motion_status(h).state is MotionState.RUNNING     # still measured at -130
    w.q = target + 1.5 * 2 * math.pi / 4096                     # within two counts
    w.qd = np.array([0.5, 0.0, 0.0])                            # still moving (filter)
    r.update()
    assert r.motion_status(h).state is MotionState.RUNNING
    w.qd = np.zeros(3)
    r.update()
    st = r.motion_status(h)
    assert st.state is MotionState.SUCCEEDED
    assert st.message == ("the simulated arm is at [0.00, 20.00, 0.00] deg, at rest, every brake "
                          "engaged; the controller holds it")


def test_reset_is_refused_without_a_simulated_plant_and_fails_with_the_plants_answer():
    with pytest.raises(RobotError, match=r"reset: it is for the simulated arm only, and no "
                                         r"simulated plant listens on /uarm/plant/reset; the "
                                         r"real arm cannot be moved by software"):
        PlantWire(listeners=0).robot.start_reset([0.0] * 3)
    w = PlantWire()
    h = w.robot.start_reset([0.0, 3.0, 0.0])
    w.status(w.goals[-1].id, "succeeded", "", "hold")
    w.plant(w.resets[-1].id, "failed", "joint 2 at 171.887 deg is beyond its mechanical limiters")
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED
    assert st.message == ("the plant refused the reset: joint 2 at 171.887 deg is beyond its "
                          "mechanical limiters")
    h = w.robot.start_reset([0.0] * 3)                 # a plant that does not answer
    w.status(w.goals[-1].id, "succeeded", "", "hold")
    w.wall += 1.01
    w.robot.update()
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED and "the plant did not answer reset request" in st.message


def test_reset_with_the_controller_down_goes_straight_to_the_plant():
    w = PlantWire()
    w.robot.controller_lost("the controller stopped")
    w.robot.start_reset([0.0] * 3)
    assert w.goals == [] and len(w.resets) == 1


# ---------------------------------------------------------------- plan progress
def test_a_plan_being_made_reports_its_progress_at_most_once_a_second():
    wall = [0.0]
    job = Job(progress=["10% obstacle map", "50% obstacle map", "80% of free cells reached"])
    w = Wire(ARM2, "2AP", planner=lambda q0, goal: job)
    w.robot._wall = lambda: wall[0]
    h = w.robot.start_plan(np.radians([0.0, 20.0]))
    w.robot.update()
    assert "planning: 10% obstacle map" in w.robot.motion_status(h).message
    wall[0] = 0.5
    w.robot.update()                                   # the 50 % one is within the second
    assert w.robot.motion_status(h).message.endswith("planning: 10% obstacle map")
    wall[0] = 1.6
    w.robot.update()
    assert w.robot.motion_status(h).message == "planning: 80% of free cells reached"


# ------------------------------------------------------------------ the guard (issue 9)
class _DoneJob:
    """A guard job run at once (the node runs it in its planning worker process)."""

    def __init__(self, request) -> None:
        self.out = request.run()

    def _with(self, out):
        self.out = out
        return self

    def done(self) -> bool:
        return True

    def result(self):
        return self.out

    def cancel(self) -> bool:
        return False

    def progress(self):
        return None


def guarded_wire() -> Wire:
    from uarm_ros.control.goals import RestCriterion
    from uarm_ros.sequencing.graph_robot import GraphGuard
    from uarm_ros.simulation.guarded import guarded_limits, plant_friction

    w = Wire(ARM3, "3APP")
    roles = w.robot.roles
    w.robot.guard = GraphGuard(_DoneJob, guarded_limits(ARM3, roles, "uarm"),
                               plant_friction(ARM3, roles, "uarm"),
                               RestCriterion.for_sensor("encoder"))
    table = GainsTable.from_files("config/gains/table4_11.yaml")
    w.robot.on_gains(table.to_json_table(), table.source,
                     {"integral_time": 0.2, "window": 0.25, "still_band_deg": 0.087890625,
                      "deadband_deg": 0.0439453125})
    assert w.robot.gains is not None and w.robot.gains.breakaway is not None
    return w


def test_a_guarded_ptp_sends_the_sequence_the_guard_chose_after_its_answer():
    w = guarded_wire()
    h = w.robot.start_ptp(np.radians([0.0, 45.0, -30.0]).tolist(), None)
    assert not w.goals and not w.traj                   # nothing before the guard's answer
    assert w.robot.planning                             # (the lockstep run is held meanwhile)
    w.robot.update()
    (goal,) = w.goals
    assert goal.kind == "ptp" and goal.sequence == (1, 2, 0)      # {2,3,1}, 0-based
    st = w.robot.motion_status(h)
    assert st.state is MotionState.RUNNING
    assert "guard: sequence {2,3,1}, chosen among the sequences whose predicted motion stays " \
           "inside the allowed space; predicted {2,3,1}: inside the allowed space (joint 1 " \
           "[-28." in st.message


def test_the_guard_predicts_on_the_controllers_model_arm_scaled_by_its_du():
    """The controller's latched gains carry its du (B.1); the guard's rollout runs on
    arm.scaled(du), with the plant's limits, as simulate's guard does."""
    from uarm_msgs_py.controller_msgs import (
        gains_table_to_json,
        parse_gains_du,
        parse_gains_table,
    )

    w = guarded_wire()
    seen: list = []

    class Job(_DoneJob):
        def __init__(self, req):
            seen.append(req)
            super().__init__(req)

    w.robot.guard = dataclasses.replace(w.robot.guard, submit=Job)
    table = GainsTable.from_files("config/gains/table4_11.yaml")
    text = gains_table_to_json(table.to_json_table(), table.source, None, (0.5, 1.0, 1.0, 2.0))
    w.robot.on_gains(*parse_gains_table(text), None, parse_gains_du(text))
    w.robot.start_ptp(np.radians([0.0, 30.0, 0.0]).tolist(), None)
    (req,) = seen
    assert [k.mass for k in req.arm.links] == pytest.approx([0.5 * k.mass for k in ARM3.links])
    assert [k.inertia for k in req.arm.links] == pytest.approx(
        [2.0 * k.inertia for k in ARM3.links])
    assert req.arm.limits == w.robot.guard.arm.limits                # the plant's limits kept
    with pytest.raises(MessageError, match="expected four finite factors > 0"):
        parse_gains_du(text.replace("[0.5, 1.0, 1.0, 2.0]", "[0.5, -1.0, 1.0, 2.0]"))
    assert parse_gains_du(gains_table_to_json(table.to_json_table(), table.source)) is None


def test_a_refused_move_and_ptp_fail_before_anything_is_sent():
    w = guarded_wire()
    w.q = np.radians([-100.0, 0.0, 0.0])
    h = w.robot.start_move(1, math.radians(100.0), 2.0, None)
    w.robot.update()
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED and not w.goals and not w.traj
    assert st.message.startswith("refused before moving: move joint 2: joint 1 would reach "
                                 "-169.")
    assert "its power range [-120, +120] deg less the guard's 5 deg margin" in st.message
    # a sequence asked for that leaves the range: refused, naming the cause (and no goal)
    h = w.robot.start_ptp(np.radians([-100.0, 60.0, 0.0]).tolist(), [1, 2, 0])
    w.robot.update()
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED and not w.goals, st.message
    assert st.message.startswith("refused before moving: the sequence asked for leaves the "
                                 "allowed space: {2,3,1}: joint 1 would reach -138.")
    # the same without a sequence: the guard falls back to a plan, run step by step
    h = w.robot.start_ptp(np.radians([-100.0, 60.0, 0.0]).tolist(), None)
    w.robot.update()
    st = w.robot.motion_status(h)
    assert st.state is MotionState.RUNNING and "guard: plan A-P" in st.message, st.message
    (goal,) = w.goals
    assert goal.kind == "follow" and goal.controlled == (0,)        # joint 1 turns first


def test_a_move_through_via_points_is_guarded_along_its_spline_not_the_straight_step():
    """move(2, [100, 0], [2s, 4s]) from [-100, 0, 0]: joint 2 goes out to 100 deg and back, and
    joint 1 (uncontrolled) swings past its power range on the way. Its straight step (0 deg to
    0 deg) predicts no motion at all; the guard predicts the trajectory node's cubic spline
    through the via point, and refuses before anything is sent."""
    w = guarded_wire()
    w.q = np.radians([-100.0, 0.0, 0.0])
    h = w.robot.start_move(1, 0.0, 4.0, None, via=[math.radians(100.0)], via_times=[2.0])
    assert "moves along the cubic spline through 1 via point(s)" in \
        w.robot.motion_status(h).message
    w.robot.update()
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED and not w.goals and not w.traj, st.message
    assert st.message.startswith("refused before moving: move joint 2: joint 1 would reach "
                                 "-17"), st.message
    w = guarded_wire()                                   # the same without the via point
    w.q = np.radians([-100.0, 0.0, 0.0])
    h = w.robot.start_move(1, math.radians(20.0), 2.0, None)
    w.robot.update()
    assert w.robot.motion_status(h).state is MotionState.RUNNING and len(w.goals) == 1


def test_a_plan_whose_steps_leave_the_power_range_is_refused_before_its_first_step():
    """plan(...)'s steps are guarded too: from [-100, 0, 0], steps that turn joint 2 to 100 deg
    in 10 deg P steps (joint 1 uncontrolled; here a planner's plan whose steps were replaced
    so) swing joint 1 past -115 deg: refused before any step is sent, naming joint 1."""
    from uarm_ros.control.motions import move_motion
    from uarm_ros.planning import ExecutionStep

    roles = JointRoles.parse("3APP")
    motion = move_motion(roles, 1)

    def planner(q0, goal):
        plan = plan_path(ARM3, roles, q0, goal, resolution=math.radians(10.0))
        steps, q = [], np.array(q0, dtype=float)
        for k in range(1, 11):
            end = q.copy()
            end[1] = math.radians(10.0 * k)
            steps.append(ExecutionStep(0, motion, np.array([end[1]]), 1.0, q, end, 0.0))
            q = end
        return _DoneJob.__new__(_DoneJob)._with((plan, tuple(steps)))

    w = guarded_wire()
    w.robot._planner = planner
    w.q = np.radians([-100.0, 0.0, 0.0])
    h = w.robot.start_plan(np.radians([-100.0, 100.0, 0.0]))
    w.robot.update()                  # the plan: its guard job
    w.robot.update()                  # the guard's answer
    st = w.robot.motion_status(h)
    assert st.state is MotionState.FAILED and not w.goals and not w.traj, st.message
    assert st.message.startswith("refused before moving: the plan: joint 1 would reach -1"), \
        st.message
    assert "its power range [-120, +120] deg less the guard's 5 deg margin" in st.message


# ---------------------------------------------------------------- a frozen controller
def test_a_goal_that_failed_unanswered_is_superseded_by_a_hold(w3):
    """kill -STOP of the controller for 1.5 s during a move, on one process per node: the
    sequencer failed the command ("did not answer goal 2 within 1 s"), and the controller,
    continued, answered the goal late and drove joint 1 on to 90 deg, unsupervised. Now a
    hold goal follows the failed one, so the controller runs the hold after it."""
    r = w3.robot
    h = r.start_move(0, math.radians(90.0), 4.0, None)
    (follow,) = w3.goals
    w3.t = 1.01
    r.update()
    assert r.motion_status(h).state is MotionState.FAILED
    assert [g.kind for g in w3.goals] == ["follow", "hold"]
    hold = w3.goals[-1]
    assert hold.id > follow.id
    assert r.motion.controlled == (0,)          # the sequencer's picture: joint 1 held
    w3.status(follow.id, "running", "following")  # the late answer changes nothing
    assert r.motion_status(h).state is MotionState.FAILED
    # a setting left unanswered is not a motion: nothing to supersede
    r.set_controller("pid")
    w3.t = 2.1
    r.update()
    assert [g.kind for g in w3.goals] == ["follow", "hold"]


def test_a_lost_servo_node_tells_the_living_controller_to_hold(w3):
    """hold=True (the controller alive, a servo node or a twin the reason): a hold goal after
    the failed one; the controller itself lost: nothing sent (it fails a goal itself when it
    runs again after a freeze, and in lockstep an event sent to a dead member is lost)."""
    r = w3.robot
    r.start_ptp([0.0] * 3, None)
    r.controller_lost("the encoder stopped", hold=True)
    assert [g.kind for g in w3.goals] == ["ptp", "hold"]
    r.controller_back()
    r.start_ptp([0.0] * 3, None)
    r.controller_lost("the controller stopped")
    assert [g.kind for g in w3.goals] == ["ptp", "hold", "ptp"]
