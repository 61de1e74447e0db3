"""Validated commands: what the executor runs. SI units, radians and 0-based joints inside.

Each command keeps where it was written (``span``) and its source text (``text``), so a
status can name the sub-task (:attr:`Command.label`, e.g. ``"1:10 move(2, 45, 2)"``).
Build them with :func:`uarm_ros.sequencing.validate.compile_command`, not by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

from uarm_msgs_py.mode import ObjectItem, ParamValue
from uarm_ros.sequencing.syntax import Span


@dataclass(frozen=True)
class Command:
    span: Span
    text: str

    @property
    def label(self) -> str:
        """``"line:column text"``: the sub-task name used in status events."""
        return f"{self.span} {self.text}"


@dataclass(frozen=True)
class Seq(Command):
    """``seq(a(), b())`` or ``a(); b()``: run the children in order (section 4.8.2)."""

    children: tuple[Command, ...]


@dataclass(frozen=True)
class Par(Command):
    """``par(a(), b())``: run the children together; fails when one fails, stopping the others."""

    children: tuple[Command, ...]


@dataclass(frozen=True)
class Ptp(Command):
    """``ptp(q1, ..., qn[, sequence=[...]])``: the whole sequential point-to-point motion to
    ``target`` (rad) (sections 4.1, 4.6). ``sequence``: 0-based joints in the order they are
    brought to their set-points (passive first, then active); None = the optimal sequence."""

    target: tuple[float, ...]
    sequence: tuple[int, ...] | None


@dataclass(frozen=True)
class PtpXy(Command):
    """``ptp_xy(x, y[, sequence=[...]])``: a ptp to the configuration that puts the tip at
    ``point`` (m), by the inverse kinematics of :mod:`uarm_ros.model.inverse_kinematics` from
    the configuration measured when the motion starts (issue 14); guarded as a ptp.
    ``tour(name)`` is a :class:`Seq` of these, one per point of the tour file."""

    point: tuple[float, float]
    sequence: tuple[int, ...] | None


@dataclass(frozen=True)
class Move(Command):
    """``move(joint, angle, duration[, profile])``: one joint (0-based) to ``target`` rad along a
    ``duration`` s reference; a passive joint is driven through the coupling (P or AP).

    ``move(joint, [a1, ..., ak], [t1, ..., tk][, profile])``: through the via points ``via``
    (rad) at ``via_times`` (s after the start) to ``target`` = ak at ``duration`` = tk, along
    the cubic spline follower (section 4.8.2; zero velocity at both ends) or ``linear``."""

    joint: int
    target: float
    duration: float
    profile: str | None        # None: the trajectory object selected now
    via: tuple[float, ...] = ()
    via_times: tuple[float, ...] = ()


@dataclass(frozen=True)
class Lock(Command):
    """``lock(j, ...)``: engage the brakes of passive joints (0-based)."""

    joints: tuple[int, ...]


@dataclass(frozen=True)
class Unlock(Command):
    """``unlock(j, ...)``: release the brakes of passive joints (0-based)."""

    joints: tuple[int, ...]


@dataclass(frozen=True)
class Wait(Command):
    """``wait(duration)``: succeed after ``duration`` s of the executor's clock."""

    duration: float


@dataclass(frozen=True)
class SetController(Command):
    """``controller(law, element, ...)``: the control law used from now on (section 4.8.2;
    vsc, pid or a plug-in) with its ``params``, and when given the chain ``elements`` after
    it (None: the ones in force), each ``name`` or ``name(key=value, ...)``."""

    kind: str
    params: tuple[tuple[str, ParamValue], ...] = ()
    elements: tuple[ObjectItem, ...] | None = None

    def describe(self) -> str:
        law = ObjectItem(self.kind, self.params).text()
        return law if self.elements is None else ", ".join([law, *(e.text() for e in
                                                                     self.elements)])


GainValue = float | tuple[float, ...]
"""A gain: a scalar applies to every controlled joint, a tuple gives one per controlled joint
(n_a values, in the motion's controlled order), as in the gains files of uarm_ros.control."""


@dataclass(frozen=True)
class SetGains(Command):
    """``gains(strategy, gamma=, p=, eps=)`` (VSC, (4.38)-(4.41); gamma 1/s, p rad/s^2,
    eps rad/s as in Table 4.4) or ``gains(strategy, kp=, kd=, ki=)`` (PID, (4.9)) for one
    strategy key (A, P, AP, or P1, P2, ... for the phases of a sequence, Table 4.11).
    None = unchanged."""

    strategy: str
    gamma: GainValue | None = None
    p: GainValue | None = None
    eps: GainValue | None = None
    kp: GainValue | None = None
    kd: GainValue | None = None
    ki: GainValue | None = None

    @property
    def values(self) -> dict[str, GainValue]:
        """The gains given, by name."""
        return {k: v for k in ("gamma", "p", "eps", "kp", "kd", "ki")
                if (v := getattr(self, k)) is not None}


@dataclass(frozen=True)
class SetTrajectory(Command):
    """``trajectory(setpoint|linear|cubic|quintic)``: the trajectory object used from now on."""

    kind: str


@dataclass(frozen=True)
class Cartesian(Command):
    """``cartesian(...)``: the tip's ``axis`` coordinate (x or y, m) under the Cartesian
    control of section 4.7, (4.46)-(4.48), for ``duration`` s. Either a set-point form
    (``target`` m, reached along a ``profile`` reference) or a sinusoid form
    (``amplitude`` m, ``period`` s, about ``center`` m or the coordinate's value at the
    start when None; Example 4.5)."""

    axis: str
    duration: float
    target: float | None = None
    profile: str | None = None
    amplitude: float | None = None
    period: float | None = None
    center: float | None = None

    @property
    def sinusoid(self) -> bool:
        return self.amplitude is not None


@dataclass(frozen=True)
class Plan(Command):
    """``plan(q1, ..., qn)``: plan among obstacles from the current configuration to
    ``target`` (rad) and execute the plan (chapter 5)."""

    target: tuple[float, ...]


@dataclass(frozen=True)
class Reset(Command):
    """``reset(q1, ..., qn)``: simulation only: put the simulated arm at ``target`` (rad), at
    rest, every brake engaged (the recovery after a power cut)."""

    target: tuple[float, ...]


@dataclass(frozen=True)
class Abort(Command):
    """``abort()``: stop what runs and what is queued; hold the arm on its brakes."""


MOTIONS = (Ptp, Move, Cartesian, Plan, Reset)
"""Commands that move the arm."""
SETTINGS = (SetController, SetGains, SetTrajectory)
"""Commands that change what later motions use."""
