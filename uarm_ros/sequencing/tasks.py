"""The task tree: behaviours with py_trees' lifecycle, composed as sequences and parallels.

Lifecycle of a :class:`Behaviour`, once per tick of its parent::

    tick():  if status is not RUNNING: initialise()        (and report "running")
             status = update()
             if status is not RUNNING: stop(status)
    stop(new_status, reason): message = reason (if any); terminate(new_status); status = new_status
             (reports "succeeded" for SUCCESS, "failed" for FAILURE and "aborted" for INVALID
             when it was running: INVALID means preempted, as in py_trees)

Subclasses override ``initialise``, ``update`` and ``terminate``; a
:class:`~uarm_ros.sequencing.errors.RobotError` raised by ``initialise`` or ``update`` fails
the behaviour with its message. Composites:

- :class:`SequenceTask` ticks its current child; when it succeeds it starts the next one in
  the same tick; the sequence fails as soon as a child fails, and succeeds after the last.
- :class:`ParallelTask` ticks every child that has not succeeded yet; when one fails it stops
  the others (INVALID: they report "aborted") and fails; it succeeds when all have succeeded.

The tree knows the robot only through the :class:`~uarm_ros.sequencing.robot.Robot` Protocol
and time only through the clock callable it is given (the executor's tick time, s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from enum import StrEnum

from uarm_msgs_py.status import State
from uarm_ros.sequencing.commands import (
    Cartesian,
    Command,
    Lock,
    Move,
    Par,
    Plan,
    Ptp,
    PtpXy,
    Reset,
    Seq,
    SetController,
    SetGains,
    SetTrajectory,
    Unlock,
    Wait,
)
from uarm_ros.sequencing.errors import RobotError
from uarm_ros.sequencing.robot import MotionHandle, MotionState, Robot


class Status(StrEnum):
    """py_trees' behaviour statuses."""

    INVALID = "INVALID"
    RUNNING = "RUNNING"
    SUCCESS = "SUCCESS"
    FAILURE = "FAILURE"


Report = Callable[["Behaviour", State, str], None]
"""Called with (behaviour, state, message) on every lifecycle event and progress message."""


class Behaviour:
    """A node of the task tree for one command (see the module docstring for the lifecycle)."""

    def __init__(self, command: Command, report: Report | None = None) -> None:
        self.command = command
        self.status = Status.INVALID
        self.message = ""
        self._report = report

    @property
    def label(self) -> str:
        return self.command.label

    # hooks ---------------------------------------------------------------
    def initialise(self) -> None:
        """Called on the first tick after the behaviour was not RUNNING."""

    def update(self) -> Status:
        """Do one tick's work; return RUNNING, SUCCESS or FAILURE (set ``message`` to say why)."""
        raise NotImplementedError

    def terminate(self, new_status: Status) -> None:
        """Called once when the behaviour leaves RUNNING (SUCCESS, FAILURE or INVALID)."""

    # lifecycle -------------------------------------------------------------
    def emit(self, state: State, message: str) -> None:
        if self._report is not None:
            self._report(self, state, message)

    def tick(self) -> Status:
        try:
            if self.status is not Status.RUNNING:
                self.message = ""
                self.status = Status.RUNNING
                self.emit(State.RUNNING, "")
                self.initialise()
            status = self.update()
        except RobotError as exc:
            self.message = str(exc)
            status = Status.FAILURE
        if status is Status.RUNNING:
            return status
        self.stop(status)
        return self.status

    def stop(self, new_status: Status, reason: str = "") -> None:
        was_running = self.status is Status.RUNNING
        if reason:
            self.message = reason
        self.terminate(new_status)
        self.status = new_status
        if new_status is Status.SUCCESS:
            self.emit(State.SUCCEEDED, self.message)
        elif new_status is Status.FAILURE:
            self.emit(State.FAILED, self.message)
        elif was_running:
            self.emit(State.ABORTED, self.message)


class MotionTask(Behaviour):
    """A motion: ``start()`` in initialise, polled every tick, cancelled when preempted."""

    def __init__(self, command: Command, robot: Robot, start: Callable[[], MotionHandle],
                 report: Report | None = None) -> None:
        super().__init__(command, report)
        self._robot, self._start = robot, start
        self._handle: MotionHandle | None = None
        self._progress = ""

    def initialise(self) -> None:
        self._handle, self._progress = None, ""
        self._handle = self._start()

    def update(self) -> Status:
        assert self._handle is not None
        st = self._robot.motion_status(self._handle)
        if st.state is MotionState.RUNNING:
            if st.message and st.message != self._progress:
                self._progress = st.message
                self.emit(State.RUNNING, st.message)
            return Status.RUNNING
        if st.state is MotionState.SUCCEEDED:
            self.message = st.message
            return Status.SUCCESS
        self.message = st.message or "the motion failed"
        return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        handle, self._handle = self._handle, None
        if new_status is Status.INVALID and handle is not None:
            self._robot.cancel(handle)


class ActionTask(Behaviour):
    """A robot call that changes a setting (brakes, control objects, gains): it succeeds on
    the tick it runs when the call returns None (done at once), or polls the handle it
    returns until the robot says the setting took effect or was refused (the graph's
    controller answers its request: a control object that raises in its first update is
    refused there, and the command fails with that reason)."""

    def __init__(self, command: Command, robot: Robot,
                 action: Callable[[], MotionHandle | None], done: str,
                 report: Report | None = None) -> None:
        super().__init__(command, report)
        self._robot, self._action, self._done = robot, action, done
        self._handle: MotionHandle | None = None
        self._started = False

    def initialise(self) -> None:
        self._handle, self._started = None, False

    def update(self) -> Status:
        if not self._started:
            self._started = True
            self._handle = self._action()
        if self._handle is None:
            self.message = self._done
            return Status.SUCCESS
        st = self._robot.motion_status(self._handle)
        if st.state is MotionState.RUNNING:
            return Status.RUNNING
        if st.state is MotionState.SUCCEEDED:
            self.message = self._done
            return Status.SUCCESS
        self.message = st.message or "the setting was refused"
        return Status.FAILURE


class WaitTask(Behaviour):
    """Succeeds on the first tick at least ``duration`` s after its first tick."""

    def __init__(self, command: Wait, clock: Callable[[], float],
                 report: Report | None = None) -> None:
        super().__init__(command, report)
        self._clock, self._duration, self._t0 = clock, command.duration, 0.0

    def initialise(self) -> None:
        self._t0 = self._clock()

    def update(self) -> Status:
        elapsed = self._clock() - self._t0
        if elapsed >= self._duration - 1e-9:
            self.message = f"waited {elapsed:.3f} s"
            return Status.SUCCESS
        return Status.RUNNING


class SequenceTask(Behaviour):
    """Children in order (py_trees Sequence with memory)."""

    def __init__(self, command: Command, children: Sequence[Behaviour],
                 report: Report | None = None) -> None:
        super().__init__(command, report)
        self.children = list(children)
        self._index = 0

    def initialise(self) -> None:
        self._index = 0

    def update(self) -> Status:
        while self._index < len(self.children):
            child = self.children[self._index]
            status = child.tick()
            if status is Status.RUNNING:
                return status
            if status is Status.FAILURE:
                self.message = f"{child.label} failed: {child.message}"
                return status
            self._index += 1
        self.message = f"{len(self.children)} task(s) done"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status is Status.INVALID:
            for child in self.children:
                if child.status is Status.RUNNING:
                    child.stop(Status.INVALID, self.message or "stopped")


class ParallelTask(Behaviour):
    """Children together; fails when one fails (stopping the others), succeeds when all did."""

    def __init__(self, command: Command, children: Sequence[Behaviour],
                 report: Report | None = None) -> None:
        super().__init__(command, report)
        self.children = list(children)

    def update(self) -> Status:
        for k, child in enumerate(self.children):
            if child.status is Status.SUCCESS:
                continue
            if child.tick() is Status.FAILURE:
                reason = f"stopped: branch {k + 1} ({child.label}) failed"
                for other in self.children:
                    if other.status is Status.RUNNING:
                        other.stop(Status.INVALID, reason)
                self.message = (f"branch {k + 1} ({child.label}) failed: {child.message}; "
                                "stopped the other branches")
                return Status.FAILURE
        if all(c.status is Status.SUCCESS for c in self.children):
            self.message = f"{len(self.children)} branch(es) done"
            return Status.SUCCESS
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status is Status.INVALID:
            for child in self.children:
                if child.status is Status.RUNNING:
                    child.stop(Status.INVALID, self.message or "stopped")


def _joints(joints: Sequence[int]) -> str:
    return str([j + 1 for j in joints])


def build_tree(command: Command, robot: Robot, clock: Callable[[], float],
               report: Report | None = None, root_report: Report | None = None) -> Behaviour:
    """The behaviour tree of a validated command. ``report`` is given to every node below
    the root, ``root_report`` to the root (the executor reports the root's lifecycle itself,
    and only wants its progress messages)."""

    def build(cmd: Command, rep: Report | None) -> Behaviour:
        if isinstance(cmd, Seq):
            return SequenceTask(cmd, [build(c, report) for c in cmd.children], rep)
        if isinstance(cmd, Par):
            return ParallelTask(cmd, [build(c, report) for c in cmd.children], rep)
        if isinstance(cmd, Ptp):
            return MotionTask(cmd, robot, lambda: robot.start_ptp(cmd.target, cmd.sequence), rep)
        if isinstance(cmd, PtpXy):
            return MotionTask(cmd, robot, lambda: robot.start_ptp_xy(cmd.point, cmd.sequence),
                              rep)
        if isinstance(cmd, Move):
            if cmd.via:
                return MotionTask(cmd, robot, lambda: robot.start_move(
                    cmd.joint, cmd.target, cmd.duration, cmd.profile, cmd.via, cmd.via_times),
                    rep)
            return MotionTask(cmd, robot, lambda: robot.start_move(
                cmd.joint, cmd.target, cmd.duration, cmd.profile), rep)
        if isinstance(cmd, Cartesian):
            return MotionTask(cmd, robot, lambda: robot.start_cartesian(cmd), rep)
        if isinstance(cmd, Plan):
            return MotionTask(cmd, robot, lambda: robot.start_plan(cmd.target), rep)
        if isinstance(cmd, Reset):
            return MotionTask(cmd, robot, lambda: robot.start_reset(cmd.target), rep)
        if isinstance(cmd, Lock):
            return ActionTask(cmd, robot, lambda: robot.lock(cmd.joints),
                              f"locked joint(s) {_joints(cmd.joints)}", rep)
        if isinstance(cmd, Unlock):
            return ActionTask(cmd, robot, lambda: robot.unlock(cmd.joints),
                              f"unlocked joint(s) {_joints(cmd.joints)}", rep)
        if isinstance(cmd, SetController):
            return ActionTask(cmd, robot, lambda: robot.set_controller(cmd.kind, cmd.params,
                                                                cmd.elements),
                              f"controller {cmd.describe()}", rep)
        if isinstance(cmd, SetGains):
            return ActionTask(cmd, robot, lambda: robot.set_gains(cmd.strategy, cmd.values),
                              f"gains of {cmd.strategy} set", rep)
        if isinstance(cmd, SetTrajectory):
            return ActionTask(cmd, robot, lambda: robot.set_trajectory(cmd.kind),
                              f"trajectory {cmd.kind}", rep)
        if isinstance(cmd, Wait):
            return WaitTask(cmd, clock, rep)
        raise TypeError(f"{type(cmd).__name__} has no task: {cmd.text}")

    return build(command, root_report)
