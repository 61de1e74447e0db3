"""Node parameters declared from a spec: name, default, unit, description and a validator.

Pure Python (the node base turns a :class:`ParamSpec` into an rclpy declaration with a
``ParameterDescriptor``; the config loader and the documentation use the same specs).
A validator returns None when a value is good and otherwise the reason, which the node's
set-parameters callback hands back to whoever tried to set it ("rate_hz: -5.0 Hz; must
be > 0"). Values are coerced once, here: integers given for a float parameter become
floats (YAML writes ``1000`` for ``1000.0``), lists become tuples.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

Check = Callable[[Any], str | None]
KINDS = ("bool", "int", "float", "str", "bool[]", "int[]", "float[]", "str[]")


class ParamError(ValueError):
    """A parameter value is refused; the message is the reason (name, value, what is allowed)."""


def _kind_of(default: Any) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "str"
    if isinstance(default, tuple | list) and default:
        return _kind_of(default[0]) + "[]"
    raise ValueError(f"cannot tell the kind of the default {default!r}; give kind=")


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``kind``: one of :data:`KINDS` (inferred from ``default`` unless it is an empty list);
    ``read_only``: set at start only (a file the node loaded, the lockstep flag);
    ``choices``: the allowed strings; ``check``: a further validator (see the module
    docstring); ``lo``/``hi``: an inclusive numeric range (also written into the
    ROS descriptor)."""

    name: str
    default: Any
    description: str
    unit: str = ""
    kind: str = ""
    read_only: bool = False
    choices: tuple[str, ...] = ()
    lo: float | None = None
    hi: float | None = None
    check: Check | None = None

    def __post_init__(self) -> None:
        kind = self.kind or _kind_of(self.default)
        if kind not in KINDS:
            raise ValueError(f"{self.name}: kind {kind!r}; allowed: {KINDS}")
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "default", self.coerce(self.default))
        reason = self.reason(self.default)
        if reason:
            raise ValueError(f"default of {reason}")

    # ------------------------------------------------------------ values
    def coerce(self, value: Any) -> Any:
        """``value`` in this parameter's type, or ParamError saying what type is expected."""
        base = self.kind.removesuffix("[]")
        if self.kind.endswith("[]"):
            if not isinstance(value, list | tuple):
                raise ParamError(f"{self.name}: {value!r}; expected a list of {base} values")
            if not value:
                raise ParamError(f"{self.name}: []; a list parameter must not be empty "
                                 "(ROS 2 cannot type an empty list)")
            return tuple(self._scalar(v, base) for v in value)
        return self._scalar(value, base)

    def _scalar(self, v: Any, base: str) -> Any:
        ok = {"bool": isinstance(v, bool),
              "int": isinstance(v, int) and not isinstance(v, bool),
              "float": isinstance(v, int | float) and not isinstance(v, bool),
              "str": isinstance(v, str)}[base]
        if not ok:
            what = {"bool": "true or false", "int": "an integer", "float": "a number",
                    "str": "a string"}[base]
            raise ParamError(f"{self.name}: {v!r}; expected {what}")
        return float(v) if base == "float" else v

    def reason(self, value: Any) -> str | None:
        """None when ``value`` (already coerced) is allowed, else why not."""
        shown = f"{_show(value)}{' ' + self.unit if self.unit else ''}"
        values = value if isinstance(value, tuple) else (value,)
        if self.kind in ("float", "float[]") and not all(math.isfinite(v) for v in values):
            return f"{self.name}: {shown}; must be finite"
        if self.choices and not all(v in self.choices for v in values):
            return f"{self.name}: {shown}; allowed: {', '.join(self.choices)}"
        if self.lo is not None and not all(v >= self.lo for v in values):
            return f"{self.name}: {shown}; must be >= {self.lo:g}"
        if self.hi is not None and not all(v <= self.hi for v in values):
            return f"{self.name}: {shown}; must be <= {self.hi:g}"
        if self.check is not None:
            why = self.check(value)
            if why:
                return f"{self.name}: {shown}; {why}"
        return None

    def validate(self, value: Any) -> Any:
        """The coerced value, or ParamError with the reason."""
        v = self.coerce(value)
        why = self.reason(v)
        if why:
            raise ParamError(why)
        return v

    # ------------------------------------------------------------ documentation
    def constraint_text(self) -> str:
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        if self.lo is not None:
            parts.append(f">= {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        if self.check is not None and getattr(self.check, "__doc__", None):
            parts.append(str(self.check.__doc__))
        if self.read_only:
            parts.append("read-only (at start)")
        return "; ".join(parts)


def _show(value: Any) -> str:
    return "[" + ", ".join(_show(v) for v in value) + "]" if isinstance(value, tuple) else repr(value)


# ---------------------------------------------------------------- validators
def positive(value: Any) -> str | None:
    """> 0"""
    values = value if isinstance(value, tuple) else (value,)
    return None if all(v > 0 for v in values) else "must be > 0"


def non_empty(value: Any) -> str | None:
    """not empty"""
    return None if len(value) > 0 else "must not be empty"


def unique_joints(value: Any) -> str | None:
    """distinct joint numbers >= 1"""
    if any(j < 1 for j in value):
        return "joints are numbered from 1"
    if len(set(value)) != len(value):
        return "lists a joint twice"
    return None


def all_of(*checks: Check) -> Check:
    """Every check in turn; the first reason."""

    def check(value: Any) -> str | None:
        for c in checks:
            why = c(value)
            if why:
                return why
        return None

    check.__doc__ = "; ".join(c.__doc__ or "" for c in checks)
    return check


MAX_RATE_HZ = 2000.0
"""Most cycles per second a node may be asked for: twice the plant's 1 kHz (a node faster
than the samples it reads only reads the same sample again; one Python process holds about
4000 callbacks a second in all)."""
TRIGGERS = ("timer", "input")


def rate_spec(default: float, what: str = "cycle rate", hi: float = MAX_RATE_HZ) -> ParamSpec:
    """The ``rate_hz`` every node declares (its own default), in (0, ``hi``] Hz."""
    return ParamSpec("rate_hz", float(default), f"{what} of the node", "Hz", hi=hi,
                     check=positive)


def trigger_spec(default: str = "input") -> ParamSpec:
    """The ``trigger`` of a node with a trigger input (``uarm_ros.nodes.base``): ``timer``
    cycles at ``rate_hz``, ``input`` on each arrival of the trigger input."""
    return ParamSpec("trigger", default, "what runs the cycle: a timer at rate_hz, or each "
                     "arrival of the node's trigger input (rate_hz then sets how long a silent "
                     "input may be before a cycle runs anyway)", choices=TRIGGERS, read_only=True)


def spec_table_markdown(rows: Iterable[tuple[str, ParamSpec]]) -> str:
    """A Markdown table of (node, spec) rows for the README."""
    out = ["| node | parameter | type | default | unit | meaning | allowed |",
           "|---|---|---|---|---|---|---|"]
    for node, spec in rows:
        out.append(f"| {node} | `{spec.name}` | {spec.kind} | `{_show(spec.default)}` | "
                   f"{spec.unit} | {spec.description} | {spec.constraint_text()} |")
    return "\n".join(out)


def find(specs: Sequence[ParamSpec], name: str) -> ParamSpec:
    for s in specs:
        if s.name == name:
            return s
    raise KeyError(f"no parameter {name!r}; declared: {[s.name for s in specs]}")
