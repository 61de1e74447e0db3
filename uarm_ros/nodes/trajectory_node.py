"""The ``trajectory`` node: the trajectory-generation module of Figure 4.21 (section 4.8.2).

It holds one trajectory object of the control core, chosen at run time -- a set-point
generator (:class:`~uarm_ros.control.SetPoint`), a linear interpolator
(:class:`~uarm_ros.control.LinearInterpolation`), a cubic spline follower
(:class:`~uarm_ros.control.CubicSplineTrajectory`) or the fifth-order polynomial
(:class:`~uarm_ros.control.QuinticTrajectory`) -- and publishes its sample for the
controlled coordinates on ``/uarm/trajectory/reference`` every cycle (``rate_hz``, 100 Hz),
stamped with the cycle's time (the time the reference is for).

What it reads
- ``/uarm/trajectory/goal`` (:class:`uarm_msgs_py.trajectory_goal.Goal`): a new reference from the
  current cycle on, from ``start`` (default: the current reference of the same
  coordinates, else where the arm is) to ``target`` in ``duration`` with ``profile``
  (default: the node's current one). Replies on ``/uarm/trajectory/status``: ``running``
  (with ``t_end``), then ``finished`` at the first cycle at or after ``t_end``;
  ``replaced`` when a newer goal or a new set of controlled joints takes over first;
  ``rejected`` with the reason (joint numbers, joint limits, no joint state yet...).
- ``/uarm/controller/mode_request`` (:class:`uarm_msgs_py.mode.Mode`): ``trajectory``
  selects the default profile; ``controlled`` different from the coordinates referenced
  now makes the node hold the new controlled joints where they are (a set-point at the
  measured angles) until a goal moves them, so the controller always has a reference for
  what it controls, from the same tick on.
- ``/uarm/joint_states``: where the arm is (delay 0 in lockstep).
At start it holds the joints of ``controlled`` where they are, once a joint state arrives.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from uarm_msgs_py.convert import JointStateArrays, msg_to_joint_state, reference_to_msg
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import PROFILES, ObjectItem, parse_mode
from uarm_msgs_py.names import (
    CARTESIAN_NAMES,
    JOINT_STATES,
    MODE_REQUEST,
    REFERENCE,
    TRAJECTORY_GOAL,
    TRAJECTORY_STATUS,
)
from uarm_msgs_py.trajectory_goal import Goal, GoalStatus, parse_goal
from uarm_ros.control import CubicSplineTrajectory, SetPoint, Trajectory, TrajectoryError
from uarm_ros.control.library import Library, LibraryError
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.common import arm_spec, load_arm
from uarm_ros.nodes.params import ParamSpec, rate_spec, unique_joints
from uarm_ros.units import rad_to_deg


class GoalRejected(ValueError):
    """A goal that cannot be applied; the message says why."""


class TrajectoryNode(UarmNode):
    """Trajectory objects chosen at run time -> the reference of the controlled coordinates."""

    NAME = "trajectory"
    PARAMS = (
        rate_spec(100.0),
        arm_spec(),
        ParamSpec("profile", "quintic", "trajectory object of goals that name none: "
                  f"{', '.join(PROFILES)} or a plug-in (uarm_ros.trajectories entry points)"),
        ParamSpec("controlled", (1,), "joints (1-based) held where they are from the start",
                  check=unique_joints),
    )

    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.n = self.arm.n
        self.limits = self.arm.joint_limits()
        self.library = Library()
        self.profile: str = self.p.profile
        self.current: Trajectory | None = None
        self.names: tuple[str, ...] = ()
        self.goal_id: int | None = None
        self.t_end = 0.0
        self._hold: tuple[str, ...] | None = self._joint_names(self.p.controlled)
        self._goals: list[Goal] = []
        self._msg = JointTrajectory()
        self.published = 0
        self.joints = self.state_input(JOINT_STATES, JointState, self._convert, delay=0)
        self.goal_in = self.event_input(TRAJECTORY_GOAL, String, self._on_goal)
        self.mode_in = self.event_input(MODE_REQUEST, String, self._on_mode)
        self.reference = self.output(REFERENCE, JointTrajectory)
        self.status = self.output(TRAJECTORY_STATUS, String, event=True)

    def _convert(self, msg: JointState) -> JointStateArrays:
        return msg_to_joint_state(msg, self.n)

    def _joint_names(self, joints: tuple[int, ...]) -> tuple[str, ...]:
        bad = [j for j in joints if j > self.n]
        if bad:
            raise ValueError(f"controlled: joints {bad}; the arm has joints 1..{self.n}")
        return tuple(f"joint{j}" for j in joints)

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        bad = [j for j in values.get("controlled", ()) if j > self.n]
        if bad:
            return f"controlled: joints {bad}; the arm has joints 1..{self.n}"
        try:
            self.library.trajectory_item(values["profile"])
        except LibraryError as exc:
            return f"profile: {exc}"
        return None

    def on_parameters(self, changed: dict[str, Any]) -> None:
        if "profile" in changed:
            self.profile = self.p.profile

    # ------------------------------------------------------------ events
    def _on_goal(self, msg: String) -> None:
        try:
            self._goals.append(parse_goal(msg.data))
        except MessageError as exc:
            self._reply(GoalStatus(_id_of(msg.data), "rejected", str(exc)))

    def _on_mode(self, msg: String) -> None:
        mode = parse_mode(msg.data)          # MessageError: reported by the base, dropped
        if mode.trajectory is not None:
            try:
                self.library.trajectory_item(mode.trajectory)
                self.profile = mode.trajectory
            except LibraryError as exc:
                self.get_logger().warning(f"trajectory request {mode.id}: {exc}; keeping "
                                          f"{self.profile}")
        if mode.controlled is not None:
            names = tuple(f"joint{j + 1}" for j in mode.controlled)
            if names != self.names:
                self._hold = names

    def _reply(self, status: GoalStatus) -> None:
        self.status.publish(String(data=status.to_json()))

    # ------------------------------------------------------------ the cycle
    def cycle(self, tick: Tick) -> None:
        js = self.joints.value
        if self._hold is not None and js is not None:
            names, self._hold = self._hold, None
            if names != self.names:
                self._end_goal("replaced", "the controlled joints changed")
                self.current = SetPoint(self._measured(names, js), tick.t)
                self.names = names
        for goal in self._goals:
            try:
                self._start_goal(goal, tick, js)
            except (GoalRejected, TrajectoryError, MessageError) as exc:
                self._reply(GoalStatus(goal.id, "rejected", str(exc), goal.names))
        self._goals.clear()
        if self.current is None:
            return
        ref = self.current.sample(tick.t)
        self.reference.publish(reference_to_msg(self.names, ref.q, ref.qd, ref.qdd, tick.stamp,
                                                self._msg))
        self.published += 1
        if self.goal_id is not None and tick.t >= self.t_end:
            self._end_goal("finished", "the reference has reached the target")

    def _end_goal(self, state: str, message: str) -> None:
        if self.goal_id is not None:
            self._reply(GoalStatus(self.goal_id, state, message, self.names, self.t_end))
            self.goal_id = None

    def _measured(self, names: tuple[str, ...], js: JointStateArrays) -> np.ndarray:
        if names[0] in CARTESIAN_NAMES:
            tip = self.arm.tip(js.q)
            return np.array([tip[CARTESIAN_NAMES.index(c)] for c in names])
        return np.array([js.q[int(c[5:]) - 1] for c in names])

    def _start_goal(self, goal: Goal, tick: Tick, js: JointStateArrays | None) -> None:
        bad = [j + 1 for j in goal.joints if j >= self.n]
        if bad:
            raise GoalRejected(f"joints {bad}: the arm has joints 1..{self.n}")
        for point, what in ((goal.target, "target"), *((p, "via point") for p in goal.via)):
            for j, value in zip(goal.joints, point, strict=False):
                lo, hi = self.limits[j]
                if not lo <= value <= hi:
                    raise GoalRejected(
                        f"joint {j + 1} {what} {rad_to_deg(value):.3f} deg is outside its limits "
                        f"[{rad_to_deg(lo):.1f}, {rad_to_deg(hi):.1f}] deg")
        profile = goal.profile or self.profile
        try:
            item = self.library.trajectory_item(profile)   # name(key=value, ...) too
        except LibraryError as exc:
            raise GoalRejected(str(exc)) from None
        if item.name != "setpoint" and goal.duration <= 0:
            raise GoalRejected(f"duration {goal.duration} s with profile {profile!r}; a moving "
                               "profile needs a duration > 0")
        if goal.start is not None:
            start = np.array(goal.start)
        elif self.current is not None and self.names == goal.names:
            start = np.array(self.current.sample(tick.t).q)
        elif js is not None:
            start = self._measured(goal.names, js)
        else:
            raise GoalRejected("no joint state yet: cannot start from where the arm is")
        target = np.array(goal.target)
        t0, t1 = tick.t, tick.t + goal.duration
        if item.name == "setpoint" or goal.duration == 0:
            profile, item, t1 = "setpoint", ObjectItem("setpoint"), t0
        times = [t0, *(t0 + v for v in goal.via_times), t1]
        points = np.array([start, *goal.via, target])
        try:                                 # the library's object (a built-in or a plug-in)
            traj: Trajectory = self.library.trajectory(item, times, points)
        except LibraryError as exc:
            raise GoalRejected(str(exc)) from None
        if isinstance(traj, CubicSplineTrajectory) and not goal.cartesian:
            self._check_overshoot(traj, goal)
        self._end_goal("replaced", f"replaced by goal {goal.id}")
        self.current, self.names, self.goal_id, self.t_end = traj, goal.names, goal.id, t1
        self._hold = None
        self._reply(GoalStatus(goal.id, "running", f"{profile} to {list(goal.target)} in "
                               f"{goal.duration} s", goal.names, t1))

    def _check_overshoot(self, spline: CubicSplineTrajectory, goal: Goal) -> None:
        """A spline through via points swings beyond them between the knots: refuse one
        that would take a joint's reference outside its limits."""
        lo, hi = spline.extremes()
        for k, j in enumerate(goal.joints):
            a, b = self.limits[j]
            if lo[k] < a or hi[k] > b:
                raise GoalRejected(
                    f"joint {j + 1}: the cubic spline through the via points swings to "
                    f"[{rad_to_deg(lo[k]):.3f}, {rad_to_deg(hi[k]):.3f}] deg, outside its "
                    f"limits [{rad_to_deg(a):.1f}, {rad_to_deg(b):.1f}] deg; move the via "
                    "points or times, or use profile linear")

    def diagnostics(self) -> dict[str, Any]:
        return {"profile": self.profile, "names": ",".join(self.names),
                "goal": self.goal_id if self.goal_id is not None else "none",
                "published": self.published}


def _id_of(text: str) -> int:
    import json

    try:
        value = json.loads(text).get("id", 0)
        return value if isinstance(value, int) and value >= 0 else 0
    except (ValueError, AttributeError):
        return 0
