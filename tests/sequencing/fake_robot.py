"""A fake Robot for tick-by-tick tests: records every call; motions end when the test says."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from uarm_ros.sequencing import Cartesian, MotionState, MotionStatus, RobotError


class FakeRobot:
    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.motions: dict[int, MotionStatus] = {}
        self.kinds: dict[int, tuple[Any, ...]] = {}
        self.refuse: dict[str, str] = {}     # method name -> RobotError message
        self.cancelled: list[int] = []
        self.held = 0
        self._next = 100

    # helpers for tests ------------------------------------------------------
    def _start(self, call: tuple[Any, ...]) -> int:
        self.calls.append(call)
        if call[0] in self.refuse:
            raise RobotError(self.refuse[call[0]])
        handle = self._next
        self._next += 1
        self.motions[handle] = MotionStatus(MotionState.RUNNING)
        self.kinds[handle] = call
        return handle

    def running(self) -> list[int]:
        return [h for h, st in self.motions.items() if st.state is MotionState.RUNNING]

    def handle_of(self, name: str, *args: Any) -> int:
        for h, call in self.kinds.items():
            if call[0] == name and call[1:1 + len(args)] == args:
                return h
        raise KeyError((name, args))

    def finish(self, handle: int, message: str = "done") -> None:
        self.motions[handle] = MotionStatus(MotionState.SUCCEEDED, message)

    def fail(self, handle: int, message: str) -> None:
        self.motions[handle] = MotionStatus(MotionState.FAILED, message)

    def progress(self, handle: int, message: str) -> None:
        self.motions[handle] = MotionStatus(MotionState.RUNNING, message)

    # the Robot Protocol ------------------------------------------------------
    def start_ptp(self, target: Sequence[float], sequence: Sequence[int] | None) -> int:
        return self._start(("start_ptp", tuple(target), None if sequence is None
                            else tuple(sequence)))

    def start_ptp_xy(self, point: tuple[float, float], sequence: Sequence[int] | None) -> int:
        return self._start(("start_ptp_xy", tuple(point), None if sequence is None
                            else tuple(sequence)))

    def start_move(self, joint: int, target: float, duration: float, profile: str | None,
                   via: Sequence[float] = (), via_times: Sequence[float] = ()) -> int:
        if via:
            return self._start(("start_move", joint, target, duration, profile, tuple(via),
                                tuple(via_times)))
        return self._start(("start_move", joint, target, duration, profile))

    def start_cartesian(self, command: Cartesian) -> int:
        return self._start(("start_cartesian", command.axis, command))

    def start_reset(self, target: Sequence[float]) -> int:
        return self._start(("start_reset", tuple(target)))

    def start_plan(self, target: Sequence[float]) -> int:
        return self._start(("start_plan", tuple(target)))

    def motion_status(self, handle: int) -> MotionStatus:
        return self.motions[handle]

    def cancel(self, handle: int) -> None:
        self.calls.append(("cancel", handle))
        self.cancelled.append(handle)
        self.motions[handle] = MotionStatus(MotionState.FAILED, "cancelled")

    def _instant(self, name: str, *args: Any) -> None:
        self.calls.append((name, *args))
        if name in self.refuse:
            raise RobotError(self.refuse[name])

    def lock(self, joints: Sequence[int]) -> None:
        self._instant("lock", tuple(joints))

    def unlock(self, joints: Sequence[int]) -> None:
        self._instant("unlock", tuple(joints))

    def set_controller(self, kind: str, params: tuple = (), elements: tuple | None = None) -> None:
        self._instant("set_controller", kind)

    def set_gains(self, strategy: str, gains: dict[str, Any]) -> None:
        self._instant("set_gains", strategy, dict(gains))

    def set_trajectory(self, kind: str) -> None:
        self._instant("set_trajectory", kind)

    def hold(self) -> None:
        self.calls.append(("hold",))
        self.held += 1
        if "hold" in self.refuse:
            raise RobotError(self.refuse["hold"])
