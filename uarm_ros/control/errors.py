"""Errors of the control package: each message says what was wrong and what is allowed."""

from __future__ import annotations


class ControlError(RuntimeError):
    """A control computation cannot be carried out at the current state."""


class NotInvertibleError(ControlError):
    """A matrix the strategy must invert (M_ua, M_ur or M_bar of Table 4.1) is
    (numerically) singular at the current configuration."""

    def __init__(self, message: str, *, strategy: str, matrix: str, condition: float,
                 max_condition: float, joints: list[int], q_deg: list[float]) -> None:
        super().__init__(message)
        self.strategy = strategy
        self.matrix = matrix
        self.condition = condition
        self.max_condition = max_condition
        self.joints = joints
        self.q_deg = q_deg


class TorqueLimitError(ControlError):
    """A torque limiter in ``mode="raise"`` met a torque above its limit."""


class GainsError(ValueError):
    """A gains file (config/gains/*.yaml) or gains mapping is invalid."""


class TrajectoryError(ValueError):
    """A trajectory's definition is invalid (times, shapes, values)."""


class SequenceError(ValueError):
    """A control sequence (section 4.6) is invalid for the arm's joint roles."""
