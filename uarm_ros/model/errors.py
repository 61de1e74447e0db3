"""Errors of the model package."""


class ArmConfigError(ValueError):
    """An arm description is invalid: the message names the field and what is allowed."""


class JointRolesError(ValueError):
    """A joint-role specification (active/passive/locked/controlled sets) is invalid."""


class UnreachableError(ValueError):
    """No configuration within the joint limits puts the tip at ``point`` (m); ``radii`` are
    the (r_min, r_max) distances from the base the tip reaches (m)."""

    def __init__(self, message: str, point: object, radii: tuple[float, float]) -> None:
        super().__init__(message)
        self.point = point
        self.radii = radii
