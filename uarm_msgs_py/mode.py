"""The controller's mode on ``/uarm/controller/mode`` (and requests on ``.../mode_request``).

One JSON object; every key optional (absent = unchanged in a request, unknown in a state)::

    {"id": int,                       # request number (the sequencer's), echoed in the state
     "controller": "vsc" | "pid",     # the control object (section 4.8.2)
     "strategy": "A" | "P" | "AP",    # Table 4.1
     "controlled": [int, ...],        # 1-based joints whose reference is followed (q_c)
     "locked": [int, ...],            # 1-based passive joints held by their brakes
     "trajectory": "setpoint" | "linear" | "cubic" | "quintic"}

Inside Python, :class:`Mode` holds joints 0-based, as the core does. Pure Python. The
vocabularies below are the one list of these names (the command language uses them too).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from uarm_msgs_py.errors import MessageError

CONTROLLERS = ("vsc", "pid")
"""Control objects selectable at run time (section 4.8.2): variable structure, PID."""
STRATEGIES = ("A", "P", "AP")
"""Control strategies of Table 4.1 (the values of ``uarm_ros.model.Strategy``)."""
PROFILES = ("setpoint", "linear", "cubic", "quintic")
"""Trajectory-generation objects (section 4.8.2; quintic of chapter 5)."""
GAIN_NAMES = {"vsc": ("gamma", "p", "eps"), "pid": ("kp", "kd", "ki")}
"""The keys of one gains entry of each control object (VSC (4.38): 1/s, rad/s^2, rad/s; PID
(4.9): 1/s^2, 1/s, 1/s^3): gains files, the gains table on the wire, ``gains(...)``
commands. A new control object adds its entry here."""
STRATEGY_KEY = re.compile(r"A|AP|P|P[1-9][0-9]*")
"""A gains entry's strategy key: A, P, AP, or P<k> for the k-th P phase of a sequence
(Tables 4.11 and 4.13 give gains per P phase); match with ``fullmatch``."""

_KEYS = ("id", "controller", "strategy", "controlled", "locked", "trajectory")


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

    def __post_init__(self) -> None:
        if self.id is not None and (isinstance(self.id, bool) or not isinstance(self.id, int)
                                    or self.id < 0):
            raise MessageError(f"mode id: {self.id!r}; must be an integer >= 0")
        if self.controller is not None:
            _choice(self.controller, CONTROLLERS, "controller")
        if self.strategy is not None:
            _choice(self.strategy, STRATEGIES, "strategy")
        if self.trajectory is not None:
            _choice(self.trajectory, PROFILES, "trajectory")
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
            out[key] = [j + 1 for j in value] if key in ("controlled", "locked") else value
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
    return Mode(**kw)
