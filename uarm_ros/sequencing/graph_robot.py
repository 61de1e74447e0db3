"""The sequencer's :class:`~uarm_ros.sequencing.Robot` over the graph: goals and mode requests
to the controller and trajectory nodes, their statuses back. Pure Python (the node gives it
the functions that publish and the latest joint state), so it is tested without ROS.

What each call sends (JSON of :mod:`uarm_msgs_py.controller_msgs`, ``.goal`` and ``.mode``; one
counter numbers every goal and request, so that the controller's status ids never collide)

- with a :class:`GraphGuard` (the node's), ``start_ptp``, ``start_ptp_xy`` (inverse
  kinematics from the measured state first), ``start_move`` of a passive joint and each plan's
  steps first have the guard's job predict the motion (phase "guard", polled like a plan; a
  ptp waits up to ``ack_timeout`` for the controller's latched gains): a refusal fails the
  motion before anything is sent ("refused before moving: ..."), a sequence is what the
  ptp goal asks for, a plan fallback runs as a plan's steps.
- ``start_ptp``: a controller ``ptp`` goal (the motion is the goal), and a set-point
  trajectory goal of every joint at the target, so that the reference topic shows the
  PTP's set-point q^d (the controller's runner uses its own).
- ``start_move``: the motion of :func:`~uarm_ros.control.motions.move_motion` as a controller
  ``follow`` goal (the mode change) and a trajectory goal for its controlled joints from
  their measured angles to the target (the joint's new angle, the others where they are).
- ``start_cartesian``: a trajectory goal of the tip coordinate and a ``cartesian`` goal
  following it (set-point form), or a ``cartesian`` goal with its sinusoid.
- ``start_plan``: has the planner plan (the node's: a worker process,
  :mod:`uarm_ros.planning.worker`: :func:`~uarm_ros.planning.plan_path` from the measured
  configuration among the configured obstacles, then
  :func:`~uarm_ros.planning.execution_steps`), reporting its progress (at most once a
  second); a plan that cannot be made fails with the planner's reason before anything
  moves. Then each execution step is a ``follow`` goal (the step's motion) plus a quintic
  trajectory goal of its controlled joints, the next one once the controller reports the
  step at rest; every step reports its segment.
- ``start_reset`` (simulation only): refused when no simulated plant listens on
  ``/uarm/plant/reset`` (real hardware: the reason says so); else a controller ``hold``
  (every brake engaged, zero torque: nothing pulls the arm back where it was), once the
  controller has answered it a reset request to the plant, once the plant has answered
  it the measured joint state within two counts of the target and at rest.
- ``cancel``: a controller ``cancel`` of the motion's current goal; ``hold``: a controller
  ``hold`` (every brake engaged, zero torque).
- ``lock``/``unlock``: a mode request with the motion of
  :func:`~uarm_ros.control.motions.brake_motion` from the controller's current one (its
  latched ``/uarm/controller/mode``, or what was last requested).
- ``set_controller``/``set_trajectory``: a mode request; ``set_gains``: the entry completed
  from the controller's latched gains table (refused when it cannot be), sent whole.

A motion whose controller goal gets no status within ``ack_timeout`` s of the node's clock
fails ("is the controller running?"); until then the goal is sent again every ``RESEND_S``
(a controller started again is discovered endpoint by endpoint: its heartbeat can arrive
before its goal reader has matched, and a goal published then is lost; the controller
applies a resend once). The controller's verdicts map to the executor's: a
goal that ``succeeded`` succeeds; one that ``settled_outside`` (reached, then left its band),
``failed`` or was ``rejected`` fails with the controller's message, which says what
happened. A plan step that came to rest outside its band (or is still moving within it)
is reported and the next step goes on from where it stopped, as in the simulated plan
execution; the plan's final check (``plan_tol``, re-planning) judges the whole.
A goal that failed so is superseded by a hold goal, sent after it: a controller that was
only frozen (``kill -STOP``, a stalled host) and answers it late holds the arm instead of
running a motion nobody supervises. The node tells the robot when the controller's heartbeat
stops (:meth:`GraphRobot.controller_lost`): every running motion fails with the reason (a
controller alive beside a dead servo node is told to hold), and motions, brakes and
settings are refused until it returns (:meth:`GraphRobot.controller_back`). Motions are
refused while an active joint is measured outside its power range (the arm's joint limits,
where the hardware cuts the motor), and a motion failing there says how to recover
(``reset(...)`` in simulation).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uarm_msgs_py.controller_msgs import ControllerGoal, ControllerStatus, SinusoidSpec
from uarm_msgs_py.mode import Mode, ObjectItem, ParamValue
from uarm_msgs_py.names import PLANT_RESET
from uarm_msgs_py.plant_msgs import ResetRequest, ResetStatus
from uarm_msgs_py.trajectory_goal import Goal
from uarm_ros.control.breakaway import breakaway_from_dict
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import GainSet, GainsTable
from uarm_ros.control.goals import RestCriterion
from uarm_ros.control.guard import (
    GuardedPtp,
    GuardMargins,
    GuardRequest,
    MotionRefused,
    check_brakes,
    check_torque,
    predict_steps,
)
from uarm_ros.control.library import Library, LibraryError
from uarm_ros.control.motions import brake_motion, move_motion
from uarm_ros.control.trajectories import CubicSplineTrajectory
from uarm_ros.model import Arm, JointRoles, JointRolesError, Motion
from uarm_ros.model.arm import Friction
from uarm_ros.model.errors import UnreachableError
from uarm_ros.model.inverse_kinematics import inverse_kinematics
from uarm_ros.planning import ExecutionStep, Plan
from uarm_ros.planning.obstacles import Obstacles
from uarm_ros.sequencing.commands import Cartesian, GainValue
from uarm_ros.sequencing.errors import RobotError
from uarm_ros.sequencing.robot import MotionState, MotionStatus
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]
KEEP_ENDED = 100
"""Ended motions kept for motion_status (older ones are forgotten)."""
PROGRESS_EVERY_S = 1.0
"""Wall time between two progress messages of a plan being made."""
RESET_COUNTS = 2
"""reset(...) ends when every joint reads within this many encoder counts of the target."""
RESET_REST = math.radians(0.5)
"""... and moves slower than this (rad/s) by the measured velocity."""
RESET_SETTLE_S = 5.0
"""... within this time of the plant's answer (else it fails)."""
_COUNT = 2 * math.pi / 4096
RESEND_S = 0.25
"""s: an unanswered controller goal is sent again this often, until ``ack_timeout``."""


class PlanJob(Protocol):
    """A plan being made (:class:`uarm_ros.planning.worker.PlanJob`): polled, never waited on."""

    def done(self) -> bool: ...

    def result(self) -> Any: ...

    def cancel(self) -> bool: ...

    def progress(self) -> str | None: ...


Planner = Callable[[Array, Array], PlanJob]
"""planner(q_start, q_goal) -> the job making (plan, execution steps); its result raises the
planner's error."""


@dataclass(frozen=True)
class GraphGuard:
    """The guard of the graph's motions (:mod:`uarm_ros.control.guard`): ``submit`` runs a
    :class:`~uarm_ros.control.guard.GuardRequest` where it cannot hold the graph (the node's
    planning worker process) and returns its job, polled like a plan's; ``arm`` has the
    limits the plant enforces (:func:`~uarm_ros.simulation.guarded.guarded_limits`),
    ``friction`` is the one the plant (or the hardware's plant file) adds
    (:func:`~uarm_ros.simulation.guarded.plant_friction`), ``criterion`` the controller's
    lock criterion, ``obstacles`` the configured ones, ``brake_torque`` what an engaged
    brake of the plant holds (N m; None: anything,
    :func:`~uarm_ros.simulation.guarded.plant_brake_torque`)."""

    submit: Callable[[GuardRequest], PlanJob]
    arm: Arm
    friction: Friction | None
    criterion: RestCriterion
    margins: GuardMargins | None = None
    obstacles: Obstacles | None = None
    brake_torque: float | None = None


def _args(q: Any) -> str:
    """Angles (rad) as a command's arguments in degrees."""
    return ", ".join(f"{round(math.degrees(float(v)), 1):g}" for v in np.atleast_1d(q))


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
    goal_text: str = ""                 # the goal as sent, resent until answered
    resent_at: float = 0.0
    # plans
    future: PlanJob | None = None
    shown_at: float = -math.inf        # wall time of the last progress message
    plan: Plan | None = None
    steps: tuple[ExecutionStep, ...] = ()
    step: int = -1
    step_done: bool = False
    goal_q: Array | None = None         # plans and resets: the configuration to reach
    replans: int = 0
    total_steps: int = 0
    result: ControllerStatus | None = None
    results: list[ControllerStatus] = field(default_factory=list)
    # guarded motions: what starts once the guard accepts (phase "guard" meanwhile)
    sequence: tuple[int, ...] | None = None   # ptp: the sequence asked for (0-based)
    follow: tuple[Any, ...] | None = None     # move: _follow's arguments
    gains_request: tuple[str, dict[str, Any]] | None = None   # gains(...) waiting for the table
    guard_q: Array | None = None              # ptp: the measured start the guard predicts from
    # resets: "hold" (the controller's answer), "plant" (the plant's), "settle" (the state)
    phase: str = ""
    reset_id: int | None = None
    wall_at: float = 0.0               # wall time the phase began


class GraphRobot:
    """The Robot Protocol over the graph (module docstring).

    ``send_goal``/``send_mode``/``send_trajectory``/``send_reset`` publish one JSON text
    each; ``joint_state()`` returns the latest measured q (rad) or None, ``velocity()`` the
    measured qd; ``clock()`` the node's time (s), ``wall()`` a monotonic wall clock (the
    answers awaited while a lockstep run is held); ``planner`` starts a plan (None:
    ``plan(...)`` is refused); ``reset_listeners()`` counts the simulated plants listening
    for resets (0: ``reset(...)`` is refused), ``goal_listeners()`` the controller goal
    readers matched (while there is none, a goal's answer is not yet due: its ``ack_timeout``
    starts once one is; a dead controller is caught by the heartbeat check)."""

    def __init__(self, arm: Arm, roles: JointRoles, *, send_goal: Callable[[str], None],
                 send_mode: Callable[[str], None], send_trajectory: Callable[[str], None],
                 joint_state: Callable[[], Array | None], clock: Callable[[], float],
                 planner: Planner | None = None, ack_timeout: float = 1.0,
                 plan_tol: float = math.radians(0.5), plan_replans: int = 2,
                 log: Callable[[str], None] | None = None,
                 send_reset: Callable[[str], None] | None = None,
                 reset_listeners: Callable[[], int] = lambda: 0,
                 goal_listeners: Callable[[], int] = lambda: 1,
                 velocity: Callable[[], Array | None] = lambda: None,
                 wall: Callable[[], float] = time.monotonic,
                 guard: GraphGuard | None = None) -> None:
        self.arm, self.roles = arm, roles
        self._send_goal, self._send_mode, self._send_traj = send_goal, send_mode, send_trajectory
        self._send_reset, self._reset_listeners = send_reset, reset_listeners
        self._goal_listeners = goal_listeners
        self._qd, self._wall = velocity, wall
        self._lib: Library | None = None
        self._q, self._clock, self._planner = joint_state, clock, planner
        self.ack_timeout = float(ack_timeout)
        self.plan_tol, self.plan_replans = float(plan_tol), int(plan_replans)
        self._log = log or (lambda line: None)
        self.guard = guard
        self._breakaway: dict[str, float] | None = None
        self.du: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
        self.torque_limit: tuple[float, ...] | None = None   # N m, the controller's chain's
        self._next_id = 1
        self._next_handle = 1
        self.records: dict[int, _Record] = {}
        self._by_goal: dict[int, int] = {}        # controller goal id -> handle
        self.motion: Motion = roles.motion(controlled=roles.active)
        self._motion_id = 0                        # the id that set self.motion
        self.gains: GainsTable | None = None
        self.requests_failed: list[ControllerStatus] = []
        self.controller_down = ""                 # why the controller is taken for dead
        lim = arm.joint_limits(default=(-math.inf, math.inf))
        self._power = [(j, float(lim[j, 0]), float(lim[j, 1])) for j in roles.active]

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

    def on_gains(self, table: dict[str, dict[str, dict[str, Any]]], source: str,
                 breakaway: dict[str, float] | None = None,
                 du: tuple[float, float, float, float] | None = None,
                 torque_limit: tuple[float, ...] | None = None) -> None:
        """The controller's latched gains table (with its breakaway integral, the gains
        file's units, and its model's uncertainty ``du``: the guard predicts with the
        controller's own laws on the controller's own model, arm.scaled(du), as simulate
        does; ``torque_limit`` N m per active joint, what its chain lets through: the guard
        refuses a move or plan step that needs more, and a ptp's rollout is clipped to it)."""
        brk = None if breakaway is None else breakaway_from_dict(breakaway, f"{source}: "
                                                                 "breakaway")
        self._breakaway = breakaway
        self.gains = GainsTable(table, source, brk)
        self.du = du if du is not None else (1.0, 1.0, 1.0, 1.0)
        self.torque_limit = torque_limit

    def _guard_arm(self, g: GraphGuard) -> Arm:
        """The model the guard predicts on: the controller's, arm.scaled(du), with the
        limits of the graph's plant."""
        return g.arm if self.du == (1.0, 1.0, 1.0, 1.0) else g.arm.scaled(self.du)

    def _guard_gains(self, what: str) -> GainSet | None:
        """The controller's VSC gains for the guard (None: its latched table has not come)."""
        if self.gains is None:
            return None
        try:
            return self.gains.gain_set("vsc")
        except (GainsError, KeyError) as exc:
            raise RobotError(f"{what}: the guard needs the controller's VSC gains: {exc}") \
                from None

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
        if rec.kind == "reset":
            if st.state == "succeeded":
                self._reset_to_plant(rec)
            elif st.state == "failed":
                self._end(rec, MotionState.FAILED, f"the controller did not hold the arm for "
                          f"the reset: {st.message}")
            return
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
        if state is MotionState.FAILED and rec.kind not in ("reset", "setting"):
            note = self._power_note()
            if note and note not in message:
                message = f"{message}; {note}"
        rec.state, rec.message = state, message
        if rec.goal is not None:
            self._by_goal.pop(rec.goal, None)

    def on_plant_status(self, st: ResetStatus) -> None:
        """The plant's answer to a reset request (the node calls it for every one)."""
        for rec in self.records.values():
            if rec.kind == "reset" and rec.reset_id == st.id and rec.phase == "plant" \
                    and rec.state is MotionState.RUNNING:
                if st.state == "succeeded":
                    rec.phase, rec.wall_at = "settle", self._wall()
                    rec.news.append(st.message)
                else:
                    self._end(rec, MotionState.FAILED, f"the plant refused the reset: "
                              f"{st.message}")
                return

    @property
    def awaiting_plant(self) -> bool:
        """A reset waits for the plant's answer (the node holds the lockstep meanwhile)."""
        return any(r.state is MotionState.RUNNING and r.phase == "plant"
                   for r in self.records.values())

    # ------------------------------------------------------------ the controller's heartbeat
    def controller_lost(self, reason: str, hold: bool = False) -> None:
        """The controller, or a node of the servo chain it needs (``hold``: the controller
        itself is alive and is told to hold the arm on its brakes, zero torque,
        :meth:`_supersede`), is taken for dead: every motion that needs it fails with
        ``reason``, and new motions, brakes and settings are refused with it until
        :meth:`controller_back`. (A controller that was only frozen fails its goal itself
        when it runs again: its ``max_gap_s``.)"""
        self.controller_down = reason
        for rec in self.records.values():
            if rec.state is MotionState.RUNNING and (rec.kind != "reset" or rec.phase == "hold"):
                if rec.future is not None:
                    rec.future.cancel()
                    rec.future = None
                self._end(rec, MotionState.FAILED, reason)
        if hold:
            self._supersede()

    def _supersede(self) -> None:
        """A hold goal after every goal sent so far: the controller's abort, every brake
        engaged and zero torque (two controllers under one name then command the same).
        Goals are applied in order, so a controller that comes back from a freeze and
        answers a goal the sequencer has already failed runs this hold after it, not an
        unsupervised motion."""
        gid = self._id()
        self._motion_id = gid
        self.motion = self.roles.motion(controlled=self.roles.active)
        self._send_goal(ControllerGoal(gid, "hold").to_json())

    def controller_back(self) -> None:
        """The controller's heartbeat came back."""
        self.controller_down = ""

    def _require_controller(self, what: str) -> None:
        if self.controller_down:
            raise RobotError(f"{what}: {self.controller_down}")

    # ------------------------------------------------------------ power range
    def _power_note(self, q: Array | None = None) -> str:
        """What to say when an active joint is measured outside its power range ("": none)."""
        if q is None:
            q = self._q()
            if q is None:
                return ""
        out = [(j, lo, hi) for j, lo, hi in self._power if not lo - 1e-9 <= q[j] <= hi + 1e-9]
        if not out:
            return ""
        j, lo, hi = out[0]
        example = [float(v) for v in q]
        for k, lo_k, hi_k in out:
            example[k] = 0.0 if lo_k <= 0.0 <= hi_k else 0.5 * (lo_k + hi_k)
        ex = ", ".join(f"{round(math.degrees(v), 1):g}" for v in example)
        return (f"joint {j + 1} at {math.degrees(float(q[j])):+.3f} deg is outside its power "
                f"range [{math.degrees(lo):g}, {math.degrees(hi):g}] deg, where its motor is "
                f"off: to recover, put the simulated arm back with reset(...) (e.g. "
                f"reset({ex})), or on the real arm power it off and bring it back by hand")

    def _require_power(self, q: Array | None, what: str) -> None:
        note = self._power_note(q) if q is not None else ""
        if note:
            raise RobotError(f"{what}: {note}")

    def update(self) -> None:
        """Once per sequencer cycle, before the executor's tick: plans, resets and answer
        timeouts."""
        now = self._clock()
        for rec in list(self.records.values()):
            if rec.state is not MotionState.RUNNING:
                continue
            if rec.phase == "gains":
                if self.gains is not None:
                    if rec.kind == "setting":
                        self._gains_came(rec)
                    else:
                        self._submit_ptp_guard(rec)
                elif self._wall() - rec.wall_at > self.ack_timeout:
                    why = "gains: the controller's gains are not known" if rec.kind == "setting" \
                        else "refused before moving: the guard needs the controller's gains"
                    self._end(rec, MotionState.FAILED, f"{why}, and its latched "
                              f"/uarm/controller/gains did not come within "
                              f"{self.ack_timeout:g} s: is it running?")
            elif rec.phase == "guard":
                self._advance_guard(rec)
            elif rec.kind == "plan":
                self._advance_plan(rec)
            elif rec.kind == "reset" and rec.phase in ("plant", "settle"):
                self._advance_reset(rec)
            if rec.state is MotionState.RUNNING and rec.goal is not None and not rec.acked:
                if rec.goal_text and self._goal_listeners() == 0:
                    rec.sent_at = now                # not due before a reader has matched
                if now - rec.sent_at > self.ack_timeout:
                    what = "request" if rec.kind == "setting" else "goal"
                    self._end(rec, MotionState.FAILED, f"the controller did not answer {what} "
                              f"{rec.goal} within {self.ack_timeout:g} s: is it running?")
                    if rec.goal_text:          # a goal (not a setting) may yet arrive:
                        self._supersede()      # it must not run
                elif rec.goal_text and now - rec.resent_at >= RESEND_S:
                    rec.resent_at = now              # it may have gone out unmatched
                    self._send_goal(rec.goal_text)

    @property
    def planning(self) -> bool:
        """A plan or a guard is being computed, or a guarded ptp waits for the controller's
        latched gains (the node holds the lockstep meanwhile: when the motion starts must
        not depend on how long the worker or the gains take in wall time)."""
        return any(r.state is MotionState.RUNNING and (r.future is not None or r.phase == "gains")
                   for r in self.records.values())

    # ------------------------------------------------------------ sending
    def _expect(self, rec: _Record, gid: int, text: str = "") -> None:
        """``rec`` waits for the controller's answer to request ``gid``, at most
        ``ack_timeout``; ``text``, a goal, is resent until answered ('' for a mode request:
        not idempotent, not resent)."""
        if rec.goal is not None:
            self._by_goal.pop(rec.goal, None)
        rec.goal, rec.sent_at, rec.acked = gid, self._clock(), False
        rec.resent_at, rec.goal_text = rec.sent_at, text
        self._by_goal[gid] = rec.handle

    def _goal(self, rec: _Record, goal: ControllerGoal) -> None:
        self._expect(rec, goal.id, goal.to_json())
        self._send_goal(rec.goal_text)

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

    def _motion_start(self, what: str, need_state: bool = True) -> Array | None:
        """The checks before a motion: the controller alive, every active joint inside its
        power range; the measured q (None when not needed and not known)."""
        self._require_controller(what)
        q = self._measured(what) if need_state else self._q()
        self._require_power(q, what)
        return None if q is None else np.array(q, dtype=float)

    def _follow(self, rec: _Record, motion: Motion, q: Array, target_c: Array,
                duration: float, profile: str | None,
                via: tuple[tuple[float, ...], ...] = (), via_times: tuple[float, ...] = (),
                *, step: bool = False) -> None:
        """A follow goal for ``motion`` and the trajectory goal it follows (through the
        controlled coordinates' ``via`` points at ``via_times``, if any); ``step``: a plan's
        step (the controller brakes its passive joints after its lock_timeout_s, a move's
        after move_lock_timeout_s)."""
        c = list(motion.controlled)
        tid = self._id()
        gid = self._id()
        self._motion_id = gid
        self.motion = motion
        goal = ControllerGoal(gid, "follow", target=tuple(float(v) for v in target_c),
                              controlled=tuple(c), trajectory_goal=tid, duration=duration,
                              step=step)
        self._goal(rec, goal)
        self._send_traj(Goal.for_joints(c, target_c, duration, profile, id=tid,
                                        start=tuple(float(v) for v in q[c]), via=via,
                                        via_times=via_times).to_json())

    # ------------------------------------------------------------ the Protocol
    def start_ptp(self, target: Sequence[float], sequence: Sequence[int] | None) -> int:
        if self.guard is None:
            self._motion_start("ptp", need_state=False)
            h, rec = self._new("ptp", f"ptp to {_deg(target)}")
            self._send_ptp(rec, target, sequence)
            return h
        q = self._motion_start("ptp")
        assert q is not None
        self._guard_gains("ptp")                  # a table without VSC gains: refused now
        goal = np.array(target, dtype=float)
        h, rec = self._new("ptp", f"ptp to {_deg(goal)}")
        rec.goal_q = goal
        rec.sequence = None if sequence is None else tuple(sequence)
        rec.guard_q = q
        self._submit_ptp_guard(rec)
        return h

    def _submit_ptp_guard(self, rec: _Record) -> None:
        """The ptp's guard job, once the controller's gains are known (phase "gains" until
        then: they come on a latched topic, usually before any command; a motion waits for
        them up to ``ack_timeout`` s, as for the controller's answer)."""
        g = self.guard
        assert g is not None and rec.goal_q is not None and rec.guard_q is not None
        gains = self._guard_gains("ptp")
        if gains is None:
            if rec.phase != "gains":      # a wall-time wait: a lockstep run is held meanwhile
                rec.phase, rec.wall_at = "gains", self._wall()
            return
        q, goal = rec.guard_q, rec.goal_q
        rec.phase = "guard"
        rec.news.append(f"guard: predicting the motion from {_deg(q)} to {_deg(goal)}")
        rec.future = g.submit(GuardRequest(
            "ptp", self._guard_arm(g), self.roles, q, gains, goal,
            "auto" if rec.sequence is None else tuple(j + 1 for j in rec.sequence),
            criterion=g.criterion, margins=g.margins, obstacles=g.obstacles,
            friction=g.friction, torque_limit=self.torque_limit, brake_torque=g.brake_torque))

    def start_ptp_xy(self, point: tuple[float, float], sequence: Sequence[int] | None) -> int:
        q = self._motion_start("ptp_xy")
        assert q is not None
        try:
            ik = inverse_kinematics(self.arm, self.roles, point, q)
        except (UnreachableError, ValueError) as exc:
            raise RobotError(f"ptp_xy: {exc}") from None
        h = self.start_ptp(ik.q.tolist(), sequence)
        rec = self.records[h]
        rec.label = f"ptp_xy to ({point[0]:g}, {point[1]:g}) m"
        rec.news.insert(0, f"inverse kinematics: ({point[0]:g}, {point[1]:g}) m -> "
                        f"{_deg(ik.q)} ({ik.rule}: {ik.reason}; tip error {ik.tip_error:.2e} m)")
        return h

    def _send_ptp(self, rec: _Record, target: Sequence[float],
                  sequence: Sequence[int] | None) -> None:
        gid = self._id()
        self._motion_id = gid
        goal = tuple(float(v) for v in target)
        self._goal(rec, ControllerGoal(gid, "ptp", target=goal,
                                       sequence=None if sequence is None else tuple(sequence)))
        # the reference of a PTP is its set-point (section 4.1): the trajectory node shows it
        # (the controller's runner holds its own; this one is for bags and users)
        self._send_traj(Goal.for_joints(list(range(self.roles.n)), goal, 0.0, "setpoint",
                                        id=self._id()).to_json())

    def start_move(self, joint: int, target: float, duration: float, profile: str | None,
                   via: Sequence[float] = (), via_times: Sequence[float] = ()) -> int:
        q = self._motion_start("move")
        assert q is not None
        try:
            motion = move_motion(self.roles, joint)
        except JointRolesError as exc:
            raise RobotError(f"move: {exc}") from None
        h, rec = self._new("move", f"move joint {joint + 1}")
        c = list(motion.controlled)
        tgt = q[c].copy()
        k = c.index(joint)
        tgt[k] = float(target)
        points = []
        for angle in via:               # the other controlled joints stay where they are
            point = q[c].copy()
            point[k] = float(angle)
            points.append(tuple(float(v) for v in point))
        if via and profile is None:
            profile = "cubic"
        follow = (motion, q, tgt, float(duration), profile, tuple(points),
                  tuple(float(t) for t in via_times))
        uncontrolled = [j + 1 for j in self.roles.active if j not in c]
        end = q.copy()
        end[joint] = float(target)
        # predicted along the reference the trajectory node will make: the cubic spline
        # through the via points; the quintic (the node's default profile) otherwise
        reference, how = None, ""
        if profile == "cubic":
            reference = CubicSplineTrajectory(
                [0.0, *(float(t) for t in via_times), float(duration)],
                np.array([q[c], *points, tgt], dtype=float))
            how = f" along the cubic spline through {len(points)} via point(s)" if points \
                else " on its cubic"
        elif profile not in (None, "quintic", "setpoint"):
            how = (f" (its {profile} reference predicted as the quintic to its target: the "
                   "guard models smooth references, the quintic and the cubic spline)")
        step = ExecutionStep(0, motion, tgt, float(duration), q.copy(), end, 0.0, reference)
        what = f"move joint {joint + 1}"
        if self.guard is None or not uncontrolled:
            # no joint left uncontrolled, but a reference the motor cannot drive (the
            # controller would saturate and overshoot): checked here, a quintic's torque is
            # cheap (no worker)
            why = self._too_fast(step, q, what)
            if why is not None:
                self._end(rec, MotionState.FAILED, f"refused before moving: {why}")
                return h
            self._follow(rec, *follow)
            return h
        g = self.guard
        rec.phase, rec.follow = "guard", follow
        rec.news.append(f"guard: predicting where joint(s) {uncontrolled} go while joint "
                        f"{joint + 1} moves{how} (uncontrolled in this "
                        f"{motion.strategy.value} motion)")
        rec.future = g.submit(GuardRequest("steps", self._guard_arm(g), self.roles, q,
                                           steps=(step,),
                                           margins=g.margins, obstacles=g.obstacles,
                                           friction=g.friction, what=what,
                                           torque_limit=self.torque_limit,
                                           brake_torque=g.brake_torque))
        return h

    def _too_fast(self, step: ExecutionStep, q: Array, what: str) -> str | None:
        """Why a move that leaves no joint uncontrolled needs more torque than the
        controller's chain lets through or the braked joints' brakes hold (its ideal
        prediction, :func:`~uarm_ros.control.guard.check_torque`,
        :func:`~uarm_ros.control.guard.check_brakes`), or None (also without a guard, a
        torque limit and a brake torque)."""
        g = self.guard
        if g is None or (self.torque_limit is None and g.brake_torque is None):
            return None
        arm = self._guard_arm(g)
        p = predict_steps(arm, (step,), q, g.friction)
        lim = g.arm.joint_limits(default=(-math.inf, math.inf))
        if np.any(p.q < lim[:, 0] - 1e-9) or np.any(p.q > lim[:, 1] + 1e-9):
            return None       # a spline swinging past the limits: the trajectory node says so
        try:
            if self.torque_limit is not None:
                check_torque(arm, self.roles, (step,), p, self.torque_limit, g.friction, what)
            if g.brake_torque is not None:
                check_brakes(arm, self.roles, (step,), p, g.brake_torque, g.friction, what)
        except MotionRefused as exc:
            return exc.reason
        return None

    def start_cartesian(self, command: Cartesian) -> int:
        if self.roles.n_a != 1:
            raise RobotError(f"cartesian: one tip coordinate needs one actuator; the arm has "
                             f"{self.roles.n_a}")
        self._motion_start("cartesian", need_state=not command.sinusoid)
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
        q = self._motion_start("plan")
        assert q is not None
        goal = np.array(target, dtype=float)
        h, rec = self._new("plan", f"plan to {_deg(goal)}")
        rec.goal_q = goal
        rec.news.append(f"planning from {_deg(q)} to {_deg(goal)}")
        rec.future = self._planner(q, goal)
        return h

    def start_reset(self, target: Sequence[float]) -> int:
        if self._send_reset is None or self._reset_listeners() == 0:
            raise RobotError(f"reset: it is for the simulated arm only, and no simulated plant "
                             f"listens on {PLANT_RESET}; the real arm cannot be moved by "
                             "software: power it off and bring it back by hand")
        h, rec = self._new("reset", f"reset to {_deg(target)}")
        rec.goal_q = np.array(target, dtype=float)
        self.motion = self.roles.motion(controlled=self.roles.active)
        if self.controller_down:
            rec.news.append(f"no hold first ({self.controller_down})")
            self._reset_to_plant(rec)
            return h
        gid = self._id()
        self._motion_id = gid
        rec.phase = "hold"
        self._goal(rec, ControllerGoal(gid, "hold"))
        return h

    def _reset_to_plant(self, rec: _Record) -> None:
        assert self._send_reset is not None and rec.goal_q is not None
        if rec.goal is not None:
            self._by_goal.pop(rec.goal, None)
            rec.goal = None
        rid = self._id()
        rec.phase, rec.reset_id, rec.wall_at = "plant", rid, self._wall()
        self._send_reset(ResetRequest(rid, tuple(float(v) for v in rec.goal_q)).to_json())

    def _advance_reset(self, rec: _Record) -> None:
        assert rec.goal_q is not None
        waited = self._wall() - rec.wall_at
        if rec.phase == "plant":
            if waited > self.ack_timeout:
                self._end(rec, MotionState.FAILED, f"the plant did not answer reset request "
                          f"{rec.reset_id} within {self.ack_timeout:g} s: is the plant node "
                          "running?")
            return
        q, qd = self._q(), self._qd()
        at = q is not None and bool(np.all(np.abs(np.asarray(q) - rec.goal_q)
                                           <= RESET_COUNTS * _COUNT))
        still = qd is None or bool(np.all(np.abs(np.asarray(qd)) < RESET_REST))
        if at and still:
            self._end(rec, MotionState.SUCCEEDED, f"the simulated arm is at {_deg(rec.goal_q)}, "
                      "at rest, every brake engaged; the controller holds it")
        elif waited > RESET_SETTLE_S:
            seen = "no joint state" if q is None else f"read {_deg(q)}"
            self._end(rec, MotionState.FAILED, f"the plant was reset, but the measured joint "
                      f"state is not at {_deg(rec.goal_q)} and at rest after "
                      f"{RESET_SETTLE_S:g} s ({seen}): is the encoder node running?")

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
        self._supersede()

    def _setting(self, label: str, gid: int) -> int:
        """A setting sent as request ``gid``: a record that ends with the controller's answer
        (or fails at ``ack_timeout``), polled by the command's task."""
        h, rec = self._new("setting", label)
        self._expect(rec, gid)
        return h

    def _mode(self, label: str, **kw: Any) -> int:
        mid = self._id()
        h = self._setting(label, mid)
        self._send_mode(Mode(mid, **kw).to_json())
        return h

    def _brakes(self, lock: Sequence[int] = (), unlock: Sequence[int] = ()) -> int:
        self._require_controller("lock" if lock else "unlock")
        try:
            motion = brake_motion(self.roles, self.motion, lock, unlock)
        except JointRolesError as exc:
            raise RobotError(str(exc)) from None
        mid = self._id()
        self._motion_id = mid
        self.motion = motion
        h = self._setting("lock" if lock else "unlock", mid)
        self._send_mode(Mode(mid, strategy=motion.strategy.value, controlled=motion.controlled,
                             locked=motion.locked).to_json())
        return h

    def lock(self, joints: Sequence[int]) -> int:
        return self._brakes(lock=joints)

    def unlock(self, joints: Sequence[int]) -> int:
        return self._brakes(unlock=joints)

    def _library(self) -> Library:
        """The control objects this process knows (its entry points read once, on first use):
        names and parameters are checked here, before the request goes, so that a name the
        library does not know fails the command instead of only the controller's answer."""
        if self._lib is None:
            self._lib = Library()
        return self._lib

    def set_controller(self, kind: str, params: tuple[tuple[str, ParamValue], ...] = (),
                       elements: tuple[ObjectItem, ...] | None = None) -> int:
        self._require_controller("controller")
        try:
            self._library().check_chain(ObjectItem(kind, params), elements or (), self.roles.n_a)
        except (LibraryError, ValueError) as exc:
            raise RobotError(f"controller: {exc}") from None
        return self._mode("controller", controller=kind, params=params or None,
                          elements=elements)

    def set_trajectory(self, kind: str) -> int:
        try:
            self._library().trajectory_item(kind)
        except LibraryError as exc:
            raise RobotError(f"trajectory: {exc}") from None
        return self._mode("trajectory", trajectory=kind)

    def set_gains(self, strategy: str, gains: dict[str, GainValue]) -> int:
        """One entry of the controller's gains table: the values given over its current
        entry. Before the controller's latched table has come (just after start-up) the
        request waits for it up to ``ack_timeout`` s, as a guarded ptp does."""
        self._require_controller("gains")
        if self.gains is None:
            h, rec = self._new("setting", "gains")
            rec.phase, rec.wall_at = "gains", self._wall()
            rec.gains_request = (strategy, dict(gains))
            return h
        entry, kind = self._gains_entry(strategy, gains)
        h, rec = self._new("setting", "gains")
        self._send_gains(rec, kind, strategy, entry)
        return h

    def _gains_entry(self, strategy: str, gains: dict[str, GainValue]
                     ) -> tuple[dict[str, Any], str]:
        """(the complete entry, vsc or pid); RobotError saying what is wrong."""
        assert self.gains is not None
        kind = "pid" if set(gains) <= {"kp", "kd", "ki"} else "vsc"
        try:
            return self.gains.merged(kind, strategy, gains), kind
        except (GainsError, ValueError) as exc:
            raise RobotError(str(exc)) from None

    def _send_gains(self, rec: _Record, kind: str, strategy: str, entry: dict[str, Any]) -> None:
        assert self.gains is not None
        self.gains.set(kind, strategy, entry)
        values = {k: list(v) if isinstance(v, tuple) else v for k, v in entry.items()}
        rec.phase = ""
        self._goal(rec, ControllerGoal(self._id(), "gains", controller=kind, strategy=strategy,
                                       values=values))   # resent until answered (idempotent)

    def _gains_came(self, rec: _Record) -> None:
        """A gains request that waited for the controller's table: checked and sent now."""
        assert rec.gains_request is not None
        strategy, gains = rec.gains_request
        try:
            entry, kind = self._gains_entry(strategy, gains)
        except RobotError as exc:
            self._end(rec, MotionState.FAILED, str(exc))
            return
        self._send_gains(rec, kind, strategy, entry)

    # ------------------------------------------------------------ plans
    def _advance_plan(self, rec: _Record) -> None:
        if rec.future is not None:
            if not rec.future.done():
                news, now = rec.future.progress(), self._wall()
                if news and now - rec.shown_at >= PROGRESS_EVERY_S:
                    rec.shown_at = now
                    rec.news.append(f"planning: {news}")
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
            if self.guard is not None and any(s.strategy.value != "A" for s in steps):
                g = self.guard
                rec.phase = "guard"
                rec.future = g.submit(GuardRequest(
                    "steps", self._guard_arm(g), self.roles, self._measured("plan"), steps=steps,
                    margins=GuardMargins(clearance=0.0), obstacles=g.obstacles,
                    friction=g.friction, what="the plan", torque_limit=self.torque_limit,
                    brake_torque=g.brake_torque))
                return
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

    def _advance_guard(self, rec: _Record) -> None:
        """The guard's answer (polled; module docstring): start what it accepted, or fail
        before anything moved with its reason."""
        fut = rec.future
        assert fut is not None
        if not fut.done():
            return
        rec.future, rec.phase = None, ""
        try:
            out = fut.result()
        except Exception as exc:  # the worker's limit, or an error inside the guard
            self._end(rec, MotionState.FAILED, f"refused before moving: the guard could not "
                      f"run: {type(exc).__name__}: {exc}")
            return
        if isinstance(out, MotionRefused):
            hint = ""
            if out.via is not None and "seq(ptp(" not in out.reason and rec.goal_q is not None:
                hint = (f"; what would work: seq(ptp({_args(out.via)}), "
                        f"ptp({_args(rec.goal_q)}))")
            self._end(rec, MotionState.FAILED, f"refused before moving: {out.reason}{hint}")
            return
        if rec.kind == "move":
            assert rec.follow is not None
            rec.news.append(f"guard: {out.describe()}")
            self._follow(rec, *rec.follow)
            return
        if rec.kind == "plan":
            rec.news.append(f"guard: the plan's steps: {out.describe()}")
            self._start_step(rec, 0)
            return
        assert isinstance(out, GuardedPtp) and rec.goal_q is not None
        if out.kind == "sequence":
            assert out.sequence is not None
            rec.news.append(f"guard: {out.message}, chosen among the sequences whose predicted "
                            f"motion stays inside the allowed space; predicted "
                            f"{out.chosen.describe()}")
            self._send_ptp(rec, rec.goal_q.tolist(), [j for grp in out.sequence.groups for j in grp])
            return
        assert out.plan is not None
        rec.news.append(f"guard: {out.message}; executing the plan's steps")
        rec.kind, rec.plan, rec.steps = "plan", out.plan, out.steps
        rec.total_steps += len(out.steps)
        self._start_step(rec, 0)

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
        slipped = [r for r in rec.results if r.slipped]
        slips = "" if not slipped else (
            f"; the brake of joint(s) {sorted({j for r in slipped for j in r.slipped})} "
            f"slipped in {len(slipped)} of {len(rec.results)} step(s)")
        if worst <= math.degrees(self.plan_tol):
            self._end(rec, MotionState.SUCCEEDED, f"plan executed: {rec.total_steps} step(s), "
                      f"{rec.replans} re-plan(s); final errors {{{errors}}} deg{slips}")
            return
        if rec.replans >= self.plan_replans or self._planner is None:
            self._end(rec, MotionState.FAILED, f"the arm ended {worst:.3f} deg from the goal "
                      f"(errors {{{errors}}} deg, tolerance {math.degrees(self.plan_tol):g} "
                      f"deg) after {rec.replans} re-plan(s){slips}")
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
                     float(step.duration), "quintic", step=True)
