"""Errors of the model package."""


class ArmConfigError(ValueError):
    """An arm description is invalid: the message names the field and what is allowed."""


class JointRolesError(ValueError):
    """A joint-role specification (active/passive/locked/controlled sets) is invalid."""
