"""Goals of the trajectory node on ``/uarm/trajectory/goal`` and its replies on
``/uarm/trajectory/status``: one JSON object per message. Pure Python.

A goal asks the trajectory generator (section 4.8.2) for a new reference of some
coordinates, starting at the cycle it is applied in::

    {"id": int,                        # the sender's number, echoed in every status
     "joints": [int, ...],             # 1-based joints whose reference moves ...
     "tip": ["x"] | ["y"] | ["x", "y"],  # ... or tip coordinates (section 4.7); one of the two
     "target": [float, ...],           # one per coordinate: rad (joints) or m (tip)
     "duration": float,                # s >= 0 (0 only for "setpoint")
     "profile": "setpoint" | "linear" | "cubic" | "quintic",  # optional: the node's current one
     "start": [float, ...],            # optional: default = where the reference of these
                                       #   coordinates is now, else where the arm is
     "via": [[float, ...], ...],       # optional, linear/cubic only: intermediate points ...
     "via_times": [float, ...]}        # ... and their times, s after the start, in (0, duration)

Replies (``GoalStatus``)::

    {"id": int, "state": "running" | "finished" | "replaced" | "rejected",
     "message": str, "names": [str, ...], "t_end": float | null}

``running``: the reference follows the goal (``t_end`` = the time it reaches the target,
in the node's clock, seconds); ``finished``: it has reached the target and holds it;
``replaced``: a newer goal (or a change of the controlled joints) took over before the end;
``rejected``: the goal was not applied, ``message`` says why.
Inside Python joints are 0-based (:attr:`Goal.joints`); on the wire 1-based.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.errors import json_object as _object
from uarm_msgs_py.mode import profile_name
from uarm_msgs_py.names import CARTESIAN_NAMES

_KEYS = ("id", "joints", "tip", "target", "duration", "profile", "start", "via", "via_times")
GOAL_STATES = ("running", "finished", "replaced", "rejected")


def _floats(value: Any, key: str, count: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or any(
            isinstance(v, bool) or not isinstance(v, int | float) for v in value):
        raise MessageError(f"goal {key}: {value!r}; expected a list of numbers")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise MessageError(f"goal {key}: {list(out)} holds a non-finite value")
    if count is not None and len(out) != count:
        raise MessageError(f"goal {key}: {len(out)} values for {count} coordinates; give one each")
    return out


@dataclass(frozen=True)
class Goal:
    """A trajectory goal. ``names`` are the reference's coordinate names (``joint2``, ``x``)."""

    names: tuple[str, ...]
    target: tuple[float, ...]
    duration: float = 0.0
    profile: str | None = None
    id: int = 0
    start: tuple[float, ...] | None = None
    via: tuple[tuple[float, ...], ...] = ()
    via_times: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.id, bool) or not isinstance(self.id, int) or self.id < 0:
            raise MessageError(f"goal id: {self.id!r}; must be an integer >= 0")
        names = tuple(self.names)
        if not names:
            raise MessageError("goal: no coordinate named; give 'joints' or 'tip'")
        if len(set(names)) != len(names):
            raise MessageError(f"goal: {list(names)} names a coordinate twice")
        cart = [n for n in names if n in CARTESIAN_NAMES]
        if cart and len(cart) != len(names):
            raise MessageError(f"goal: {list(names)} mixes joints and tip coordinates")
        if not cart and not all(n.startswith("joint") and n[5:].isdigit() and int(n[5:]) >= 1
                                for n in names):
            raise MessageError(f"goal: {list(names)}; coordinates are joint1, joint2, ... or x, y")
        object.__setattr__(self, "names", names)
        k = len(names)
        object.__setattr__(self, "target", _floats(self.target, "target", k))
        if self.start is not None:
            object.__setattr__(self, "start", _floats(self.start, "start", k))
        d = self.duration
        if isinstance(d, bool) or not isinstance(d, int | float) or not (math.isfinite(d) and d >= 0):
            raise MessageError(f"goal duration: {d!r}; must be a number of seconds >= 0")
        object.__setattr__(self, "duration", float(d))
        name = None if self.profile is None else profile_name(self.profile, "goal profile")
        if name not in (None, "setpoint") and self.duration == 0:
            raise MessageError(f"goal duration: 0 s with profile {self.profile!r}; a moving "
                               "profile needs a duration > 0 (or use 'setpoint')")
        via = tuple(_floats(p, "via point", k) for p in self.via)
        times = _floats(self.via_times, "via_times")
        if len(times) != len(via):
            raise MessageError(f"goal via_times: {len(times)} times for {len(via)} via points")
        if via and name not in ("linear", "cubic"):
            raise MessageError(f"goal via: via points need profile 'linear' or 'cubic', "
                               f"not {self.profile!r}")
        bounds = (0.0, *times, self.duration)
        if via and any(b <= a for a, b in zip(bounds, bounds[1:], strict=False)):
            raise MessageError(f"goal via_times: {list(times)}; must increase strictly inside "
                               f"(0, duration = {self.duration}) s")
        object.__setattr__(self, "via", via)
        object.__setattr__(self, "via_times", times)

    @property
    def cartesian(self) -> bool:
        return self.names[0] in CARTESIAN_NAMES

    @property
    def joints(self) -> tuple[int, ...]:
        """0-based joints (empty for a tip goal)."""
        return () if self.cartesian else tuple(int(n[5:]) - 1 for n in self.names)

    @classmethod
    def for_joints(cls, joints: tuple[int, ...] | list[int], target: Any, duration: float = 0.0,
                   profile: str | None = None, **kw: Any) -> Goal:
        """A goal for 0-based ``joints``."""
        return cls(tuple(f"joint{j + 1}" for j in joints), tuple(target), duration, profile, **kw)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id}
        if self.cartesian:
            out["tip"] = list(self.names)
        else:
            out["joints"] = [j + 1 for j in self.joints]
        out["target"] = list(self.target)
        out["duration"] = self.duration
        if self.profile is not None:
            out["profile"] = self.profile
        if self.start is not None:
            out["start"] = list(self.start)
        if self.via:
            out["via"] = [list(p) for p in self.via]
            out["via_times"] = list(self.via_times)
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(", ", ": "))


def parse_goal(text: str) -> Goal:
    """Validate a goal JSON text; :class:`MessageError` says which key is wrong and why."""
    data = _object(text, "goal")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise MessageError(f"goal: unknown key(s) {unknown}; allowed: {list(_KEYS)}")
    if ("joints" in data) == ("tip" in data):
        raise MessageError("goal: give exactly one of 'joints' (1-based numbers) or 'tip' "
                           "(['x'], ['y'] or ['x', 'y'])")
    if "target" not in data:
        raise MessageError("goal: missing key 'target'")
    if "joints" in data:
        joints = data["joints"]
        if not isinstance(joints, list) or any(
                isinstance(j, bool) or not isinstance(j, int) or j < 1 for j in joints):
            raise MessageError(f"goal joints: {joints!r}; expected a list of joint numbers >= 1")
        names = tuple(f"joint{j}" for j in joints)
    else:
        tip = data["tip"]
        if not isinstance(tip, list) or any(t not in CARTESIAN_NAMES for t in tip):
            raise MessageError(f"goal tip: {tip!r}; expected a list of 'x' and/or 'y'")
        names = tuple(tip)
    via = data.get("via", ())
    if not isinstance(via, list | tuple):
        raise MessageError(f"goal via: {via!r}; expected a list of points")
    return Goal(names, data["target"], data.get("duration", 0.0), data.get("profile"),
                data.get("id", 0), data.get("start"), tuple(via), data.get("via_times", ()))


@dataclass(frozen=True)
class GoalStatus:
    """A reply of the trajectory node about goal ``id``."""

    id: int
    state: str
    message: str = ""
    names: tuple[str, ...] = ()
    t_end: float | None = None

    def __post_init__(self) -> None:
        if self.state not in GOAL_STATES:
            raise MessageError(f"goal status state: {self.state!r}; allowed: {', '.join(GOAL_STATES)}")
        object.__setattr__(self, "names", tuple(self.names))

    def to_json(self) -> str:
        return json.dumps({"id": self.id, "state": self.state, "message": self.message,
                           "names": list(self.names), "t_end": self.t_end},
                          ensure_ascii=False, separators=(", ", ": "))


def parse_goal_status(text: str) -> GoalStatus:
    data = _object(text, "goal status")
    try:
        return GoalStatus(int(data["id"]), str(data["state"]), str(data.get("message", "")),
                          tuple(data.get("names", ())), data.get("t_end"))
    except KeyError as exc:
        raise MessageError(f"goal status: missing key {exc}") from None


