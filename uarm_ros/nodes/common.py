"""What several nodes read from their parameters: the arm, the joint roles, the obstacles,
per-joint lists. Pure Python."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uarm_ros.model import Arm, ArmConfigError, JointRoles, JointRolesError
from uarm_ros.nodes.param_file import ConfigError, resolve_path
from uarm_ros.nodes.params import ParamSpec
from uarm_ros.planning import ObstacleConfigError, Obstacles, load_obstacles
from uarm_ros.plant import PlantConfig, PlantConfigError
from uarm_ros.sequencing.definitions import DefinitionError, Definitions

ARM_FILE = "config/arms/uarm3.yaml"
ROLES = "3APP"


def arm_spec() -> ParamSpec:
    return ParamSpec("arm", ARM_FILE, "arm file (links, joint limits; config/arms/*.yaml)",
                     read_only=True)


def roles_spec() -> ParamSpec:
    return ParamSpec("roles", ROLES, "joint roles as an Appendix B configuration: one letter "
                     "per joint, A = motor, P = brake (the UARM: 3APP)", read_only=True,
                     check=_roles_syntax)


def _roles_syntax(value: str) -> str | None:
    """like 3APP"""
    try:
        JointRoles.parse(value)
    except JointRolesError as exc:
        return str(exc)
    return None


def plant_spec() -> ParamSpec:
    """The plant the graph runs (the ``/**`` section: the plant node simulates it, the
    sequencer's guard assumes its friction and limits); on the real arm a plant file with
    its measured friction."""
    return ParamSpec("preset", "uarm", "simulated hardware: a preset (uarm, ideal) or a plant "
                     "file (config/plant/*.yaml); the sequencer's guard assumes its friction "
                     "and limits (on the real arm: a plant file with the measured friction)",
                     read_only=True)


def load_plant_config(value: str) -> PlantConfig:
    """The plant preset ("uarm", "ideal") or plant file of ``preset``; ConfigError naming it."""
    try:
        return (PlantConfig.preset(value) if value in ("uarm", "ideal")
                else PlantConfig.from_yaml(resolve_path(value)))
    except (PlantConfigError, ConfigError) as exc:
        raise ConfigError(f"preset: {exc}") from None


def load_arm(path: str) -> Arm:
    """The arm of an ``arm`` parameter; ConfigError naming the file and what is wrong."""
    try:
        return Arm.from_yaml(str(resolve_path(path)))
    except ArmConfigError as exc:
        raise ConfigError(f"arm: {exc}") from None


def load_roles(spec: str, arm: Arm) -> JointRoles:
    try:
        return JointRoles.parse(spec, n=arm.n)
    except JointRolesError as exc:
        raise ConfigError(f"roles: {spec!r} for the {arm.n}-joint arm {arm.name!r}: {exc}") from None


def load_obstacles_file(path: str) -> Obstacles:
    """The obstacles of an ``obstacles`` parameter ('' = none); ConfigError naming the file
    and what is wrong."""
    if not path:
        return Obstacles()
    try:
        return load_obstacles(resolve_path(path))
    except (ObstacleConfigError, ConfigError) as exc:
        raise ConfigError(f"obstacles: {exc}") from None


def obstacles_problem(path: str) -> str | None:
    """Why an ``obstacles`` value cannot be loaded (a set request's refusal), or None."""
    try:
        load_obstacles_file(path)
    except ConfigError as exc:
        return str(exc)
    return None


def load_definitions_files(paths: Sequence[str]) -> Definitions:
    """The command definitions of a ``definitions`` parameter ('' entries: none), checked
    together; ConfigError naming the file, line and column of the first problem."""
    try:
        return Definitions.load([resolve_path(p) for p in paths if p])
    except DefinitionError as exc:
        raise ConfigError(f"definitions: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"definitions: {exc}") from None


def definitions_problem(paths: Sequence[str]) -> str | None:
    """Why a ``definitions`` value cannot be loaded (a set request's refusal), or None."""
    try:
        load_definitions_files(paths)
    except ConfigError as exc:
        return str(exc)
    return None


def per_joint(values: Sequence[float], n: int, name: str, what: str = "joint") -> NDArray[np.float64]:
    """One value for every ``what`` or one per ``what`` -> an (n,) array; ConfigError else."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.full(n, float(v[0]))
    if v.shape != (n,):
        raise ConfigError(f"{name}: {len(values)} values; give one for every {what} or one per "
                          f"{what} ({n})")
    return v


def any_at(values: NDArray[np.generic], joints: Sequence[int]) -> bool:
    """Any nonzero ``values[j]`` for the 0-based ``joints``: the per-cycle check of a
    command (plain Python: numpy's ``any`` costs a few us on a 3-element array)."""
    v = values.tolist()
    return any(v[j] for j in joints)
