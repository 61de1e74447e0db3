"""Converters between numpy arrays (the core's currency) and the graph's messages.

Every ``*_to_msg`` takes arrays in SI units and radians plus a stamp -- a
``builtin_interfaces/Time`` (``node.get_clock().now().to_msg()``,
:func:`stamp_from_seconds`) or integer nanoseconds, written into the message's own header
stamp without a new Time object -- and optionally a message to fill in place (hot loops
reuse one message per publisher: rclpy serialises on ``publish``, and the nodes' local bus
delivers a message before its producer's next cycle, so reuse is safe). Every ``msg_to_*``
returns a NamedTuple of fresh float64 arrays (never views into the message) with the
stamp as seconds, ``t``, and raises
:class:`~uarm_msgs_py.errors.MessageError` when a message does not follow the layout of
:data:`uarm_msgs_py.names.TOPICS` (wrong names, wrong lengths, non-integral counts...).
Joint order on the wire is ``joint1..jointN``; messages with the same names in another
order are reordered, unknown names are refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from typing import Any, NamedTuple, TypeAlias

import numpy as np
from builtin_interfaces.msg import Duration, Time
from numpy.typing import ArrayLike, NDArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import Mode, parse_mode
from uarm_msgs_py.names import CARTESIAN_NAMES, COUPLING_NAME, joint_names
from uarm_msgs_py.status import StatusEvent, parse_status
from uarm_msgs_py.trajectory_goal import Goal, GoalStatus, parse_goal, parse_goal_status

Array = NDArray[np.float64]
_NS = 1_000_000_000


# ------------------------------------------------------------------------ stamps
def stamp_from_seconds(t: float) -> Time:
    """A ``Time`` from seconds (t >= 0), rounded to the nanosecond."""
    if not (math.isfinite(t) and t >= 0):
        raise MessageError(f"stamp: {t!r} s; must be a finite time >= 0")
    return stamp_from_ns(round(t * _NS))


def stamp_from_ns(ns: int) -> Time:
    """A ``Time`` from integer nanoseconds (>= 0)."""
    if ns < 0:
        raise MessageError(f"stamp: {ns} ns; must be >= 0")
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * _NS + stamp.nanosec


# ------------------------------------------------------------------ helpers
def _vector(x: ArrayLike, n: int, what: str) -> list[float]:
    v = np.asarray(x, dtype=float)
    if v.shape != (n,):
        raise MessageError(f"{what}: expected {n} values (one per joint), got shape {v.shape}")
    return v.tolist()


@cache
def _name_list(n: int) -> list[str]:
    """joint1..jointN as a list: what a message's ``name`` holds (compared, never handed out)."""
    return list(joint_names(n))


def _order(names: Sequence[str], n: int, what: str) -> NDArray[np.intp] | None:
    """None when ``names`` is joint1..jointN in order, else the index array to reorder."""
    if names == _name_list(n):             # a list (every message's): no tuple made
        return None
    expected = joint_names(n)
    got = tuple(names)
    if got == expected:
        return None
    if len(got) != n or set(got) != set(expected):
        raise MessageError(f"{what}: joint names {list(got)}; expected {n} joints "
                           f"{list(expected)} (any order)")
    where = {name: i for i, name in enumerate(got)}
    return np.array([where[name] for name in expected], dtype=np.intp)


def _field(values: Sequence[float], n: int, order: NDArray[np.intp] | None, what: str) -> Array:
    a = np.array(values, dtype=float)
    if a.shape != (n,):
        raise MessageError(f"{what}: {a.size} values for {n} joints; expected one per joint")
    return a if order is None else a[order]


Stamp: TypeAlias = Time | int
"""A stamp given to a converter: a Time, or integer nanoseconds (>= 0)."""


def _set_stamp(header: Any, stamp: Stamp) -> None:
    if isinstance(stamp, int):
        if stamp < 0:
            raise MessageError(f"stamp: {stamp} ns; must be >= 0")
        t = header.stamp
        t.sec, t.nanosec = divmod(stamp, _NS)
    else:
        header.stamp = stamp


def _fill_joint_state(msg: JointState | None, stamp: Stamp, n: int) -> JointState:
    if msg is None:
        msg = JointState()
    _set_stamp(msg.header, stamp)
    names = _name_list(n)
    if msg.name != names:
        msg.name = list(names)
    return msg


def _stacked(fields: tuple[Sequence[float], ...], n: int) -> Array | None:
    """The fields of a message as one fresh (len(fields), n) float64 array (one numpy call
    instead of one per field), or None when they do not all hold n numbers (the caller
    then names what is wrong field by field)."""
    try:
        a = np.array(fields, dtype=float)
    except (ValueError, TypeError):
        return None
    return a if a.shape == (len(fields), n) else None


# ------------------------------------------------------------- joint states
class JointStateArrays(NamedTuple):
    """``/uarm/joint_states`` (and ``/uarm/plant/true_state``): t s, q rad, qd rad/s, tau N m."""

    t: float
    q: Array
    qd: Array
    tau: Array


def joint_state_to_msg(q: ArrayLike, qd: ArrayLike, tau: ArrayLike, stamp: Stamp,
                       msg: JointState | None = None) -> JointState:
    """q (rad), qd (rad/s), tau (N m; 0 for passive joints) -> JointState, joint1..jointN."""
    n = int(np.size(q))
    pos, vel, eff = _vector(q, n, "q"), _vector(qd, n, "qd"), _vector(tau, n, "tau")
    msg = _fill_joint_state(msg, stamp, n)
    msg.position, msg.velocity, msg.effort = pos, vel, eff
    return msg


def msg_to_joint_state(msg: JointState, n: int) -> JointStateArrays:
    """JointState of an ``n``-joint arm -> (t, q, qd, tau)."""
    order = _order(msg.name, n, "joint state")
    a = _stacked((msg.position, msg.velocity, msg.effort), n)
    if a is None:
        return JointStateArrays(stamp_to_seconds(msg.header.stamp),
                                _field(msg.position, n, order, "joint state position"),
                                _field(msg.velocity, n, order, "joint state velocity"),
                                _field(msg.effort, n, order, "joint state effort"))
    if order is not None:
        a = a[:, order]
    return JointStateArrays(stamp_to_seconds(msg.header.stamp), a[0], a[1], a[2])


# ----------------------------------------------------------------- counts
class CountsArrays(NamedTuple):
    """``/uarm/plant/encoder_counts``: t s, the integer counts per joint and, when the
    hardware reports it, the torque its motors applied over the last step (N m per joint,
    0 for passive joints; None when the message has no effort)."""

    t: float
    counts: NDArray[np.int64]
    tau: Array | None = None


_EXACT = 2**53


def counts_to_msg(counts: ArrayLike, stamp: Stamp, msg: JointState | None = None,
                  tau: ArrayLike | None = None) -> JointState:
    """Integer encoder counts -> JointState whose position holds the counts (float64);
    ``tau``: the applied torque per joint (N m) into effort (empty without it)."""
    c = np.asarray(counts)
    if c.ndim != 1 or c.dtype.kind not in "iu":
        raise MessageError(f"counts: expected a 1-D integer array, got {c.dtype} shape {c.shape}")
    values = c.tolist()
    if values and (max(values) > _EXACT or min(values) < -_EXACT):
        raise MessageError("counts: beyond 2**53, not exact in float64")
    msg = _fill_joint_state(msg, stamp, c.size)
    msg.position = [float(v) for v in values]
    if len(msg.velocity):
        msg.velocity = []
    msg.effort = [] if tau is None else _vector(tau, c.size, "tau")
    return msg


def msg_to_counts(msg: JointState, n: int) -> CountsArrays:
    order = _order(msg.name, n, "encoder counts")
    with_tau = len(msg.effort) > 0
    a = _stacked((msg.position, msg.effort) if with_tau else (msg.position,), n)
    if a is None:
        pos = _field(msg.position, n, order, "encoder counts position")
        tau = _field(msg.effort, n, order, "encoder counts effort") if with_tau else None
    else:
        if order is not None:
            a = a[:, order]
        pos, tau = a[0], (a[1] if with_tau else None)
    counts = np.rint(pos)
    if not np.array_equal(counts, pos):
        raise MessageError(f"encoder counts: {pos.tolist()} are not whole counts")
    return CountsArrays(stamp_to_seconds(msg.header.stamp), counts.astype(np.int64), tau)


# -------------------------------------------------------------- actuation
class ActuationArrays(NamedTuple):
    """``/uarm/{controller,actuator}/actuation``: t s, tau N m per joint, brakes engaged."""

    t: float
    tau: Array
    brakes: NDArray[np.bool_]


def actuation_to_msg(tau: ArrayLike, brakes: ArrayLike, stamp: Stamp,
                     msg: JointState | None = None) -> JointState:
    """Motor torques (n,) N m and brake commands (n,) bool (True = engage) -> JointState:
    effort = torque, position = 1.0 / 0.0 brake command (not an angle)."""
    n = int(np.size(tau))
    eff = _vector(tau, n, "tau")
    b = np.asarray(brakes)
    if b.shape != (n,):
        raise MessageError(f"brakes: expected {n} flags (one per joint), got shape {b.shape}")
    flags = b.tolist()
    if b.dtype != np.bool_ and not all(f in (0, 1) for f in flags):
        raise MessageError(f"brakes: {flags}; each flag must be True/False (or 1/0)")
    msg = _fill_joint_state(msg, stamp, n)
    msg.effort = eff
    msg.position = [1.0 if f else 0.0 for f in flags]
    if len(msg.velocity):
        msg.velocity = []
    return msg


_BRAKE_VALUES = frozenset((0.0, 1.0))


def msg_to_actuation(msg: JointState, n: int) -> ActuationArrays:
    order = _order(msg.name, n, "actuation")
    a = _stacked((msg.effort, msg.position), n)
    if a is None:
        tau = _field(msg.effort, n, order, "actuation effort")
        b = _field(msg.position, n, order, "actuation position (brake command)")
    else:
        if order is not None:
            a = a[:, order]
        tau, b = a[0], a[1]
    if not _BRAKE_VALUES.issuperset(b.tolist()):     # a set test: cheaper than numpy at n ~ 3
        raise MessageError(f"actuation brakes: {b.tolist()}; each must be 1.0 (engage) or 0.0")
    return ActuationArrays(stamp_to_seconds(msg.header.stamp), tau, b == 1.0)


# -------------------------------------------------------------- reference
class ReferenceArrays(NamedTuple):
    """``/uarm/trajectory/reference``: t s; names of the controlled coordinates; q, qd, qdd
    (rad, rad/s, rad/s^2 for joints; m, m/s, m/s^2 for ``x``/``y``)."""

    t: float
    names: tuple[str, ...]
    q: Array
    qd: Array
    qdd: Array


def controlled_names(joints: Sequence[int]) -> tuple[str, ...]:
    """Names of 0-based controlled joints (``(1,) -> ("joint2",)``)."""
    return tuple(f"joint{j + 1}" for j in joints)


def names_to_joints(names: Sequence[str]) -> tuple[int, ...]:
    """0-based joints from ``jointK`` names; MessageError for anything else."""
    out = []
    for name in names:
        if not (name.startswith("joint") and name[5:].isdigit() and int(name[5:]) >= 1):
            raise MessageError(f"reference: {name!r} is not a joint name (joint1, joint2, ...)")
        out.append(int(name[5:]) - 1)
    return tuple(out)


def _check_reference_names(names: Sequence[str]) -> None:
    if not names:
        raise MessageError("reference: no controlled coordinate named")
    if len(set(names)) != len(names):
        raise MessageError(f"reference: {list(names)} names a coordinate twice")
    cart = [nm for nm in names if nm in CARTESIAN_NAMES]
    if cart and len(cart) != len(names):
        raise MessageError(f"reference: {list(names)} mixes joints and Cartesian coordinates")
    if not cart:
        names_to_joints(names)


def reference_to_msg(names: Sequence[str], q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                     stamp: Stamp, msg: JointTrajectory | None = None) -> JointTrajectory:
    """The reference of the controlled coordinates as a one-point JointTrajectory."""
    _check_reference_names(names)
    k = len(names)
    pos, vel, acc = _vector(q, k, "q_d"), _vector(qd, k, "qd_d"), _vector(qdd, k, "qdd_d")
    if msg is None:
        msg = JointTrajectory()
    _set_stamp(msg.header, stamp)
    if tuple(msg.joint_names) != tuple(names):
        msg.joint_names = list(names)
    if len(msg.points) != 1:
        msg.points = [JointTrajectoryPoint(time_from_start=Duration())]
    point = msg.points[0]
    point.positions, point.velocities, point.accelerations = pos, vel, acc
    return msg


def msg_to_reference(msg: JointTrajectory) -> ReferenceArrays:
    names = tuple(msg.joint_names)
    _check_reference_names(names)
    if len(msg.points) != 1:
        raise MessageError(f"reference: {len(msg.points)} points; expected exactly one")
    p, k = msg.points[0], len(names)
    fields = []
    for what, values in (("positions", p.positions), ("velocities", p.velocities),
                         ("accelerations", p.accelerations)):
        a = np.array(values, dtype=float)
        if a.shape != (k,):
            raise MessageError(f"reference {what}: {a.size} values for {k} coordinates")
        fields.append(a)
    return ReferenceArrays(stamp_to_seconds(msg.header.stamp), names, *fields)


# --------------------------------------------------------------- coupling
class CouplingValue(NamedTuple):
    """``/uarm/controller/coupling``: t s and rho_tau (3.37), dimensionless (NaN: none)."""

    t: float
    rho_tau: float


def coupling_to_msg(rho_tau: float, stamp: Stamp, msg: JointState | None = None) -> JointState:
    if msg is None:
        msg = JointState()
    _set_stamp(msg.header, stamp)
    if tuple(msg.name) != (COUPLING_NAME,):
        msg.name = [COUPLING_NAME]
    msg.position = [float(rho_tau)]
    msg.velocity, msg.effort = [], []
    return msg


def msg_to_coupling(msg: JointState) -> CouplingValue:
    if tuple(msg.name) != (COUPLING_NAME,) or len(msg.position) != 1:
        raise MessageError(f"coupling: name {list(msg.name)} with {len(msg.position)} values; "
                           f"expected name ['{COUPLING_NAME}'] and one position")
    return CouplingValue(stamp_to_seconds(msg.header.stamp), float(msg.position[0]))


# ----------------------------------------------------------- text topics
def command_to_msg(text: str) -> String:
    if not isinstance(text, str):
        raise MessageError(f"command: {text!r} is not a string")
    return String(data=text)


def status_to_msg(event: StatusEvent) -> String:
    return String(data=event.to_json())


def msg_to_status(msg: String) -> StatusEvent:
    return parse_status(msg.data)


def mode_to_msg(mode: Mode) -> String:
    return String(data=mode.to_json())


def msg_to_mode(msg: String) -> Mode:
    return parse_mode(msg.data)


def goal_to_msg(goal: Goal) -> String:
    return String(data=goal.to_json())


def msg_to_goal(msg: String) -> Goal:
    return parse_goal(msg.data)


def goal_status_to_msg(status: GoalStatus) -> String:
    return String(data=status.to_json())


def msg_to_goal_status(msg: String) -> GoalStatus:
    return parse_goal_status(msg.data)


def description_to_msg(urdf: str) -> String:
    return String(data=urdf)


def clock_to_msg(stamp: Time, msg: Clock | None = None) -> Clock:
    if msg is None:
        msg = Clock()
    msg.clock = stamp
    return msg

