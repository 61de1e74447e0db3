"""``config/uarm.yaml``: the graph's parameters in the ROS 2 parameter file format, and the
loader that turns it into per-node overrides (no launch system exists here).

Format (what ``--ros-args --params-file`` reads)::

    /**:                      # every node that declares these
      ros__parameters:
        arm: config/arms/uarm3.yaml
    plant:                    # the node named plant (also "/plant")
      ros__parameters:
        rate_hz: 1000.0

A node takes the ``/**`` values of the parameters it declares, then its own section; a
key in its own section it does not declare is an error naming the file, the section and
the declared parameters; values are validated by the node's specs (the same check as a
set request). Pure Python apart from importing the node classes named by the registry.
Relative file parameters (``arm``, a plant file) are resolved by :func:`resolve_path`:
the working directory first, then the project's root (where ``config/`` lives).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uarm_ros.nodes.params import ParamError, ParamSpec
from uarm_ros.yaml_files import read_yaml

ROOT = Path(__file__).resolve().parents[2]
"""The project's root: the directory holding ``config/``."""
DEFAULT_CONFIG = ROOT / "config" / "uarm.yaml"
WILDCARD = "/**"


class ConfigError(ValueError):
    """A parameter file is invalid: the message names the file, the section and the key."""


def resolve_path(value: str | Path) -> Path:
    """``value`` as given if it exists (absolute or from the working directory), else
    relative to the project's root; ConfigError when neither exists."""
    p = Path(value).expanduser()
    if p.exists():
        return p
    if not p.is_absolute() and (ROOT / p).exists():
        return ROOT / p
    where = {str(Path.cwd()), str(ROOT)}
    raise ConfigError(f"{value}: no such file (looked in {' and '.join(sorted(where))})")


def load_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """The sections of a ROS 2 parameter file: ``{"/**": {...}, "plant": {...}, ...}``
    (node names without a leading slash)."""
    p = Path(path)
    data = read_yaml(p, ConfigError, "parameter file")
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected sections 'node_name: {{ros__parameters: ...}}'")
    out: dict[str, dict[str, Any]] = {}
    for key, section in data.items():
        name = str(key)
        if name != WILDCARD:
            name = name.lstrip("/")
            if not name or "/" in name or "*" in name:
                raise ConfigError(f"{p}: section {key!r}; use '/**' or a node name such as 'plant'")
        if not isinstance(section, dict) or set(section) != {"ros__parameters"}:
            raise ConfigError(f"{p}: section {key!r} must hold exactly one key 'ros__parameters'")
        params = section["ros__parameters"]
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(f"{p}: {key}.ros__parameters must be a mapping of parameters")
        for pname, value in params.items():
            if isinstance(value, dict):
                raise ConfigError(f"{p}: {key}.{pname}: nested parameters are not used here; "
                                  "give a value or a list")
        out.setdefault(name, {}).update({str(k): v for k, v in params.items()})
    return out


def declared_names(specs: Sequence[ParamSpec]) -> set[str]:
    """The parameters a node with ``specs`` declares: its own and rclpy's ``use_sim_time``."""
    return {s.name for s in specs} | {"use_sim_time"}


def node_overrides(sections: Mapping[str, Mapping[str, Any]], node: str,
                   specs: Sequence[ParamSpec] | None, source: str = "<config>",
                   strict: bool = True) -> dict[str, Any]:
    """The overrides of ``node``: the ``/**`` values it declares, then its own section,
    validated by ``specs`` (None: not validated, for a node whose class is not known).
    ``strict=False`` (a class standing in for the registry's, from ``node_classes``): keys
    of its section it does not declare are left out instead of refused."""
    own = dict(sections.get(node, {}))
    wild = dict(sections.get(WILDCARD, {}))
    if specs is None:
        return {**wild, **own}
    by_name = {s.name: s for s in specs}
    declared = declared_names(specs)
    unknown = sorted(set(own) - declared)
    if not strict:
        own = {k: v for k, v in own.items() if k in declared}
        unknown = []
    if unknown:
        raise ConfigError(f"{source}: {node}: unknown parameter(s) {unknown}; {node} declares "
                          f"{sorted(by_name)}")
    merged = {k: v for k, v in wild.items() if k in declared}
    merged.update(own)
    out: dict[str, Any] = {}
    for key, value in merged.items():
        if key == "use_sim_time":
            out[key] = value
            continue
        try:
            out[key] = by_name[key].validate(value)
        except ParamError as exc:
            raise ConfigError(f"{source}: {node}: {exc}") from None
    return out
