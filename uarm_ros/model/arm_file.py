"""Arm descriptions in YAML (config/arms/*.yaml).

Schema::

    name: uarm3                 # optional
    description: "..."          # optional, free text (source table)
    links:                      # base to tip, one mapping per link
      - {mass: 0.994, inertia: 0.0270, length: 0.262, com: 0.108}   # kg, kg m^2, m, m
        # optional per link: com_lateral (m), the centre of mass's offset to the left of
        # the link's axis (0 for the text's links; a link merged by a lock at an angle)
    gravity: 0.0                # optional, m/s^2 along -y, default 0
    limits_deg: [[-120, 120], ...]   # optional, per joint; null for a free joint
    friction:                   # optional, per joint (or one number for all)
      viscous: [0.0, 0.0, 0.0]  # N m s / rad
      coulomb: [0.0, 0.0, 0.0]  # N m

Every error names the file, the field and what is allowed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uarm_ros.model.arm import Arm, Friction, Link
from uarm_ros.model.errors import ArmConfigError
from uarm_ros.yaml_files import read_yaml

_TOP_KEYS = {"name", "description", "links", "gravity", "limits_deg", "friction"}
_LINK_KEYS = ("mass", "inertia", "length", "com")
_OPTIONAL_LINK_KEYS = ("com_lateral",)


def arm_from_yaml(path: str | Path) -> Arm:
    """Load an :class:`Arm` from a YAML file in the schema above."""
    p = Path(path)
    data = read_yaml(p, ArmConfigError, "arm file")
    return arm_from_dict(data, source=str(p), default_name=p.stem)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ArmConfigError(f"{where}: {value!r} is not a number")
    return float(value)


def _per_joint(value: Any, n: int, where: str) -> tuple[float, ...]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (float(value),) * n
    if not isinstance(value, list) or len(value) != n:
        raise ArmConfigError(f"{where}: expected one number or a list of {n} numbers (one per joint)")
    return tuple(_number(v, f"{where}[{j}]") for j, v in enumerate(value))


def arm_from_dict(data: Any, source: str = "<dict>", default_name: str = "arm") -> Arm:
    """Build an :class:`Arm` from the parsed YAML mapping; ``source`` names it in errors."""
    if not isinstance(data, dict):
        raise ArmConfigError(f"{source}: the file must hold a mapping with a 'links' list")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ArmConfigError(
            f"{source}: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}"
        )
    raw_links = data.get("links")
    if not isinstance(raw_links, list) or len(raw_links) < 2:
        raise ArmConfigError(f"{source}: links: expected a list of at least 2 links, base to tip")
    links = []
    for i, raw in enumerate(raw_links):
        where = f"{source}: links[{i}]"
        if not isinstance(raw, dict):
            raise ArmConfigError(f"{where}: expected a mapping with keys {list(_LINK_KEYS)}")
        extra = sorted(set(raw) - set(_LINK_KEYS) - set(_OPTIONAL_LINK_KEYS))
        missing = [k for k in _LINK_KEYS if k not in raw]
        if extra:
            raise ArmConfigError(f"{where}: unknown key(s) {extra}; allowed: "
                                 f"{list(_LINK_KEYS + _OPTIONAL_LINK_KEYS)}")
        if missing:
            raise ArmConfigError(f"{where}: missing {missing}; each link needs {list(_LINK_KEYS)}")
        values = {k: _number(raw[k], f"{where}.{k}") for k in _LINK_KEYS + _OPTIONAL_LINK_KEYS
                  if k in raw}
        try:
            links.append(Link(**values))
        except ArmConfigError as exc:
            raise ArmConfigError(f"{where}.{exc}") from None
    n = len(links)
    gravity = _number(data.get("gravity", 0.0), f"{source}: gravity")

    limits = None
    if data.get("limits_deg") is not None:
        raw_limits = data["limits_deg"]
        if not isinstance(raw_limits, list) or len(raw_limits) != n:
            raise ArmConfigError(
                f"{source}: limits_deg: expected a list of {n} [lower, upper] pairs (one per joint)"
            )
        parsed: list[tuple[float, float] | None] = []
        for j, lim in enumerate(raw_limits):
            where = f"{source}: limits_deg[{j}]"
            if lim is None:
                parsed.append(None)
                continue
            if not isinstance(lim, list) or len(lim) != 2:
                raise ArmConfigError(f"{where}: expected [lower, upper] in degrees or null")
            lo, hi = (_number(v, where) for v in lim)
            if not lo < hi:
                raise ArmConfigError(f"{where}: lower {lo} must be < upper {hi}")
            parsed.append((float(np.deg2rad(lo)), float(np.deg2rad(hi))))
        limits = tuple(parsed)

    friction = None
    if data.get("friction") is not None:
        raw_f = data["friction"]
        if not isinstance(raw_f, dict) or set(raw_f) - {"viscous", "coulomb"}:
            raise ArmConfigError(
                f"{source}: friction: expected a mapping with keys 'viscous' and/or 'coulomb'"
            )
        try:
            friction = Friction(
                viscous=_per_joint(raw_f.get("viscous", 0.0), n, f"{source}: friction.viscous"),
                coulomb=_per_joint(raw_f.get("coulomb", 0.0), n, f"{source}: friction.coulomb"),
            )
        except ArmConfigError as exc:
            if str(exc).startswith(source):
                raise
            raise ArmConfigError(f"{source}: {exc}") from None

    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise ArmConfigError(f"{source}: name: {name!r} is not a string")
    return Arm(links=tuple(links), gravity=gravity, limits=limits, friction=friction, name=name)
