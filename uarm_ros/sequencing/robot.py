"""The robot as the executor sees it: a Protocol the sequencer node implements on top of ROS.

Contract (the executor calls these from its tick, one thread, never concurrently):

- ``start_*`` begin a motion and return at once with a handle (any hashable value); they
  raise :class:`~uarm_ros.sequencing.errors.RobotError` to refuse (the task fails with the
  message). The executor then polls :meth:`Robot.motion_status` once per tick until the
  motion is no longer RUNNING. :meth:`Robot.cancel` stops a running motion (the abort path,
  or a parallel sibling failed): stop following its reference and hold where it is.
- ``lock``, ``unlock`` and the ``set_*`` settings are instantaneous from the executor's
  view: they return when done or raise RobotError.
- :meth:`Robot.hold` is ``abort()``: engage every brake and hold the active joints still
  (zero torque where nothing can be held); it must not raise unless it could not.
- Angles rad, lengths m, durations s, joints 0-based.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol, runtime_checkable

from uarm_msgs_py.mode import ObjectItem, ParamValue
from uarm_ros.sequencing.commands import Cartesian, GainValue


class MotionState(StrEnum):
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"


@dataclass(frozen=True)
class MotionStatus:
    """Where a motion stands; ``message`` is progress while RUNNING (a new message is
    reported as a ``running`` status event), the result or the reason at the end."""

    state: MotionState
    message: str = ""


MotionHandle = Hashable


@runtime_checkable
class Robot(Protocol):
    def start_ptp(self, target: Sequence[float], sequence: Sequence[int] | None) -> MotionHandle:
        """The sequential PTP to ``target`` (n angles); ``sequence`` = 0-based joints in control
        order (passive first, grouped n_a at a time, then the active ones), None = optimal."""
        ...

    def start_ptp_xy(self, point: tuple[float, float], sequence: Sequence[int] | None
                     ) -> MotionHandle:
        """The PTP to the configuration that puts the tip at ``point`` (m), by inverse
        kinematics from the measured configuration; RobotError for an unreachable point."""
        ...

    def start_move(self, joint: int, target: float, duration: float, profile: str | None,
                   via: Sequence[float] = (), via_times: Sequence[float] = ()) -> MotionHandle:
        """One joint to ``target`` along a ``duration`` reference of ``profile`` (None: the
        trajectory object selected now); a passive joint is driven by the active ones.
        ``via``: the joint's angles at ``via_times`` (s after the start, increasing inside
        (0, duration)) on the way, for the ``cubic`` or ``linear`` profile."""
        ...

    def start_cartesian(self, command: Cartesian) -> MotionHandle:
        """Cartesian control of the tip coordinate ``command.axis`` (section 4.7)."""
        ...

    def start_plan(self, target: Sequence[float]) -> MotionHandle:
        """Plan among obstacles to ``target`` and execute the plan (chapter 5)."""
        ...

    def start_reset(self, target: Sequence[float]) -> MotionHandle:
        """Simulation only: the simulated arm put at ``target``, at rest, every brake engaged;
        RobotError (the reason) where the arm is real hardware."""
        ...

    def motion_status(self, handle: MotionHandle) -> MotionStatus: ...

    def cancel(self, handle: MotionHandle) -> None: ...

    # Settings: None when done at once, or a handle polled with motion_status until the
    # setting took effect (succeeded) or was refused (failed, with the reason).
    def lock(self, joints: Sequence[int]) -> MotionHandle | None: ...

    def unlock(self, joints: Sequence[int]) -> MotionHandle | None: ...

    def set_controller(self, kind: str, params: tuple[tuple[str, ParamValue], ...] = (),
                       elements: tuple[ObjectItem, ...] | None = None) -> MotionHandle | None:
        """The law ``kind`` (vsc, pid or a plug-in) with its ``params``, and the chain
        ``elements`` after it (None: unchanged)."""
        ...

    def set_gains(self, strategy: str, gains: dict[str, GainValue]) -> MotionHandle | None:
        """Gains of one strategy key (A, P, AP, P1, ...): ``{"gamma": 10.0, "eps": (0.2,)}``."""
        ...

    def set_trajectory(self, kind: str) -> MotionHandle | None:
        """``"setpoint"``, ``"linear"``, ``"cubic"`` or ``"quintic"``."""
        ...

    def hold(self) -> None: ...
