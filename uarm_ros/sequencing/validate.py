"""Validation of commands against an arm: names, arity, values, units, joint limits, roles.

:func:`compile_command` turns a command text into a validated :mod:`commands` tree or raises
:class:`~uarm_ros.sequencing.errors.CommandError` with the line and column of the first
problem and a message saying what is wrong and what is allowed.

The commands (angles in degrees unless a unit is written; joints 1-based)::

    ptp(q1, ..., qn[, sequence=[j, ...]])   whole sequential PTP (4.1, 4.6); sequence: every
                                            joint once, passive ones first in control order,
                                            then the active ones; default: the optimal one
    move(joint, angle, duration[, profile]) one joint to an angle along a reference
    move(joint, [a1, ..., ak], [t1, ..., tk][, profile])
                                            through via points a1..ak at t1 < ... < tk s
                                            after the start (the last: the target): a cubic
                                            spline, zero velocity at both ends (or linear)
    lock(j, ...)   unlock(j, ...)           brakes of passive joints
    wait(duration)
    controller(law, element, ...)           the chain: each name or name(key=value, ...)
    trajectory(setpoint | linear | cubic | quintic | a plug-in)
    gains(strategy, gamma=, p=, eps=)       VSC gains (or kp=, kd=, ki= for PID) of one strategy
                                            (A, P, AP, P1, P2, ...): a scalar or n_a values
    cartesian(axis, target, duration[, profile])                  tip x or y to a set-point
    cartesian(axis, amplitude=, period=, duration=[, center=])    tip x or y on a sinusoid
    ptp_xy(x, y[, sequence=[...]])          ptp to the tip at (x, y) m by inverse kinematics
    tour(name)                              ptp_xy to every point of config/tours/<name>.yaml
    plan(q1, ..., qn)                       plan among obstacles and execute (chapter 5)
    reset(q1, ..., qn)                      simulation only: the simulated arm put at q, at
                                            rest, every brake engaged (after a power cut)
    abort()                                 stands alone: stops everything, holds the brakes
    seq(a(), b(), ...)   a(); b()           in order
    par(a(), b(), ...)                      together; branches must not drive the same joint

Units: angles ``deg`` (default) or ``rad``; durations ``s`` (default) or ``ms``; lengths
``m`` (default), ``cm`` or ``mm``; joint numbers and gains take none.

Limits (:mod:`uarm_ros.sequencing.limits`): every number as written within +-1e6, every
duration within [1 ms, 3600 s]; the parser enforces the text's own limits.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from uarm_msgs_py.mode import CONTROLLERS, GAIN_NAMES, PROFILES, STRATEGY_KEY, ObjectItem, ParamValue
from uarm_ros.model import Arm, JointRoles, JointRolesError
from uarm_ros.sequencing.commands import (
    Abort,
    Cartesian,
    Command,
    GainValue,
    Lock,
    Move,
    Par,
    Plan,
    Ptp,
    PtpXy,
    Reset,
    Seq,
    SetController,
    SetGains,
    SetTrajectory,
    Unlock,
    Wait,
)
from uarm_ros.sequencing.errors import CommandError
from uarm_ros.sequencing.limits import (
    MAX_DURATION_S,
    MAX_MAGNITUDE,
    MAX_TOUR_POINTS,
    MAX_VIA_POINTS,
    MIN_DURATION_S,
    excerpt,
)
from uarm_ros.sequencing.syntax import Arg, Call, ListValue, Number, Program, Span, Value, Word, parse

if TYPE_CHECKING:
    from uarm_ros.sequencing.definitions import Definitions

_ANGLE_UNITS = {"": math.pi / 180.0, "deg": math.pi / 180.0, "rad": 1.0}
_TIME_UNITS = {"": 1.0, "s": 1.0, "ms": 1e-3}
_LENGTH_UNITS = {"": 1.0, "m": 1.0, "cm": 1e-2, "mm": 1e-3}
_AXES = ("x", "y")
_VSC_KEYS = GAIN_NAMES["vsc"]
_PID_KEYS = GAIN_NAMES["pid"]
_LIMIT_TOL = 1e-9     # rad: 120 deg converted twice must still be inside [-120, 120] deg


@dataclass(frozen=True)
class ArmSpec:
    """What validation needs to know of the arm: joints, roles, limits (rad), reach (m)."""

    roles: JointRoles
    limits: tuple[tuple[float, float], ...]
    reach: float

    @property
    def n(self) -> int:
        return self.roles.n

    @classmethod
    def from_arm(cls, arm: Arm, roles: JointRoles | str | Sequence[int]) -> ArmSpec:
        """From an :class:`~uarm_ros.model.Arm` and its joint roles (``"3APP"``, a
        JointRoles, or 1-based active joints)."""
        r = roles if isinstance(roles, JointRoles) else JointRoles.parse(
            roles if isinstance(roles, str) else list(roles), n=arm.n)
        if r.n != arm.n:
            raise JointRolesError(f"roles {r.label()} are for {r.n} joints, the arm has {arm.n}")
        lim = arm.joint_limits()
        return cls(r, tuple((float(lo), float(hi)) for lo, hi in lim), float(arm.lengths.sum()))


def _deg(x: float) -> str:
    return f"{math.degrees(x):.6g}"


def _err(message: str, span: Span) -> CommandError:
    """The error at ``span``; for a part of a command that came from a definition, the
    message says where the definition wrote it (the position is the user's call)."""
    if span.origin:
        message = f"{message} (in {span.origin})"
    return CommandError(message, span.line, span.column)


def _end(call: Call) -> Span:
    """The span of a call's closing parenthesis (where a missing argument would go)."""
    s = call.span
    if s.origin:
        return s
    return Span(s.end_line, max(s.end_column - 1, 1), s.end_line, s.end_column)


# --------------------------------------------------------------- values
def _describe(v: Value) -> str:
    if isinstance(v, Word):
        return f"the name {excerpt(v.name)!r}"
    if isinstance(v, ListValue):
        return f"the list {excerpt(v.text)}"
    if isinstance(v, Call):
        return f"the command {excerpt(v.name)}(...)"
    return f"{excerpt(v.text)!r}"


def _number(v: Value, what: str, magnitude: float = MAX_MAGNITUDE) -> Number:
    if not isinstance(v, Number):
        raise _err(f"{what}: expected a number, got {_describe(v)}", v.span)
    if not math.isfinite(v.value):
        raise _err(f"{what}: {excerpt(v.text)} is not a finite number", v.span)
    if abs(v.value) > magnitude:
        raise _err(f"{what}: {excerpt(v.text)} is beyond the limit of numbers, "
                   f"|x| <= {magnitude:g}", v.span)
    return v


def _scaled(v: Value, what: str, units: dict[str, float], kind: str,
            magnitude: float = MAX_MAGNITUDE) -> float:
    num = _number(v, what, magnitude)
    if num.unit not in units:
        allowed = ", ".join(f"{u} (the default)" if units[u] == units[""] and u else u
                            for u in units if u)
        raise _err(f"{what}: unit {excerpt(num.unit)!r} is not {kind} unit; allowed: {allowed}", v.span)
    return num.value * units[num.unit]


def _angle(v: Value, what: str) -> float:
    return _scaled(v, what, _ANGLE_UNITS, "an angle")


def _duration(v: Value, what: str) -> float:
    t = _scaled(v, what, _TIME_UNITS, "a time", math.inf)
    if not t > 0:
        raise _err(f"{what}: {excerpt(v.text)} must be a positive duration (s or ms)", v.span)
    if not MIN_DURATION_S <= t <= MAX_DURATION_S:
        raise _err(f"{what}: {excerpt(v.text)} ({t:g} s) is outside the limits of durations, "
                   f"[{MIN_DURATION_S * 1e3:g} ms, {MAX_DURATION_S:g} s]", v.span)
    return t


def _length(v: Value, what: str) -> float:
    return _scaled(v, what, _LENGTH_UNITS, "a length")


def _plain(v: Value, what: str) -> float:
    num = _number(v, what)
    if num.unit:
        raise _err(f"{what}: {excerpt(num.text)} takes no unit", v.span)
    return num.value


def _joint(v: Value, arm: ArmSpec, what: str) -> int:
    num = _number(v, what)
    if num.unit or num.value != int(num.value):
        raise _err(f"{what}: {excerpt(num.text)} is not a joint number; joints are the integers "
                   f"1..{arm.n}", v.span)
    j = int(num.value)
    if not 1 <= j <= arm.n:
        raise _err(f"{what}: joint {j} does not exist; joints are numbered 1..{arm.n}", v.span)
    return j - 1


def _word(v: Value, choices: Sequence[str], what: str) -> str:
    if not isinstance(v, Word):
        raise _err(f"{what}: expected one of {', '.join(choices)}, got {_describe(v)}", v.span)
    if v.name not in choices:
        near = [c for c in choices if c.lower() == v.name.lower()] or \
            difflib.get_close_matches(v.name, choices, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise _err(f"{what}: {excerpt(v.name)!r} is not allowed{hint}; allowed: {', '.join(choices)}",
                   v.span)
    return v.name


def _check_limit(q: float, joint: int, arm: ArmSpec, what: str, span: Span) -> None:
    lo, hi = arm.limits[joint]
    if not lo - _LIMIT_TOL <= q <= hi + _LIMIT_TOL:
        raise _err(f"{what}: {_deg(q)} deg is outside the limits of joint {joint + 1}, "
                   f"[{_deg(lo)}, {_deg(hi)}] deg", span)


# -------------------------------------------------------------- binding
@dataclass(frozen=True)
class Signature:
    """Parameters of a command: positional-or-keyword ones (the first ``required`` of them
    required), keyword-only ones, and an optional variadic positional tail."""

    positional: tuple[str, ...] = ()
    required: int = 0
    keyword_only: tuple[str, ...] = ()
    variadic: str | None = None


class _Bound:
    def __init__(self, call: Call, values: dict[str, Arg], rest: list[Arg]) -> None:
        self.call, self.values, self.rest = call, values, rest

    def get(self, name: str) -> Value | None:
        arg = self.values.get(name)
        return None if arg is None else arg.value

    def span(self, name: str) -> Span:
        arg = self.values.get(name)
        return self.call.span if arg is None else arg.span


def _bind(call: Call, sig: Signature, usage: str) -> _Bound:
    values: dict[str, Arg] = {}
    rest: list[Arg] = []
    names = sig.positional + sig.keyword_only
    seen_keyword = False
    k = 0
    for arg in call.args:
        if arg.name is None:
            if seen_keyword:
                raise _err(f"{call.name}: a positional argument cannot follow a keyword "
                           f"argument; usage: {usage}", arg.span)
            if k < len(sig.positional):
                values[sig.positional[k]] = arg
            elif sig.variadic is not None:
                rest.append(arg)
            else:
                count = len(sig.positional)
                raise _err(f"{call.name}: too many arguments ({count} at most); usage: {usage}",
                           arg.span)
            k += 1
            continue
        seen_keyword = True
        if arg.name not in names:
            near = difflib.get_close_matches(arg.name, names, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            allowed = ", ".join(names) if names else "none"
            raise _err(f"{call.name}: unknown keyword {excerpt(arg.name)!r}{hint}; allowed: {allowed}",
                       arg.span)
        if arg.name in values:
            raise _err(f"{call.name}: {arg.name} given twice", arg.span)
        values[arg.name] = arg
    for name in sig.positional[:sig.required]:
        if name not in values:
            raise _err(f"{call.name}: missing {name}; usage: {usage}", _end(call))
    return _Bound(call, values, rest)


# -------------------------------------------------------------- builders
Builder = Callable[[Call, ArmSpec], Command]


def _angles(b: _Bound, arm: ArmSpec, usage: str, what: str) -> tuple[float, ...]:
    call = b.call
    if len(b.rest) != arm.n:
        span = b.rest[arm.n].span if len(b.rest) > arm.n else _end(call)
        raise _err(f"{call.name}: expected {arm.n} {what} (one per joint, degrees), got "
                   f"{len(b.rest)}; usage: {usage}", span)
    out = []
    for j, arg in enumerate(b.rest):
        q = _angle(arg.value, f"{call.name}: joint {j + 1}")
        _check_limit(q, j, arm, f"{call.name}: target", arg.span)
        out.append(q)
    return tuple(out)


def _usage_ptp(arm: ArmSpec) -> str:
    return f"ptp(q1, ..., q{arm.n}[, sequence=[...]])"


def _sequence(v: Value, arm: ArmSpec) -> tuple[int, ...]:
    roles = arm.roles
    expected = (f"every joint 1..{arm.n} once: the passive joints {roles.passive_joints} in "
                f"the order to control them, then the active joints {roles.active_joints}")
    if not isinstance(v, ListValue):
        raise _err(f"ptp: sequence: expected a list such as "
                   f"[{', '.join(map(str, roles.passive_joints + roles.active_joints))}], got "
                   f"{_describe(v)}", v.span)
    order = [_joint(item, arm, "ptp: sequence") for item in v.items]
    if sorted(order) != list(range(arm.n)) or set(order[:roles.n_p]) != set(roles.passive):
        raise _err(f"ptp: sequence={excerpt(v.text)}: expected {expected}", v.span)
    return tuple(order)


def _build_ptp(call: Call, arm: ArmSpec) -> Command:
    usage = _usage_ptp(arm)
    b = _bind(call, Signature(keyword_only=("sequence",), variadic="q"), usage)
    target = _angles(b, arm, usage, "angles")
    seq_value = b.get("sequence")
    sequence = None if seq_value is None else _sequence(seq_value, arm)
    return Ptp(call.span, call.text, target, sequence)


def _point(b: _Bound, arm: ArmSpec, what: str, span: Span) -> tuple[float, float]:
    x = _length(b.get("x"), f"{what}: x")  # type: ignore[arg-type]
    y = _length(b.get("y"), f"{what}: y")  # type: ignore[arg-type]
    _check_reach((x, y), arm, what, span)
    return x, y


def _check_reach(p: tuple[float, float], arm: ArmSpec, what: str, span: Span) -> None:
    r = math.hypot(*p)
    if r > arm.reach + 1e-12:
        raise _err(f"{what}: point ({p[0]:g}, {p[1]:g}) m is out of reach: it is {r:.6g} m "
                   f"from the base and the tip reaches the disk r <= {arm.reach:.6g} m around "
                   "it", span)


def _build_ptp_xy(call: Call, arm: ArmSpec) -> Command:
    usage = "ptp_xy(x, y[, sequence=[...]]) (m, or mm / cm)"
    b = _bind(call, Signature(("x", "y"), 2, ("sequence",)), usage)
    seq_value = b.get("sequence")
    sequence = None if seq_value is None else _sequence(seq_value, arm)
    return PtpXy(call.span, call.text, _point(b, arm, "ptp_xy", call.span), sequence)


TOURS_DIR = "config/tours"
"""Where ``tour(name)`` finds ``<name>.yaml`` (relative to the working directory, else to the
package's shipped config)."""


def _build_tour(call: Call, arm: ArmSpec) -> Command:
    from uarm_ros.nodes.param_file import ConfigError, resolve_path  # ROS-free
    from uarm_ros.simulation.cartesian_tour import TourError, load_tour

    usage = f"tour(name) (a tour file {TOURS_DIR}/<name>.yaml)"
    b = _bind(call, Signature(("name",), 1), usage)
    v = b.get("name")
    assert v is not None
    if not isinstance(v, Word) or not re.fullmatch(r"[A-Za-z0-9_]+", v.name):
        raise _err(f"tour: name: expected the name of a tour file such as set_a_symmetric, got "
                   f"{_describe(v)}", v.span)
    try:
        path = resolve_path(f"{TOURS_DIR}/{v.name}.yaml")
    except ConfigError as exc:
        raise _err(f"tour: no tour {v.name!r}: {exc}", v.span) from None
    try:
        tour = load_tour(path)
    except TourError as exc:
        raise _err(f"tour: {exc}", v.span) from None
    if len(tour.points) > MAX_TOUR_POINTS:
        raise _err(f"tour: {v.name} has {len(tour.points)} points, more than the limit of "
                   f"{MAX_TOUR_POINTS}", v.span)
    children = []
    for k, (x, y) in enumerate(tour.points.tolist()):
        _check_reach((x, y), arm, f"tour {v.name}: point {k + 1}", v.span)
        children.append(PtpXy(call.span, f"ptp_xy({x:g}, {y:g}) [tour {v.name} point {k + 1}]",
                              (float(x), float(y)), None))
    return Seq(call.span, call.text, tuple(children))


def _build_plan(call: Call, arm: ArmSpec) -> Command:
    usage = f"plan(q1, ..., q{arm.n})"
    b = _bind(call, Signature(variadic="q"), usage)
    return Plan(call.span, call.text, _angles(b, arm, usage, "angles"))


def _build_reset(call: Call, arm: ArmSpec) -> Command:
    usage = f"reset(q1, ..., q{arm.n})"
    b = _bind(call, Signature(variadic="q"), usage)
    return Reset(call.span, call.text, _angles(b, arm, usage, "angles"))


def _profile(b: _Bound, name: str) -> str | None:
    v = b.get("profile")
    return None if v is None else _trajectory_name(v, f"{name}: profile")


def _trajectory_name(v: Value, what: str) -> str:
    """A trajectory object as its text, ``name`` or ``name(key=value, ...)`` (built-in or a
    plug-in: whether it exists and takes those parameters is the library's to say)."""
    if not isinstance(v, Word | Call):
        raise _err(f"{what}: expected a trajectory object ({', '.join(PROFILES)} or a "
                   f"plug-in, written name or name(key=value, ...)), got {_describe(v)}", v.span)
    return _object(v, what).text()


_USAGE_MOVE = ("move(joint, angle, duration[, profile]) or, through via points, "
               "move(joint, [a1, ..., ak], [t1, ..., tk][, profile])")


def _build_move(call: Call, arm: ArmSpec) -> Command:
    usage = _USAGE_MOVE
    b = _bind(call, Signature(("joint", "angle", "duration", "profile"), 3), usage)
    joint = _joint(b.get("joint"), arm, "move: joint")  # type: ignore[arg-type]
    angle_v, duration_v = b.get("angle"), b.get("duration")
    assert angle_v is not None and duration_v is not None
    if isinstance(angle_v, ListValue) or isinstance(duration_v, ListValue):
        return _build_move_via(call, b, joint, arm)
    q = _angle(angle_v, "move: angle")
    _check_limit(q, joint, arm, "move: angle", b.span("angle"))
    duration = _duration(duration_v, "move: duration")
    return Move(call.span, call.text, joint, q, duration, _profile(b, "move"))


def _build_move_via(call: Call, b: _Bound, joint: int, arm: ArmSpec) -> Command:
    """``move(joint, [a1, ..., ak], [t1, ..., tk][, profile])``: the joint through a1..ak at
    the times t1 < ... < tk (s after the start); profile cubic (the default) or linear."""
    usage = "move(joint, [a1, ..., ak], [t1, ..., tk][, profile])"
    angles_v, times_v = b.get("angle"), b.get("duration")
    assert angles_v is not None and times_v is not None
    for v, what in ((angles_v, "angles"), (times_v, "times")):
        if not isinstance(v, ListValue):
            raise _err(f"move: through via points the {what} are a list, e.g. [30, 60, 45] "
                       f"with [1s, 2.5s, 4s], got {_describe(v)}; usage: {usage}", v.span)
    assert isinstance(angles_v, ListValue) and isinstance(times_v, ListValue)
    if not angles_v.items:
        raise _err(f"move: give at least one angle; usage: {usage}", angles_v.span)
    if len(angles_v.items) > MAX_VIA_POINTS:
        raise _err(f"move: {len(angles_v.items)} points; the limit of one move through via "
                   f"points is {MAX_VIA_POINTS}", angles_v.items[MAX_VIA_POINTS].span)
    if len(times_v.items) != len(angles_v.items):
        raise _err(f"move: {len(angles_v.items)} angles and {len(times_v.items)} times; give "
                   f"one time (s after the start) for every angle; usage: {usage}", times_v.span)
    angles: list[float] = []
    for k, item in enumerate(angles_v.items):
        q = _angle(item, f"move: angle {k + 1}")
        _check_limit(q, joint, arm, f"move: angle {k + 1}", item.span)
        angles.append(q)
    times: list[float] = []
    for k, item in enumerate(times_v.items):
        t = _duration(item, f"move: time {k + 1}")
        if times and not t > times[-1]:
            raise _err(f"move: time {k + 1}: {excerpt(item.text)} ({t:g} s) is not after time "
                       f"{k} ({times[-1]:g} s); the times of the points must increase strictly",
                       item.span)
        times.append(t)
    profile = _profile(b, "move")
    if profile not in (None, "cubic", "linear"):
        raise _err(f"move: profile {profile!r} goes straight to one target; through via points "
                   "the profile is cubic (the default) or linear", b.span("profile"))
    return Move(call.span, call.text, joint, angles[-1], times[-1], profile or "cubic",
                tuple(angles[:-1]), tuple(times[:-1]))


def _brake_joints(call: Call, arm: ArmSpec) -> tuple[int, ...]:
    usage = f"{call.name}(joint, ...)"
    b = _bind(call, Signature(variadic="joint"), usage)
    if not b.rest:
        raise _err(f"{call.name}: name at least one passive joint "
                   f"{arm.roles.passive_joints}; usage: {usage}", _end(call))
    joints: list[int] = []
    for arg in b.rest:
        j = _joint(arg.value, arm, f"{call.name}: joint")
        if j not in arm.roles.passive:
            raise _err(f"{call.name}: joint {j + 1} has a motor, not a brake; {call.name} takes "
                       f"the passive joints {arm.roles.passive_joints}", arg.span)
        if j in joints:
            raise _err(f"{call.name}: joint {j + 1} listed twice", arg.span)
        joints.append(j)
    return tuple(joints)


def _build_lock(call: Call, arm: ArmSpec) -> Command:
    return Lock(call.span, call.text, _brake_joints(call, arm))


def _build_unlock(call: Call, arm: ArmSpec) -> Command:
    return Unlock(call.span, call.text, _brake_joints(call, arm))


def _build_wait(call: Call, arm: ArmSpec) -> Command:
    b = _bind(call, Signature(("duration",), 1), "wait(duration)")
    return Wait(call.span, call.text, _duration(b.get("duration"), "wait: duration"))  # type: ignore[arg-type]


MAX_OBJECT_NAME = 64
_USAGE_CONTROLLER = (f"controller(law, element, ...): law {' | '.join(CONTROLLERS)} or a "
                     "plug-in, each written name or name(key=value, ...)")


def _object(v: Value, what: str) -> ObjectItem:
    """A control object: a name, or a call of keyword numbers (``torque_limiter(limit=2)``);
    whether it exists and takes those parameters is the controller's to say."""
    name = v.name if isinstance(v, Word | Call) else ""
    if len(name) > MAX_OBJECT_NAME:
        raise _err(f"{what}: {excerpt(name)!r} is longer than a control object's name may be "
                   f"({MAX_OBJECT_NAME} characters)", v.span)
    if isinstance(v, Word):
        return ObjectItem(v.name)
    if not isinstance(v, Call):
        raise _err(f"{what}: expected a control object's name or name(key=value, ...), got "
                   f"{_describe(v)}; usage: {_USAGE_CONTROLLER}", v.span)
    params: list[tuple[str, ParamValue]] = []
    for arg in v.args:
        if arg.name is None:
            raise _err(f"{what} {v.name}: parameters are given by name (key=value); usage: "
                       f"{_USAGE_CONTROLLER}", arg.span)
        if arg.name in dict(params):
            raise _err(f"{what} {v.name}: parameter {arg.name} given twice", arg.span)
        where = f"{what} {v.name}: {arg.name}"
        val = arg.value
        params.append((arg.name, tuple(_plain(x, where) for x in val.items)
                       if isinstance(val, ListValue) else _plain(val, where)))
    return ObjectItem(v.name, tuple(params))


def _build_controller(call: Call, arm: ArmSpec) -> Command:
    b = _bind(call, Signature(("kind",), 1, variadic="elements"), _USAGE_CONTROLLER)
    law = _object(b.get("kind"), "controller: law")  # type: ignore[arg-type]
    elements = tuple(_object(a.value, "controller: element") for a in b.rest)
    return SetController(call.span, call.text, law.name, law.params, elements or None)


def _build_trajectory(call: Call, arm: ArmSpec) -> Command:
    b = _bind(call, Signature(("kind",), 1), f"trajectory({' | '.join(PROFILES)} | a plug-in)")
    return SetTrajectory(call.span, call.text, _trajectory_name(b.get("kind"), "trajectory"))  # type: ignore[arg-type]


def _gain(v: Value, arm: ArmSpec, what: str) -> GainValue:
    def one(item: Value) -> float:
        x = _plain(item, what)
        if not x > 0:
            raise _err(f"{what}: {excerpt(item.text)} must be > 0", item.span)
        return x

    if isinstance(v, ListValue):
        if len(v.items) != arm.roles.n_a:
            raise _err(f"{what}: {len(v.items)} values; give one number for every controlled "
                       f"joint or a list of n_a = {arm.roles.n_a}", v.span)
        return tuple(one(item) for item in v.items)
    return one(v)


def _build_gains(call: Call, arm: ArmSpec) -> Command:
    usage = "gains(strategy, gamma=, p=, eps=) or gains(strategy, kp=, kd=, ki=)"
    b = _bind(call, Signature(("strategy",) + _VSC_KEYS, 1, _PID_KEYS), usage)
    sv = b.get("strategy")
    assert sv is not None
    if not isinstance(sv, Word) or not STRATEGY_KEY.fullmatch(sv.name):
        raise _err(f"gains: strategy: {excerpt(sv.text)!r}; allowed: A, P, AP, or P1, P2, ... for the "
                   "P phases of a sequence", sv.span)
    strategy, roles = sv.name, arm.roles
    if strategy != "A" and roles.n_p == 0:
        raise _err(f"gains: strategy {strategy} needs passive joints; this arm has none", sv.span)
    if strategy == "AP" and roles.n_a < 2:
        raise _err(f"gains: strategy AP controls passive and active joints together and needs "
                   f"at least 2 actuators; this arm ({roles.label()}) has {roles.n_a}", sv.span)
    given = [k for k in _VSC_KEYS + _PID_KEYS if k in b.values]
    if not given:
        raise _err(f"gains: give at least one gain; usage: {usage}", _end(call))
    if any(k in _VSC_KEYS for k in given) and any(k in _PID_KEYS for k in given):
        raise _err("gains: VSC gains (gamma, p, eps) and PID gains (kp, kd, ki) cannot be "
                   "mixed in one command", b.span(given[-1]))
    values = {k: _gain(b.get(k), arm, f"gains: {k}") for k in given}  # type: ignore[arg-type]
    return SetGains(call.span, call.text, strategy, **values)


def _build_cartesian(call: Call, arm: ArmSpec) -> Command:
    usage = ("cartesian(axis, target, duration[, profile]) or "
             "cartesian(axis, amplitude=, period=, duration=[, center=])")
    b = _bind(call, Signature(("axis", "target", "duration", "profile"), 1,
                              ("amplitude", "period", "center")), usage)
    axis = _word(b.get("axis"), _AXES, "cartesian: axis")  # type: ignore[arg-type]
    if arm.roles.n_a != 1:
        raise _err(f"cartesian: drives one tip coordinate, which needs an arm with one actuator; "
                   f"this arm ({arm.roles.label()}) has n_a = {arm.roles.n_a} and would control "
                   f"{arm.roles.n_a} coordinates", b.span("axis"))
    reach = arm.reach

    def within(v: Value, what: str, extra: float = 0.0) -> float:
        x = _length(v, what)
        if abs(x) + extra > reach + 1e-12:
            raise _err(f"{what}: {x:.6g} m is beyond the arm's reach (|{axis}| <= {reach:.6g} m)",
                       v.span)
        return x

    dv = b.get("duration")
    if dv is None:
        raise _err(f"cartesian: missing duration; usage: {usage}", _end(call))
    duration = _duration(dv, "cartesian: duration")
    if b.get("amplitude") is None:
        for key in ("period", "center"):
            if key in b.values:
                raise _err(f"cartesian: {key} belongs to the sinusoid form (with amplitude=); "
                           f"usage: {usage}", b.span(key))
        tv = b.get("target")
        if tv is None:
            raise _err(f"cartesian: give a target or amplitude= and period=; usage: {usage}",
                       _end(call))
        return Cartesian(call.span, call.text, axis, duration,
                         target=within(tv, "cartesian: target"), profile=_profile(b, "cartesian"))
    for key in ("target", "profile"):
        if key in b.values:
            raise _err(f"cartesian: {key} belongs to the set-point form, not to the sinusoid "
                       f"(amplitude=); usage: {usage}", b.span(key))
    av = b.get("amplitude")
    assert av is not None
    amplitude = within(av, "cartesian: amplitude")
    if not amplitude > 0:
        raise _err(f"cartesian: amplitude: {excerpt(av.text)} must be > 0", av.span)
    pv = b.get("period")
    if pv is None:
        raise _err(f"cartesian: the sinusoid needs period=; usage: {usage}", _end(call))
    period = _duration(pv, "cartesian: period")
    cv = b.get("center")
    center = None if cv is None else within(cv, "cartesian: center", amplitude)
    return Cartesian(call.span, call.text, axis, duration, amplitude=amplitude, period=period,
                     center=center)


def _build_abort(call: Call, arm: ArmSpec) -> Command:
    _bind(call, Signature(), "abort()")
    return Abort(call.span, call.text)


def _children(call: Call, arm: ArmSpec) -> tuple[Command, ...]:
    if not call.args:
        raise _err(f"{call.name}: list at least one command, e.g. {call.name}(wait(1), ...)",
                   _end(call))
    out = []
    for arg in call.args:
        if arg.name is not None:
            raise _err(f"{call.name}: takes commands, not keyword arguments ({arg.name}=)",
                       arg.span)
        if not isinstance(arg.value, Call):
            raise _err(f"{call.name}: takes commands such as move(...), got "
                       f"{_describe(arg.value)}", arg.span)
        out.append(_build(arg.value, arm, nested=True))
    return tuple(out)


def _build_seq(call: Call, arm: ArmSpec) -> Command:
    return Seq(call.span, call.text, _children(call, arm))


def _build_par(call: Call, arm: ArmSpec) -> Command:
    children = _children(call, arm)
    check_parallel(children, arm)
    return Par(call.span, call.text, children)


BUILDERS: dict[str, Builder] = {
    "abort": _build_abort, "cartesian": _build_cartesian, "controller": _build_controller,
    "gains": _build_gains, "lock": _build_lock, "move": _build_move, "par": _build_par,
    "plan": _build_plan, "ptp": _build_ptp, "ptp_xy": _build_ptp_xy, "reset": _build_reset,
    "seq": _build_seq, "tour": _build_tour, "trajectory": _build_trajectory,
    "unlock": _build_unlock, "wait": _build_wait,
}
"""Every command name of the language and its validator."""


def _build(call: Call, arm: ArmSpec, nested: bool) -> Command:
    builder = BUILDERS.get(call.name)
    if builder is None:
        near = difflib.get_close_matches(call.name, list(BUILDERS), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise _err(f"unknown command {excerpt(call.name)!r}{hint}; allowed: {', '.join(sorted(BUILDERS))}",
                   call.name_span)
    if nested and call.name == "abort":
        raise _err("abort() stands alone: it stops what runs and what is queued, so it cannot "
                   "be part of a list", call.span)
    return builder(call, arm)


# ----------------------------------------------------------- conflicts
@dataclass(frozen=True)
class Claims:
    """What a task drives (moves, or whose brake or setting it changes) and what it needs
    held as it is (locked passive joints, the settings a motion uses). Resources are named
    ``"joint 2"``, ``"controller"``, ``"trajectory"``, ``"gains"``."""

    drives: frozenset[str] = frozenset()
    holds: frozenset[str] = frozenset()

    def __or__(self, other: Claims) -> Claims:
        return Claims(self.drives | other.drives, self.holds | other.holds)


def _j(joints: Sequence[int] | range) -> frozenset[str]:
    return frozenset(f"joint {j + 1}" for j in joints)


_SETTINGS = frozenset({"controller", "trajectory", "gains"})


def claims(cmd: Command, arm: ArmSpec) -> Claims:
    """The :class:`Claims` of a command (the union over a list's children)."""
    roles = arm.roles
    if isinstance(cmd, Seq | Par):
        out = Claims()
        for child in cmd.children:
            out = out | claims(child, arm)
        return out
    if isinstance(cmd, Ptp | PtpXy | Plan | Cartesian | Reset):
        return Claims(_j(range(arm.n)), _SETTINGS)
    if isinstance(cmd, Move):
        if cmd.joint in roles.active:
            return Claims(_j([cmd.joint]), _j(roles.passive) | _SETTINGS)
        others = [j for j in roles.passive if j != cmd.joint]
        return Claims(_j([cmd.joint, *roles.active]), _j(others) | _SETTINGS)
    if isinstance(cmd, Lock | Unlock):
        return Claims(_j(cmd.joints))
    if isinstance(cmd, SetController):
        return Claims(frozenset({"controller"}))
    if isinstance(cmd, SetTrajectory):
        return Claims(frozenset({"trajectory"}))
    if isinstance(cmd, SetGains):
        return Claims(frozenset({"gains"}))
    return Claims()


def check_parallel(children: Sequence[Command], arm: ArmSpec) -> None:
    """Refuse parallel branches that drive the same joint or setting, or drive what another
    branch needs held."""
    cl = [claims(c, arm) for c in children]
    for j in range(1, len(children)):
        for i in range(j):
            a, b, ca, cb = children[i], children[j], cl[i], cl[j]
            both = sorted(ca.drives & cb.drives)
            if both:
                raise _err(f"par: branches {i + 1} ({excerpt(a.text)}) and {j + 1} ({excerpt(b.text)}) both "
                           f"drive {', '.join(both)}; run them in sequence (seq(...) or ';')",
                           b.span)
            for x, y, cx, cy, kx, ky in ((a, b, ca, cb, i, j), (b, a, cb, ca, j, i)):
                held = sorted(cx.drives & cy.holds)
                if held:
                    raise _err(f"par: branch {kx + 1} ({excerpt(x.text)}) changes {', '.join(held)}, which "
                               f"branch {ky + 1} ({excerpt(y.text)}) needs held while it runs; run them "
                               "in sequence (seq(...) or ';')", b.span)


# -------------------------------------------------------------- entry
def validate(program: Program, arm: ArmSpec) -> Command:
    """A validated command from a parsed program (several top-level commands: a :class:`Seq`)."""
    calls = program.calls
    if not calls:
        raise CommandError("empty command; write one such as "
                           f"ptp({', '.join(['0'] * arm.n)}) or several separated by ';'", 1, 1)
    if len(calls) == 1:
        return _build(calls[0], arm, nested=False)
    for call in calls:
        if call.name == "abort":
            raise _err("abort() stands alone: send it as its own command", call.span)
    return Seq(program.span, program.text, tuple(_build(c, arm, nested=True) for c in calls))


def compile_command(text: str, arm: ArmSpec, definitions: Definitions | None = None) -> Command:
    """Parse a command text, expand the user's ``definitions`` (:mod:`.definitions`) and
    validate the result for ``arm``; :class:`CommandError` on any problem."""
    program = parse(text)
    if definitions is not None:
        program = definitions.expand(program)
    return validate(program, arm)

