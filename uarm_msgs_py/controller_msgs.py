"""The controller node's goals (``/uarm/controller/goal``), its goal statuses
(``/uarm/controller/status``) and its gains table (``/uarm/controller/gains``, latched):
one JSON object per message. Pure Python.

Goals (every key but ``id`` and ``kind`` depends on the kind; joints 1-based, SI units)::

    {"id": int, "kind": "ptp", "target": [rad, ...],           # the sequential PTP (4.1, 4.6)
     "sequence": [int, ...]}                                   #   optional: joints in control
                                                               #   order; absent = optimal
    {"id": int, "kind": "follow", "controlled": [int, ...],    # a motion (A, P or AP) whose
     "trajectory_goal": int, "duration": s,                    #   controlled joints follow the
     "target": [rad, ...],                                     #   trajectory node's goal to
                                                               #   target (optional: where the
                                                               #   reference ends)
     "step": true}                                             #   optional: a plan's step (its
                                                               #   passive joints are braked
                                                               #   after lock_timeout_s, not
                                                               #   move_lock_timeout_s)
    {"id": int, "kind": "cartesian", "axis": "x" | "y",        # section 4.7: the tip coordinate
     "unlocked": [int, ...],                                   #   optional (default: the lowest
                                                               #   passive joints needed)
     "trajectory_goal": int, "duration": s}                    #   ... along a trajectory goal
     ... or "sinusoid": {"amplitude": m, "period": s, "center": m | null}, "duration": s
    {"id": int, "kind": "cancel", "goal": int}                 # stop goal N: lock, hold still
    {"id": int, "kind": "hold"}                                # abort: every brake, zero torque
    {"id": int, "kind": "gains", "controller": "vsc" | "pid",  # replace one entry of the
     "strategy": "A" | "P" | "AP" | "P1" | ..., "values": {...}}   # gains table (all its keys)

``follow`` without ``trajectory_goal`` follows whatever reference of its controlled joints
the trajectory node publishes, until another goal replaces it (it never ends by itself).

Statuses (``ControllerStatus``)::

    {"id": int, "kind": str, "message": str,
     "state": "running" | "succeeded" | "settled_outside" | "failed" | "rejected",
     "failure": str | null,           # why it failed or was rejected (uarm_ros.control.goals
                                      #   Failure: timeout, slip, power_cut, stale, late,
                                      #   refused, not_at_rest, trajectory, cancelled,
                                      #   replaced)
     "t": s,                          # the node's clock when it was published
     "reach_times": {"1": s, ...},    # joint -> time after the goal's start it reached its
                                      #   set-point (ptp: locked/reached; follow: at rest)
     "errors": {"1": rad, ...},       # joint -> q^d - q as the controller measured it at the
                                      #   end (the encoders)
     "error_counts": {"1": c, ...},   # ... the same in encoder counts
     "true_errors": {"1": rad, ...} | null,   # ... of the simulator's true state (null: not
                                      #   available, as on the real arm)
     "slipped": [int, ...]}           # joints whose engaged brake slipped during the goal

A goal gets ``running`` when it starts (and again with a new message for each event of its
progress: a phase, a lock), then one verdict: ``succeeded`` (every joint within its band and
at rest when judged), ``settled_outside`` (it reached, then left its band), ``failed`` or
``rejected`` (refused before anything moved), with the reason. Mode requests
(``/uarm/controller/mode_request``) carrying an ``id`` get one status of kind ``mode`` too.
Ids are the sender's; the sequencer numbers goals and mode requests from one counter so that
they never collide.

Gains table (latched, on every change, a chain switched at run time included)::

    {"vsc": {"A": {"gamma": g, "p": p, "eps": e}, "P1": {...}, ...},
     "pid": {"A": {"kp": kp, "kd": kd, "ki": ki}, ...},
     "source": str,                   # where the table came from (files, later changes)
     "breakaway": {...},              # optional: the VSC's breakaway integral (gains units)
     "du": [m, l, lc, I],             # optional: the controller's model is arm.scaled(du)
     "torque_limit": [N m, ...]}      # optional: per active joint, what its chain lets
                                      #   through (its torque limiters; absent: none)

Gain values are a number (every controlled joint) or a list (one per controlled joint).
Inside Python joints are 0-based; on the wire 1-based.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.errors import json_object as _object
from uarm_msgs_py.mode import CONTROLLERS, GAIN_NAMES, STRATEGY_KEY

GOAL_KINDS = ("ptp", "follow", "cartesian", "cancel", "hold", "gains")
STATUS_STATES = ("running", "succeeded", "settled_outside", "failed", "rejected")
"""A goal's states: ``settled_outside``: it reached, then left its band (judged outside);
``rejected``: refused before anything moved (no torque was applied)."""
STATUS_KINDS = (*GOAL_KINDS, "mode")
AXES = ("x", "y")

_GOAL_KEYS = {
    "ptp": {"target", "sequence"},
    "follow": {"controlled", "trajectory_goal", "duration", "target", "step"},
    "cartesian": {"axis", "unlocked", "trajectory_goal", "duration", "sinusoid"},
    "cancel": {"goal"},
    "hold": set(),
    "gains": {"controller", "strategy", "values"},
}




def _id(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise MessageError(f"{what}: {value!r}; must be an integer >= 0")
    return value


def _number(value: Any, what: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MessageError(f"{what}: {value!r}; expected a finite number")
    if positive and not value > 0:
        raise MessageError(f"{what}: {value!r}; must be > 0")
    if nonneg and not value >= 0:
        raise MessageError(f"{what}: {value!r}; must be >= 0")
    return float(value)


def _floats(value: Any, what: str) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or not value:
        raise MessageError(f"{what}: {value!r}; expected a non-empty list of numbers")
    return tuple(_number(v, what) for v in value)


def _joints(value: Any, what: str) -> tuple[int, ...]:
    """1-based joint numbers on the wire -> 0-based."""
    if not isinstance(value, list | tuple) or any(
            isinstance(j, bool) or not isinstance(j, int) or j < 1 for j in value):
        raise MessageError(f"{what}: {value!r}; expected a list of joint numbers (integers >= 1)")
    if len(set(value)) != len(value):
        raise MessageError(f"{what}: {list(value)} lists a joint twice")
    return tuple(int(j) - 1 for j in value)


def _gain_value(value: Any, what: str) -> float | tuple[float, ...]:
    if isinstance(value, list | tuple):
        return tuple(_number(v, what, nonneg=True) for v in _floats(value, what))
    return _number(value, what, nonneg=True)


def check_gain_entry(controller: str, values: Any, what: str) -> dict[str, Any]:
    """A complete gains entry of ``controller`` ("vsc"/"pid"): exactly its keys, numbers >= 0
    (VSC: > 0); MessageError otherwise. Lists stay lists of floats."""
    names = GAIN_NAMES[controller]
    if not isinstance(values, dict) or set(values) != set(names):
        got = sorted(values) if isinstance(values, dict) else values
        raise MessageError(f"{what}: keys {got!r}; a {controller} entry has exactly {list(names)}")
    out: dict[str, Any] = {}
    for name in names:
        v = _gain_value(values[name], f"{what}.{name}")
        if controller == "vsc" and any(x <= 0 for x in (v if isinstance(v, tuple) else (v,))):
            raise MessageError(f"{what}.{name}: {values[name]!r}; VSC gains must be > 0")
        out[name] = list(v) if isinstance(v, tuple) else v
    return out


# ------------------------------------------------------------------ goals
@dataclass(frozen=True)
class SinusoidSpec:
    """The reference x = center + amplitude sin(2 pi t / period) (Example 4.5); ``center``
    None: the coordinate's value when the goal starts."""

    amplitude: float
    period: float
    center: float | None = None


@dataclass(frozen=True)
class ControllerGoal:
    """One goal; joints 0-based (``controlled``, ``unlocked``, ``sequence``)."""

    id: int
    kind: str
    target: tuple[float, ...] = ()
    sequence: tuple[int, ...] | None = None
    controlled: tuple[int, ...] = ()
    trajectory_goal: int | None = None
    duration: float = 0.0
    axis: str = ""
    unlocked: tuple[int, ...] | None = None
    sinusoid: SinusoidSpec | None = None
    goal: int | None = None
    controller: str = ""
    strategy: str = ""
    values: dict[str, Any] = field(default_factory=dict)
    step: bool = False

    def __post_init__(self) -> None:
        _id(self.id, "controller goal id")
        if not isinstance(self.step, bool):
            raise MessageError(f"controller goal step: {self.step!r}; expected true or false")
        if self.step and self.kind != "follow":
            raise MessageError(f"controller goal {self.kind}: 'step' is a follow goal's key")
        if self.kind not in GOAL_KINDS:
            raise MessageError(f"controller goal kind: {self.kind!r}; allowed: "
                               f"{', '.join(GOAL_KINDS)}")
        k = self.kind
        if k == "ptp" and not self.target:
            raise MessageError("controller goal ptp: no target")
        if k == "follow" and not self.controlled:
            raise MessageError("controller goal follow: no controlled joint")
        if k == "cartesian":
            if self.axis not in AXES:
                raise MessageError(f"controller goal cartesian axis: {self.axis!r}; allowed: x, y")
            if (self.sinusoid is None) == (self.trajectory_goal is None):
                raise MessageError("controller goal cartesian: give exactly one of "
                                   "'trajectory_goal' or 'sinusoid'")
            if self.sinusoid is not None and not self.duration > 0:
                raise MessageError(f"controller goal cartesian duration: {self.duration!r}; a "
                                   "sinusoid needs a duration > 0 s")
        if k == "cancel" and self.goal is None:
            raise MessageError("controller goal cancel: no 'goal' to cancel")
        if k == "gains":
            if self.controller not in CONTROLLERS:
                raise MessageError(f"controller goal gains controller: {self.controller!r}; "
                                   f"allowed: {', '.join(CONTROLLERS)}")
            if not STRATEGY_KEY.fullmatch(self.strategy):
                raise MessageError(f"controller goal gains strategy: {self.strategy!r}; allowed: "
                                   "A, P, AP, P1, P2, ...")
            object.__setattr__(self, "values", check_gain_entry(
                self.controller, self.values, f"controller goal gains {self.strategy}"))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "kind": self.kind}
        k = self.kind
        if k == "ptp":
            out["target"] = list(self.target)
            if self.sequence is not None:
                out["sequence"] = [j + 1 for j in self.sequence]
        elif k in ("follow", "cartesian"):
            if k == "follow":
                out["controlled"] = [j + 1 for j in self.controlled]
                if self.target:
                    out["target"] = list(self.target)
                if self.step:
                    out["step"] = True
            else:
                out["axis"] = self.axis
                if self.unlocked is not None:
                    out["unlocked"] = [j + 1 for j in self.unlocked]
                if self.sinusoid is not None:
                    s = self.sinusoid
                    out["sinusoid"] = {"amplitude": s.amplitude, "period": s.period,
                                       "center": s.center}
            if self.trajectory_goal is not None:
                out["trajectory_goal"] = self.trajectory_goal
            if self.trajectory_goal is not None or self.sinusoid is not None:
                out["duration"] = self.duration
        elif k == "cancel":
            out["goal"] = self.goal
        elif k == "gains":
            out.update(controller=self.controller, strategy=self.strategy, values=self.values)
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(", ", ": "))


def parse_controller_goal(text: str) -> ControllerGoal:
    """Validate a goal JSON text; :class:`MessageError` says which key is wrong and why."""
    d = _object(text, "controller goal")
    kind = d.get("kind")
    if kind not in _GOAL_KEYS:
        raise MessageError(f"controller goal kind: {kind!r}; allowed: {', '.join(GOAL_KINDS)}")
    if "id" not in d:
        raise MessageError("controller goal: missing key 'id'")
    unknown = sorted(set(d) - {"id", "kind"} - _GOAL_KEYS[kind])
    if unknown:
        raise MessageError(f"controller goal {kind}: unknown key(s) {unknown}; allowed: "
                           f"{sorted(_GOAL_KEYS[kind])}")
    kw: dict[str, Any] = {"id": _id(d["id"], "controller goal id"), "kind": kind}
    if "target" in d:
        kw["target"] = _floats(d["target"], "controller goal target")
    if d.get("sequence") is not None:
        kw["sequence"] = _joints(d["sequence"], "controller goal sequence")
    if "controlled" in d:
        kw["controlled"] = _joints(d["controlled"], "controller goal controlled")
    if d.get("trajectory_goal") is not None:
        kw["trajectory_goal"] = _id(d["trajectory_goal"], "controller goal trajectory_goal")
    if "duration" in d:
        kw["duration"] = _number(d["duration"], "controller goal duration", nonneg=True)
    if "axis" in d:
        kw["axis"] = d["axis"] if isinstance(d["axis"], str) else repr(d["axis"])
    if d.get("unlocked") is not None:
        kw["unlocked"] = _joints(d["unlocked"], "controller goal unlocked")
    if d.get("sinusoid") is not None:
        s = d["sinusoid"]
        if not isinstance(s, dict) or not {"amplitude", "period"} <= set(s) or \
                set(s) - {"amplitude", "period", "center"}:
            raise MessageError(f"controller goal sinusoid: {s!r}; expected keys amplitude, "
                               "period and optionally center")
        c = s.get("center")
        kw["sinusoid"] = SinusoidSpec(_number(s["amplitude"], "sinusoid amplitude", positive=True),
                                  _number(s["period"], "sinusoid period", positive=True),
                                  None if c is None else _number(c, "sinusoid center"))
    if "goal" in d:
        kw["goal"] = _id(d["goal"], "controller goal goal")
    for key in ("controller", "strategy"):
        if key in d:
            kw[key] = d[key] if isinstance(d[key], str) else repr(d[key])
    if "values" in d:
        kw["values"] = d["values"]
    if "step" in d:
        kw["step"] = d["step"]
    return ControllerGoal(**kw)


# ------------------------------------------------------------------ statuses
@dataclass(frozen=True)
class ControllerStatus:
    """A status of goal ``id``; joint keys 1-based (as on the wire)."""

    id: int
    kind: str
    state: str
    message: str = ""
    t: float = 0.0
    reach_times: dict[int, float] = field(default_factory=dict)
    errors: dict[int, float] = field(default_factory=dict)
    slipped: tuple[int, ...] = ()
    failure: str | None = None
    error_counts: dict[int, float] = field(default_factory=dict)
    true_errors: dict[int, float] | None = None

    def __post_init__(self) -> None:
        _id(self.id, "controller status id")
        if self.kind not in STATUS_KINDS:
            raise MessageError(f"controller status kind: {self.kind!r}; allowed: "
                               f"{', '.join(STATUS_KINDS)}")
        if self.state not in STATUS_STATES:
            raise MessageError(f"controller status state: {self.state!r}; allowed: "
                               f"{', '.join(STATUS_STATES)}")

    @property
    def terminal(self) -> bool:
        return self.state != "running"

    def to_json(self) -> str:
        def joints(d: dict[int, float]) -> dict[str, float]:
            return {str(j): v for j, v in sorted(d.items())}

        return json.dumps({"id": self.id, "kind": self.kind, "state": self.state,
                           "failure": self.failure, "message": self.message, "t": self.t,
                           "reach_times": joints(self.reach_times),
                           "errors": joints(self.errors),
                           "error_counts": joints(self.error_counts),
                           "true_errors": None if self.true_errors is None
                           else joints(self.true_errors),
                           "slipped": list(self.slipped)},
                          ensure_ascii=False, separators=(", ", ": "))


def _joint_map(value: Any, what: str) -> dict[int, float]:
    if not isinstance(value, dict):
        raise MessageError(f"controller status {what}: {value!r}; expected joint -> number")
    out = {}
    for k, v in value.items():
        if not (isinstance(k, str) and k.isdigit() and int(k) >= 1):
            raise MessageError(f"controller status {what}: key {k!r} is not a joint number")
        out[int(k)] = _number(v, f"controller status {what}[{k}]")
    return out


def parse_controller_status(text: str) -> ControllerStatus:
    d = _object(text, "controller status")
    missing = [k for k in ("id", "kind", "state") if k not in d]
    if missing:
        raise MessageError(f"controller status: missing key(s) {missing}")
    slipped = d.get("slipped", [])
    if not isinstance(slipped, list) or any(
            isinstance(j, bool) or not isinstance(j, int) for j in slipped):
        raise MessageError(f"controller status slipped: {slipped!r}; expected joint numbers")
    failure = d.get("failure")
    if failure is not None and not isinstance(failure, str):
        raise MessageError(f"controller status failure: {failure!r}; expected a string or null")
    true = d.get("true_errors")
    return ControllerStatus(d["id"], str(d["kind"]), str(d["state"]), str(d.get("message", "")),
                            _number(d.get("t", 0.0), "controller status t"),
                            _joint_map(d.get("reach_times", {}), "reach_times"),
                            _joint_map(d.get("errors", {}), "errors"), tuple(slipped), failure,
                            _joint_map(d.get("error_counts", {}), "error_counts"),
                            None if true is None else _joint_map(true, "true_errors"))


# ------------------------------------------------------------------ gains table
def gains_table_to_json(table: dict[str, dict[str, dict[str, Any]]], source: str,
                        breakaway: dict[str, float] | None = None,
                        du: tuple[float, ...] | None = None,
                        torque_limit: Sequence[float] | None = None) -> str:
    """The latched gains table (module docstring); ``breakaway``: the VSC file's breakaway
    integral in the gains file's units (None: plain VSC), and ``du``: the four factors
    (m, l, lc, I) of the controller's estimate arm.scaled(du) (B.1; None: not said), so
    that a node predicting the controller's motions (the sequencer's guard) runs the same
    laws on the same model; ``torque_limit``: N m per active joint, what the controller's
    chain lets through (None: no limiter), so that the guard refuses a reference faster than
    the motors can drive."""
    out: dict[str, Any] = {"vsc": table.get("vsc", {}), "pid": table.get("pid", {}),
                           "source": source}
    if breakaway is not None:
        out["breakaway"] = dict(breakaway)
    if du is not None:
        out["du"] = [float(v) for v in du]
    if torque_limit is not None:
        out["torque_limit"] = [float(v) for v in torque_limit]
    return json.dumps(out, separators=(", ", ": "))


def parse_gains_table(text: str) -> tuple[dict[str, dict[str, dict[str, Any]]], str]:
    """(table, source) from the latched gains JSON; every entry checked."""
    d = _object(text, "gains table")
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for kind in CONTROLLERS:
        entries = d.get(kind, {})
        if not isinstance(entries, dict):
            raise MessageError(f"gains table {kind}: expected strategy -> entry")
        table[kind] = {str(k): check_gain_entry(kind, v, f"gains table {kind}.{k}")
                       for k, v in entries.items()}
    return table, str(d.get("source", ""))


def parse_gains_du(text: str) -> tuple[float, float, float, float] | None:
    """The controller's model uncertainty du = (m, l, lc, I) of the latched gains JSON, or
    None when it does not say."""
    raw = _object(text, "gains table").get("du")
    if raw is None:
        return None
    if not (isinstance(raw, list) and len(raw) == 4 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v > 0 for v in raw)):
        raise MessageError(f"gains table du: {raw!r}; expected four finite factors > 0 "
                           "(m, l, lc, I)")
    return (float(raw[0]), float(raw[1]), float(raw[2]), float(raw[3]))


def parse_gains_torque_limit(text: str) -> tuple[float, ...] | None:
    """The controller's torque limit per active joint (N m) of the latched gains JSON, or
    None when it has none (or does not say)."""
    raw = _object(text, "gains table").get("torque_limit")
    if raw is None:
        return None
    if not (isinstance(raw, list) and raw and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v > 0 for v in raw)):
        raise MessageError(f"gains table torque_limit: {raw!r}; expected finite torques > 0 "
                           "(N m), one per active joint")
    return tuple(float(v) for v in raw)


def parse_gains_breakaway(text: str) -> dict[str, float] | None:
    """The breakaway integral of the latched gains JSON (the gains file's units), or None."""
    raw = _object(text, "gains table").get("breakaway")
    if raw is None:
        return None
    if not isinstance(raw, dict) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw.values()):
        raise MessageError(f"gains table breakaway: {raw!r}; expected name -> number")
    return {str(k): float(v) for k, v in raw.items()}
