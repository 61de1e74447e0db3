"""Errors of the planning package (chapter 5). Every message says what was wrong and what is allowed."""


class PlanningError(ValueError):
    """Base class of the planning errors."""


class PlanningAssumptionError(PlanningError):
    """The arm violates an assumption of section 5.2 (gravity acting on it)."""


class SingularGainError(PlanningError):
    """M_ur of (5.4) is singular at a configuration on the way: G_rc is not defined there."""


class ObstacleConfigError(PlanningError):
    """An obstacle file is invalid: the message names the file and the field."""


class NoPathError(PlanningError):
    """No collision-free sequence of A, P and AP motions reaches the goal; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason
