"""The controller's mode on ``/uarm/controller/mode`` (and requests on ``.../mode_request``).

One JSON object; every key optional (absent = unchanged in a request, unknown in a state)::

    {"id": int,                       # request number (the sequencer's), echoed in the state
     "controller": "vsc" | "pid" | NAME,   # the control law (section 4.8.2): built-in or plug-in
     "params": {"kp": 50.0, ...},     # the law's parameters (plug-in laws; absent = defaults)
     "elements": [{"name": "torque_limiter", "params": {"limit": 15.0}}, ...],
                                      # the chain after the law, in order (absent = unchanged)
     "strategy": "A" | "P" | "AP",    # Table 4.1
     "controlled": [int, ...],        # 1-based joints whose reference is followed (q_c)
     "locked": [int, ...],            # 1-based passive joints held by their brakes
     "trajectory": "setpoint" | "linear" | "cubic" | "quintic" | NAME}   # or a plug-in

Inside Python, :class:`Mode` holds joints 0-based, as the core does. Pure Python. The
vocabularies below are the one list of these names (the command language uses them too).
Control objects are named by an :class:`ObjectItem` (a name and its parameters, written
``name`` or ``name(key=value, ...)`` in configuration files); which names exist is the
controller's library's (:mod:`uarm_ros.control.library`), not the interface's.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from uarm_msgs_py.errors import MessageError

CONTROLLERS = ("vsc", "pid")
"""The built-in control laws (section 4.8.2): variable structure, PID (their gains come from
the gains files); plug-in laws add names of their own (:data:`OBJECT_NAME`)."""
OBJECT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
"""A control object's name (the command language's NAME); match with ``fullmatch``."""
STRATEGIES = ("A", "P", "AP")
"""Control strategies of Table 4.1 (the values of ``uarm_ros.model.Strategy``)."""
PROFILES = ("setpoint", "linear", "cubic", "quintic")
"""The built-in trajectory-generation objects (section 4.8.2; quintic of chapter 5); plug-ins
add names of their own (:data:`OBJECT_NAME`)."""
GAIN_NAMES = {"vsc": ("gamma", "p", "eps"), "pid": ("kp", "kd", "ki")}
"""The keys of one gains entry of each control object (VSC (4.38): 1/s, rad/s^2, rad/s; PID
(4.9): 1/s^2, 1/s, 1/s^3): gains files, the gains table on the wire, ``gains(...)``
commands. A new control object adds its entry here."""
STRATEGY_KEY = re.compile(r"A|AP|P|P[1-9][0-9]*")
"""A gains entry's strategy key: A, P, AP, or P<k> for the k-th P phase of a sequence
(Tables 4.11 and 4.13 give gains per P phase); match with ``fullmatch``."""

_KEYS = ("id", "controller", "params", "elements", "strategy", "controlled", "locked",
         "trajectory")

ParamValue = float | tuple[float, ...]
"""A control object's parameter: one number, or one per coordinate."""


def _param_value(value: Any, where: str) -> ParamValue:
    if isinstance(value, list | tuple):
        if not value:
            raise MessageError(f"{where}: an empty list; give a number or a list of numbers")
        return tuple(_param_value(v, f"{where}[{i}]") for i, v in enumerate(value))  # type: ignore[misc]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MessageError(f"{where}: {value!r} is not a number")
    return float(value)


def _params(value: Any, where: str) -> tuple[tuple[str, ParamValue], ...]:
    if isinstance(value, tuple):
        value = dict(value)
    if not isinstance(value, dict):
        raise MessageError(f"{where}: {value!r}; expected a mapping from parameter name to "
                           "a number or a list of numbers")
    out = []
    for k, v in value.items():
        if not isinstance(k, str) or not OBJECT_NAME.fullmatch(k):
            raise MessageError(f"{where}: {k!r} is not a parameter name")
        out.append((k, _param_value(v, f"{where}.{k}")))
    return tuple(out)


def _format(v: ParamValue) -> str:
    return "[" + ", ".join(_format(x) for x in v) + "]" if isinstance(v, tuple) else f"{v:g}"


@dataclass(frozen=True)
class ObjectItem:
    """One control object of a chain: its ``name`` and the ``params`` given (name, value)
    pairs, in order; the others take their declared defaults."""

    name: str
    params: tuple[tuple[str, ParamValue], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not OBJECT_NAME.fullmatch(self.name):
            raise MessageError(f"control object name: {self.name!r}; expected letters, digits "
                               "and _, not starting with a digit")
        object.__setattr__(self, "params", _params(self.params, f"{self.name} params"))

    def text(self) -> str:
        """``name`` or ``name(key=value, ...)`` (what :func:`parse_object` reads)."""
        if not self.params:
            return self.name
        return f"{self.name}({', '.join(f'{k}={_format(v)}' for k, v in self.params)})"

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "params": {k: list(v) if isinstance(v, tuple) else v
                                              for k, v in self.params}}


_ITEM = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\((.*)\))?\s*", re.S)


def profile_name(text: object, what: str = "profile") -> str:
    """The name of a trajectory object written ``name`` or ``name(key=value, ...)`` (a goal's
    profile, a mode's trajectory, the trajectory node's ``profile``); MessageError otherwise."""
    why = (f"{what}: {text!r}; expected a trajectory object's name ({', '.join(PROFILES)} or a "
           "plug-in), or name(key=value, ...)")
    if not isinstance(text, str):
        raise MessageError(why)
    try:
        return parse_object(text).name
    except MessageError:
        raise MessageError(why) from None


def parse_object(text: str) -> ObjectItem:
    """``name`` or ``name(key=value, ...)`` with numbers or ``[lists, of, numbers]``
    (a chain entry in a configuration file); MessageError saying what is wrong."""
    m = _ITEM.fullmatch(text) if isinstance(text, str) else None
    if m is None:
        raise MessageError(f"control object {text!r}: expected name or name(key=value, ...)")
    name, inner = m.group(1), m.group(2)
    params: dict[str, Any] = {}
    if inner and inner.strip():
        try:
            data = json.loads("{" + re.sub(r"([A-Za-z_][A-Za-z0-9_]*)\s*=", r'"\1":', inner) + "}")
        except json.JSONDecodeError:
            raise MessageError(f"control object {text!r}: parameters must be key=value with "
                               "numbers or [lists, of, numbers], separated by commas") from None
        params = data
    return ObjectItem(name, tuple(params.items()))


def object_from_dict(data: Any, where: str) -> ObjectItem:
    """An :class:`ObjectItem` from ``{"name": ..., "params": {...}}``."""
    if not isinstance(data, dict) or set(data) - {"name", "params"} or "name" not in data:
        raise MessageError(f"{where}: {data!r}; expected {{\"name\": ..., \"params\": {{...}}}}")
    return ObjectItem(data["name"], tuple((data.get("params") or {}).items()))


def _choice(value: Any, allowed: tuple[str, ...], key: str) -> str:
    if value not in allowed:
        raise MessageError(f"mode {key}: {value!r}; allowed: {', '.join(allowed)}")
    return str(value)


def _joints(value: Any, key: str, base: int) -> tuple[int, ...]:
    if not isinstance(value, list | tuple) or any(
            isinstance(j, bool) or not isinstance(j, int) or j < base for j in value):
        raise MessageError(f"mode {key}: {value!r}; expected a list of joint numbers "
                           f"(integers >= {base})")
    if len(set(value)) != len(value):
        raise MessageError(f"mode {key}: {list(value)} lists a joint twice")
    return tuple(int(j) for j in value)


@dataclass(frozen=True)
class Mode:
    """A controller mode; joints are 0-based here and 1-based in the JSON."""

    id: int | None = None
    controller: str | None = None
    strategy: str | None = None
    controlled: tuple[int, ...] | None = None
    locked: tuple[int, ...] | None = None
    trajectory: str | None = None
    params: tuple[tuple[str, ParamValue], ...] | None = None
    elements: tuple[ObjectItem, ...] | None = None

    def __post_init__(self) -> None:
        if self.id is not None and (isinstance(self.id, bool) or not isinstance(self.id, int)
                                    or self.id < 0):
            raise MessageError(f"mode id: {self.id!r}; must be an integer >= 0")
        if self.controller is not None:
            ObjectItem(self.controller)         # a name (the controller knows which exist)
        if self.params is not None:
            object.__setattr__(self, "params", _params(self.params, "mode params"))
        if self.elements is not None:
            if not isinstance(self.elements, list | tuple):
                raise MessageError(f"mode elements: {self.elements!r}; expected a list")
            object.__setattr__(self, "elements", tuple(
                e if isinstance(e, ObjectItem) else object_from_dict(e, f"mode elements[{i}]")
                for i, e in enumerate(self.elements)))
        if self.strategy is not None:
            _choice(self.strategy, STRATEGIES, "strategy")
        if self.trajectory is not None:
            profile_name(self.trajectory, "mode trajectory")
        for key in ("controlled", "locked"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _joints(value, key, 0))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key in _KEYS:
            value = getattr(self, key)
            if value is None:
                continue
            if key in ("controlled", "locked"):
                value = [j + 1 for j in value]
            elif key == "params":
                value = ObjectItem("law", value).to_dict()["params"]
            elif key == "elements":
                value = [e.to_dict() for e in value]
            out[key] = value
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(", ", ": "))


def parse_mode(text: str) -> Mode:
    """Validate a mode JSON text; :class:`MessageError` says which key is wrong."""
    try:
        data = json.loads(text)
    except (TypeError, json.JSONDecodeError) as exc:
        raise MessageError(f"mode: not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise MessageError(f"mode: expected a JSON object with keys among {list(_KEYS)}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise MessageError(f"mode: unknown key(s) {unknown}; allowed: {list(_KEYS)}")
    kw: dict[str, Any] = dict(data)
    for key in ("controlled", "locked"):
        if key in kw:
            kw[key] = tuple(j - 1 for j in _joints(kw[key], key, 1))
    if "params" in kw:
        kw["params"] = _params(kw["params"], "mode params")
    return Mode(**kw)
