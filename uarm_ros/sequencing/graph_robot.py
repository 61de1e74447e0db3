"""The sequencer's :class:`~uarm_ros.sequencing.Robot` over the graph: goals and mode requests
to the controller and trajectory nodes, their statuses back. Pure Python (the node gives it
the functions that publish and the latest joint state), so it is tested without ROS.

What each call sends (JSON of :mod:`uarm_msgs_py.controller_msgs`, ``.goal`` and ``.mode``; one
counter numbers every goal and request, so that the controller's status ids never collide)

- ``start_ptp``: a controller ``ptp`` goal (the motion is the goal), and a set-point
  trajectory goal of every joint at the target, so that the reference topic shows the
  PTP's set-point q^d (the controller's runner uses its own).
- ``start_move``: the motion of :func:`~uarm_ros.control.motions.move_motion` as a controller
  ``follow`` goal (the mode change) and a trajectory goal for its controlled joints from
  their measured angles to the target (the joint's new angle, the others where they are).
- ``start_cartesian``: a trajectory goal of the tip coordinate and a ``cartesian`` goal
  following it (set-point form), or a ``cartesian`` goal with its sinusoid.
- ``start_plan``: plans in a worker thread (:func:`~uarm_ros.planning.plan_path` from the
  measured configuration among the configured obstacles, then
  :func:`~uarm_ros.planning.execution_steps`); a plan that cannot be made fails with the
  planner's reason before anything moves. Then each execution step is a ``follow`` goal
  (the step's motion) plus a quintic trajectory goal of its controlled joints, the next
  one once the controller reports the step at rest; every step reports its segment.
- ``cancel``: a controller ``cancel`` of the motion's current goal; ``hold``: a controller
  ``hold`` (every brake engaged, zero torque).
- ``lock``/``unlock``: a mode request with the motion of
  :func:`~uarm_ros.control.motions.brake_motion` from the controller's current one (its
  latched ``/uarm/controller/mode``, or what was last requested).
- ``set_controller``/``set_trajectory``: a mode request; ``set_gains``: the entry completed
  from the controller's latched gains table (refused when it cannot be), sent whole.

A motion whose controller goal gets no status within ``ack_timeout`` s of the node's clock
fails ("is the controller running?"). The controller's verdicts map to the executor's: a
goal that ``succeeded`` succeeds; one that ``settled_outside`` (reached, then left its band),
``failed`` or was ``rejected`` fails with the controller's message, which says what
happened. A plan step that came to rest outside its band (or is still moving within it)
is reported and the next step goes on from where it stopped, as in the simulated plan
execution; the plan's final check (``plan_tol``, re-planning) judges the whole.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uarm_msgs_py.controller_msgs import ControllerGoal, ControllerStatus, SinusoidSpec
from uarm_msgs_py.mode import Mode
from uarm_msgs_py.trajectory_goal import Goal
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import GainsTable
from uarm_ros.control.motions import brake_motion, move_motion
from uarm_ros.model import Arm, JointRoles, JointRolesError, Motion
from uarm_ros.planning import ExecutionStep, Plan
from uarm_ros.sequencing.commands import Cartesian, GainValue
from uarm_ros.sequencing.errors import RobotError
from uarm_ros.sequencing.robot import MotionState, MotionStatus
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]
KEEP_ENDED = 100
"""Ended motions kept for motion_status (older ones are forgotten)."""
PlanResult = tuple[Plan, tuple[ExecutionStep, ...]]
Planner = Callable[[Array, Array], "Future[PlanResult]"]
"""planner(q_start, q_goal) -> a Future of (plan, execution steps); raises PlanningError."""


def _deg(q: Any) -> str:
    v = np.atleast_1d(rad_to_deg(np.asarray(q, dtype=float)))
    return "[" + ", ".join(f"{x:.2f}" for x in v) + "] deg"


@dataclass
class _Record:
    """One motion the executor started (its handle is the key)."""

    kind: str
    label: str
    handle: int
    state: MotionState = MotionState.RUNNING
    message: str = ""
    news: list[str] = field(default_factory=list)   # progress since the last poll
    goal: int | None = None            # the controller goal it waits for
    sent_at: float = 0.0
    acked: bool = False
    # plans
    future: Future[PlanResult] | None = None
    plan: Plan | None = None
    steps: tuple[ExecutionStep, ...] = ()
    step: int = -1
    step_done: bool = False
    goal_q: Array | None = None
    replans: int = 0
    total_steps: int = 0
    result: ControllerStatus | None = None
    results: list[ControllerStatus] = field(default_factory=list)


class GraphRobot:
    """The Robot Protocol over the graph (module docstring).

    ``send_goal``/``send_mode``/``send_trajectory`` publish one JSON text each;
    ``joint_state()`` returns the latest measured q (rad) or None; ``clock()`` the node's
    time (s); ``planner`` starts a plan (None: ``plan(...)`` is refused)."""

    def __init__(self, arm: Arm, roles: JointRoles, *, send_goal: Callable[[str], None],
                 send_mode: Callable[[str], None], send_trajectory: Callable[[str], None],
                 joint_state: Callable[[], Array | None], clock: Callable[[], float],
                 planner: Planner | None = None, ack_timeout: float = 1.0,
                 plan_tol: float = math.radians(0.5), plan_replans: int = 2,
                 log: Callable[[str], None] | None = None) -> None:
        self.arm, self.roles = arm, roles
        self._send_goal, self._send_mode, self._send_traj = send_goal, send_mode, send_trajectory
        self._q, self._clock, self._planner = joint_state, clock, planner
        self.ack_timeout = float(ack_timeout)
        self.plan_tol, self.plan_replans = float(plan_tol), int(plan_replans)
        self._log = log or (lambda line: None)
        self._next_id = 1
        self._next_handle = 1
        self.records: dict[int, _Record] = {}
        self._by_goal: dict[int, int] = {}        # controller goal id -> handle
        self.motion: Motion = roles.motion(controlled=roles.active)
        self._motion_id = 0                        # the id that set self.motion
        self.gains: GainsTable | None = None
        self.requests_failed: list[ControllerStatus] = []

    # ------------------------------------------------------------ ids, mirrors
    def _id(self) -> int:
        i = self._next_id
        self._next_id += 1
        return i

    def on_mode(self, mode: Mode) -> None:
        """The controller's latched mode: the motion lock/unlock start from."""
        if mode.id is not None and mode.id < self._motion_id:
            return                       # older than what this node asked for since
        if mode.controlled is None or mode.locked is None:
            return
        try:
            if mode.controlled:
                unlocked = [j for j in self.roles.passive if j not in mode.locked]
                self.motion = self.roles.motion(controlled=mode.controlled, unlocked=unlocked)
            else:                        # the safe state or a Cartesian motion
                self.motion = self.roles.motion(controlled=self.roles.active)
        except JointRolesError:
            return

    def on_gains(self, table: dict[str, dict[str, dict[str, Any]]], source: str) -> None:
        """The controller's latched gains table."""
        self.gains = GainsTable(table, source)

    # ------------------------------------------------------------ statuses
    def on_status(self, st: ControllerStatus) -> None:
        """A controller status (the node calls it for every one)."""
        handle = self._by_goal.get(st.id)
        if handle is None:
            if st.state == "failed":
                self.requests_failed.append(st)
                self._log(f"controller refused request {st.id} ({st.kind}): {st.message}")
            return
        rec = self.records[handle]
        if rec.state is not MotionState.RUNNING or rec.goal != st.id:
            return
        rec.acked = True
        if rec.kind == "plan":
            if st.state == "running":
                return                   # the step's own progress: the plan reports steps
            rec.step_done = True
            rec.result = st
            rec.results.append(st)
            return
        if st.state == "running":
            if st.message:
                rec.news.append(st.message)
        elif st.state == "succeeded":
            self._end(rec, MotionState.SUCCEEDED, st.message)
        else:
            self._end(rec, MotionState.FAILED, st.message)

    def _end(self, rec: _Record, state: MotionState, message: str) -> None:
        rec.state, rec.message = state, message
        if rec.goal is not None:
            self._by_goal.pop(rec.goal, None)

    def update(self) -> None:
        """Once per sequencer cycle, before the executor's tick: plans and answer timeouts."""
        now = self._clock()
        for rec in list(self.records.values()):
            if rec.state is not MotionState.RUNNING:
                continue
            if rec.kind == "plan":
                self._advance_plan(rec)
            if (rec.state is MotionState.RUNNING and rec.goal is not None and not rec.acked
                    and now - rec.sent_at > self.ack_timeout):
                self._end(rec, MotionState.FAILED, f"the controller did not answer goal "
                          f"{rec.goal} within {self.ack_timeout:g} s: is it running?")

    @property
    def planning(self) -> bool:
        """A plan is being computed (the node holds the lockstep meanwhile)."""
        return any(r.state is MotionState.RUNNING and r.future is not None
                   for r in self.records.values())

    # ------------------------------------------------------------ sending
    def _goal(self, rec: _Record, goal: ControllerGoal) -> None:
        if rec.goal is not None:
            self._by_goal.pop(rec.goal, None)
        rec.goal, rec.sent_at, rec.acked = goal.id, self._clock(), False
        self._by_goal[goal.id] = rec.handle
        self._send_goal(goal.to_json())

    def _new(self, kind: str, label: str) -> tuple[int, _Record]:
        h = self._next_handle
        self._next_handle += 1
        rec = self.records[h] = _Record(kind, label, h)
        ended = [k for k, r in self.records.items() if r.state is not MotionState.RUNNING]
        for k in ended[:-KEEP_ENDED]:        # the executor polls a motion until it ends
            del self.records[k]
        return h, rec

    def _measured(self, what: str) -> Array:
        q = self._q()
        if q is None:
            raise RobotError(f"{what}: no joint state yet (is the encoder node running?)")
        return np.array(q, dtype=float)

    def _follow(self, rec: _Record, motion: Motion, q: Array, target_c: Array,
                duration: float, profile: str | None) -> None:
        """A follow goal for ``motion`` and the trajectory goal it follows."""
        c = list(motion.controlled)
        tid = self._id()
        gid = self._id()
        self._motion_id = gid
        self.motion = motion
        goal = ControllerGoal(gid, "follow", target=tuple(float(v) for v in target_c),
                              controlled=tuple(c), trajectory_goal=tid, duration=duration)
        self._goal(rec, goal)
        self._send_traj(Goal.for_joints(c, target_c, duration, profile, id=tid,
                                        start=tuple(float(v) for v in q[c])).to_json())

    # ------------------------------------------------------------ the Protocol
    def start_ptp(self, target: Sequence[float], sequence: Sequence[int] | None) -> int:
        h, rec = self._new("ptp", f"ptp to {_deg(target)}")
        gid = self._id()
        self._motion_id = gid
        goal = tuple(float(v) for v in target)
        self._goal(rec, ControllerGoal(gid, "ptp", target=goal,
                                       sequence=None if sequence is None else tuple(sequence)))
        # the reference of a PTP is its set-point (section 4.1): the trajectory node shows it
        # (the controller's runner holds its own; this one is for bags and users)
        self._send_traj(Goal.for_joints(list(range(self.roles.n)), goal, 0.0, "setpoint",
                                        id=self._id()).to_json())
        return h

    def start_move(self, joint: int, target: float, duration: float,
                   profile: str | None) -> int:
        q = self._measured("move")
        try:
            motion = move_motion(self.roles, joint)
        except JointRolesError as exc:
            raise RobotError(f"move: {exc}") from None
        h, rec = self._new("move", f"move joint {joint + 1}")
        c = list(motion.controlled)
        tgt = q[c].copy()
        tgt[c.index(joint)] = float(target)
        self._follow(rec, motion, q, tgt, float(duration), profile)
        return h

    def start_cartesian(self, command: Cartesian) -> int:
        if self.roles.n_a != 1:
            raise RobotError(f"cartesian: one tip coordinate needs one actuator; the arm has "
                             f"{self.roles.n_a}")
        h, rec = self._new("cartesian", f"cartesian {command.axis}")
        gid = self._id()
        self._motion_id = gid
        if command.sinusoid:
            assert command.amplitude is not None and command.period is not None
            goal = ControllerGoal(gid, "cartesian", axis=command.axis, duration=command.duration,
                                  sinusoid=SinusoidSpec(command.amplitude, command.period,
                                                    command.center))
            self._goal(rec, goal)
            return h
        q = self._measured("cartesian")
        assert command.target is not None
        axis = ("x", "y").index(command.axis)
        x0 = float(self.arm.tip(q)[axis])
        tid = self._id()
        goal = ControllerGoal(gid, "cartesian", axis=command.axis, trajectory_goal=tid,
                              duration=command.duration)
        self._goal(rec, goal)
        self._send_traj(Goal((command.axis,), (command.target,), command.duration,
                             command.profile, id=tid, start=(x0,)).to_json())
        return h

    def start_plan(self, target: Sequence[float]) -> int:
        if self._planner is None:
            raise RobotError("plan: this sequencer has no planner")
        q = self._measured("plan")
        goal = np.array(target, dtype=float)
        h, rec = self._new("plan", f"plan to {_deg(goal)}")
        rec.goal_q = goal
        rec.news.append(f"planning from {_deg(q)} to {_deg(goal)}")
        rec.future = self._planner(q, goal)
        return h

    def motion_status(self, handle: Any) -> MotionStatus:
        rec = self.records[handle]
        if rec.news and rec.state is MotionState.RUNNING:
            rec.message = "; ".join(rec.news)      # every progress event since the last poll
        rec.news.clear()
        return MotionStatus(rec.state, rec.message)

    def cancel(self, handle: Any) -> None:
        rec = self.records.get(handle)
        if rec is None or rec.state is not MotionState.RUNNING:
            return
        if rec.future is not None:
            rec.future.cancel()
            rec.future = None
        if rec.goal is not None:
            self._send_goal(ControllerGoal(self._id(), "cancel", goal=rec.goal).to_json())
        self._end(rec, MotionState.FAILED, "cancelled")

    def hold(self) -> None:
        for rec in self.records.values():
            if rec.state is MotionState.RUNNING:
                if rec.future is not None:
                    rec.future.cancel()
                    rec.future = None
                self._end(rec, MotionState.FAILED, "stopped: the arm is held on its brakes")
        gid = self._id()
        self._motion_id = gid
        self.motion = self.roles.motion(controlled=self.roles.active)
        self._send_goal(ControllerGoal(gid, "hold").to_json())

    def _mode(self, **kw: Any) -> None:
        mid = self._id()
        self._send_mode(Mode(mid, **kw).to_json())

    def _brakes(self, lock: Sequence[int] = (), unlock: Sequence[int] = ()) -> None:
        try:
            motion = brake_motion(self.roles, self.motion, lock, unlock)
        except JointRolesError as exc:
            raise RobotError(str(exc)) from None
        mid = self._id()
        self._motion_id = mid
        self.motion = motion
        self._send_mode(Mode(mid, strategy=motion.strategy.value, controlled=motion.controlled,
                             locked=motion.locked).to_json())

    def lock(self, joints: Sequence[int]) -> None:
        self._brakes(lock=joints)

    def unlock(self, joints: Sequence[int]) -> None:
        self._brakes(unlock=joints)

    def set_controller(self, kind: str) -> None:
        self._mode(controller=kind)

    def set_trajectory(self, kind: str) -> None:
        self._mode(trajectory=kind)

    def set_gains(self, strategy: str, gains: dict[str, GainValue]) -> None:
        if self.gains is None:
            raise RobotError("gains: the controller's gains are not known yet (its latched "
                             "/uarm/controller/gains has not arrived: is it running?)")
        kind = "pid" if set(gains) <= {"kp", "kd", "ki"} else "vsc"
        try:
            entry = self.gains.merged(kind, strategy, gains)
        except (GainsError, ValueError) as exc:
            raise RobotError(str(exc)) from None
        self.gains.set(kind, strategy, entry)
        values = {k: list(v) if isinstance(v, tuple) else v for k, v in entry.items()}
        self._send_goal(ControllerGoal(self._id(), "gains", controller=kind, strategy=strategy,
                                       values=values).to_json())

    # ------------------------------------------------------------ plans
    def _advance_plan(self, rec: _Record) -> None:
        if rec.future is not None:
            if not rec.future.done():
                return
            fut, rec.future = rec.future, None
            try:
                plan, steps = fut.result()
            except Exception as exc:  # NoPathError and every planning refusal: the reason
                self._end(rec, MotionState.FAILED, f"no plan: {exc}")
                return
            rec.plan, rec.steps = plan, steps
            rec.total_steps += len(steps)
            if not steps:
                self._finish_plan(rec)
                return
            segs = ", ".join(f"{s.strategy.value} {s.motion.controlled_joints} to "
                             f"{_deg(s.to_q)}" for s in plan.segments)
            rec.news.append(f"plan: {len(plan.segments)} segment(s), {plan.switches} "
                            f"switch(es), {len(steps)} step(s): {segs}")
            self._start_step(rec, 0)
            return
        if not rec.step_done:
            return
        st = rec.result
        assert st is not None and rec.plan is not None
        step = rec.steps[rec.step]
        where = f"segment {step.segment + 1} step {rec.step + 1}/{len(rec.steps)}"
        if st.state == "settled_outside" or st.failure == "not_at_rest":
            rec.news.append(f"{where}: {st.message}; the next step goes on from there")
        elif st.state != "succeeded":
            self._end(rec, MotionState.FAILED, f"{where} {st.state}: {st.message}")
            return
        if rec.step + 1 < len(rec.steps):
            self._start_step(rec, rec.step + 1)
            return
        self._finish_plan(rec)

    def _finish_plan(self, rec: _Record) -> None:
        """Executed: done when every joint is within ``plan_tol`` of the goal; else plan
        again from where the arm is (the passive joints' drift off the planned surfaces on
        the testbed, section 5.4), at most ``plan_replans`` times."""
        assert rec.goal_q is not None
        q = self._measured("plan")
        err = np.abs(rec.goal_q - q)
        worst = math.degrees(float(err.max()))
        errors = ", ".join(f"{j + 1}: {math.degrees(float(e)):+.3f}"
                           for j, e in enumerate(rec.goal_q - q))
        if worst <= math.degrees(self.plan_tol):
            self._end(rec, MotionState.SUCCEEDED, f"plan executed: {rec.total_steps} step(s), "
                      f"{rec.replans} re-plan(s); final errors {{{errors}}} deg")
            return
        if rec.replans >= self.plan_replans or self._planner is None:
            self._end(rec, MotionState.FAILED, f"the arm ended {worst:.3f} deg from the goal "
                      f"(errors {{{errors}}} deg, tolerance {math.degrees(self.plan_tol):g} "
                      f"deg) after {rec.replans} re-plan(s)")
            return
        rec.replans += 1
        rec.news.append(f"re-planning ({rec.replans}/{self.plan_replans}) from {_deg(q)}: "
                        f"errors {{{errors}}} deg exceed {math.degrees(self.plan_tol):g} deg")
        rec.future = self._planner(q, rec.goal_q)

    def _start_step(self, rec: _Record, i: int) -> None:
        assert rec.plan is not None
        step = rec.steps[i]
        rec.step, rec.step_done, rec.result = i, False, None
        q = self._measured("plan")
        nseg = len(rec.plan.segments)
        in_seg = [k for k, s in enumerate(rec.steps) if s.segment == step.segment]
        rec.news.append(f"segment {step.segment + 1}/{nseg} ({step.motion.describe()}): step "
                        f"{in_seg.index(i) + 1}/{len(in_seg)} to {_deg(step.q_c_target)} in "
                        f"{step.duration:.2f} s")
        self._follow(rec, step.motion, q, np.asarray(step.q_c_target, dtype=float),
                     float(step.duration), "quintic")
