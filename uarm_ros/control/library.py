"""The library of control objects (section 4.8.2): control laws, chain elements after the law
(limiters, filters) and trajectory objects, found by name: the built-ins and every Python
entry point of the groups below, so a user's package adds one with two lines of its
``pyproject.toml`` and nothing else::

    [project.entry-points."uarm_ros.control_laws"]
    mylaw = "mylaw.law:MyLaw"

Groups (:data:`GROUPS`) and what their classes are built with (``python -m uarm_ros.new``
writes a skeleton of each):

- ``uarm_ros.control_laws``: ``cls(n, **params)`` -> a :class:`~uarm_ros.control.laws.ControlLaw`
  for n controlled coordinates (one per motion). The built-ins ``vsc`` and ``pid`` take their
  gains per strategy from the gains files (:mod:`uarm_ros.control.gains`) instead.
- ``uarm_ros.chain``: ``cls(n, **params)`` -> a :class:`~uarm_ros.control.laws.ChainElement`
  on the n_a active joints' torques (the built-in ``torque_limiter``, a
  :class:`~uarm_ros.control.laws.TorqueLimiter`, reports the cycles it limits).
- ``uarm_ros.trajectories``: ``cls(times, points, **params)`` -> a
  :class:`~uarm_ros.control.trajectories.Trajectory` through ``points`` (rows) at ``times``.

A class declares its parameters in ``PARAMS``, a tuple of :class:`Param` (name, default,
unit, range); per-coordinate parameters take one value or one per coordinate and reach the
constructor as arrays of n. Every refusal (an unknown name, an unknown or out-of-range
parameter, an object that raises when built or in its first update) is a
:class:`LibraryError` saying what was wrong and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uarm_msgs_py.mode import CONTROLLERS, ObjectItem, ParamValue
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import GainSet, GainsTable
from uarm_ros.control.laws import ChainElement, ControlLaw, TorqueLimiter
from uarm_ros.control.trajectories import (
    CubicSplineTrajectory,
    LinearInterpolation,
    QuinticTrajectory,
    Reference,
    SetPoint,
    Trajectory,
)
from uarm_ros.model import Motion, Strategy

Array = NDArray[np.float64]
Element = ChainElement | TorqueLimiter

GROUPS = {"control_laws": "uarm_ros.control_laws", "chain": "uarm_ros.chain",
          "trajectories": "uarm_ros.trajectories"}
"""The library's kinds of object -> the entry-point group that adds to it."""
_WORD = {"control_laws": "control law", "chain": "chain element",
         "trajectories": "trajectory object"}


class LibraryError(ControlError):
    """A control object is refused: the message names it and says what is allowed."""


@dataclass(frozen=True)
class Param:
    """One declared parameter: ``default`` (a number, or one per coordinate), ``unit``, the
    inclusive range [lo, hi] (``lo_open``: lo itself excluded), ``doc``; ``per_coordinate``:
    one value for all or one per coordinate (an array of n reaches the constructor), else
    one number."""

    name: str
    default: float | tuple[float, ...]
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    doc: str = ""
    per_coordinate: bool = True

    def allowed(self) -> str:
        lo = "(" if self.lo_open else "["
        return f"{lo}{self.lo:g}, {self.hi:g}]{' ' + self.unit if self.unit else ''}"

    def value(self, raw: ParamValue, n: int, where: str) -> Array | float:
        """``raw`` checked against the range (and n): an array of n, or a float."""
        v = np.atleast_1d(np.asarray(raw, dtype=float))
        if v.ndim != 1 or (v.size not in (1, n) if self.per_coordinate else v.size != 1):
            count = f"one value or {n} (one per coordinate)" if self.per_coordinate else "one value"
            raise LibraryError(f"{where}: {v.size} values; give {count}")
        bad = [float(x) for x in v if not (math.isfinite(x) or abs(x) == self.hi == math.inf)
               or x > self.hi or x < self.lo or (self.lo_open and x == self.lo)]
        if bad:
            raise LibraryError(f"{where}: {bad[0]:g}{' ' + self.unit if self.unit else ''} is "
                               f"out of range; allowed {self.allowed()}")
        if not self.per_coordinate:
            return float(v[0])
        out = np.broadcast_to(v, (n,)).copy()
        out.setflags(write=False)
        return out


@dataclass(frozen=True)
class ObjectSpec:
    """A control object of the library: ``factory`` (a class), its ``params``, where it
    comes from (``origin``: "built-in" or the entry point), its first doc line; ``gains``:
    the law's gains come from the gains files (vsc, pid)."""

    group: str
    name: str
    factory: Callable[..., Any]
    params: tuple[Param, ...] = ()
    origin: str = "built-in"
    doc: str = ""
    gains: bool = False

    def values(self, item: ObjectItem, n: int) -> dict[str, Any]:
        """The constructor's keyword arguments: ``item``'s parameters checked, over the
        declared defaults."""
        declared = {p.name: p for p in self.params}
        given = dict(item.params)
        unknown = sorted(set(given) - set(declared))
        if unknown:
            allowed = ", ".join(f"{p.name} ({p.allowed()})" for p in self.params) or "none"
            raise LibraryError(f"{self.name}: unknown parameter(s) {unknown}; it takes {allowed}")
        return {p.name: p.value(given.get(p.name, p.default), n, f"{self.name}: {p.name}")
                for p in self.params}


def _params_of(factory: Any) -> tuple[Param, ...]:
    params = getattr(factory, "PARAMS", ())
    if not isinstance(params, tuple) or not all(isinstance(p, Param) for p in params):
        raise LibraryError(f"{factory!r}: PARAMS must be a tuple of "
                           "uarm_ros.control.library.Param")
    return params


def _doc(factory: Any) -> str:
    return ((getattr(factory, "__doc__", None) or "").strip().splitlines() or [""])[0]


EntryPoints = Callable[[str], Iterable[metadata.EntryPoint]]


def installed_entry_points(group: str) -> Iterable[metadata.EntryPoint]:
    """The entry points of ``group`` in the installed distributions (read afresh)."""
    return metadata.entry_points(group=group)


class Library:
    """Control objects by kind ("control_laws", "chain", "trajectories") and name: the
    built-ins (registered with :meth:`register`) and the entry points of :data:`GROUPS`
    (``entry_points``: the lookup, :func:`installed_entry_points` by default; read at every
    :meth:`names` and for a name not found yet, so a package installed after the start is
    seen; a plug-in once loaded is kept)."""

    def __init__(self, entry_points: EntryPoints | None = None) -> None:
        self._entry_points = entry_points
        self._builtins: dict[str, dict[str, ObjectSpec]] = {k: {} for k in GROUPS}
        self._loaded: dict[tuple[str, str], ObjectSpec] = {}
        _register_builtins(self)

    def register(self, kind: str, name: str, factory: Callable[..., Any], *,
                 params: tuple[Param, ...] | None = None, gains: bool = False) -> None:
        """A built-in object (``params``: its declared parameters, else its ``PARAMS``)."""
        self._builtins[kind][name] = ObjectSpec(
            kind, name, factory, _params_of(factory) if params is None else params,
            doc=_doc(factory), gains=gains)

    def _points(self, kind: str) -> dict[str, metadata.EntryPoint]:
        if kind not in GROUPS:
            raise LibraryError(f"kind {kind!r}; allowed: {', '.join(GROUPS)}")
        find = self._entry_points or installed_entry_points
        return {ep.name: ep for ep in find(GROUPS[kind])}

    def names(self, kind: str) -> list[str]:
        """Every name of ``kind``: the built-ins, then the plug-ins, sorted."""
        plug = sorted(set(self._points(kind)) - set(self._builtins[kind]))
        return [*self._builtins[kind], *plug]

    def spec(self, kind: str, name: str) -> ObjectSpec:
        """The object ``name`` of ``kind``; LibraryError listing the names known."""
        hit = self._builtins[kind].get(name) if kind in self._builtins else None
        hit = hit if hit is not None else self._loaded.get((kind, name))
        if hit is not None:                  # a plug-in is loaded once, then kept
            return hit
        ep = self._points(kind).get(name)
        if ep is None:
            raise LibraryError(f"{name}: no {_WORD[kind]} of that name; known: "
                               f"{', '.join(self.names(kind))} (plug-ins: entry points of "
                               f"group {GROUPS[kind]!r})")
        try:
            factory = ep.load()
        except Exception as exc:  # noqa: BLE001 - a user's package: any error is a refusal
            raise LibraryError(f"{name}: its entry point {ep.value!r} does not load: "
                               f"{type(exc).__name__}: {exc}") from None
        spec = self._loaded[(kind, name)] = ObjectSpec(
            kind, name, factory, _params_of(factory), f"entry point {ep.value}", _doc(factory))
        return spec

    def build(self, kind: str, item: ObjectItem, n: int, *args: Any) -> Any:
        """``item`` of ``kind`` made for ``n`` coordinates (``args`` first: a trajectory's
        times and points); LibraryError for a bad name or parameter, or when it raises."""
        spec = self.spec(kind, item.name)
        values = spec.values(item, n)
        try:
            return spec.factory(*args, **values) if kind == "trajectories" else \
                spec.factory(n, **values)
        except Exception as exc:  # noqa: BLE001 - any error of a user's object is a refusal
            if spec.origin == "built-in":        # its own errors say what was wrong
                raise LibraryError(f"{item.text()}: {exc}") from None
            raise LibraryError(f"{item.text()}: refused when built: "
                               f"{type(exc).__name__}: {exc}") from None

    # ------------------------------------------------------------ what the controller uses
    def check_chain(self, law: ObjectItem, elements: Sequence[ObjectItem], n_a: int) -> None:
        """Every name and parameter of a chain (the law, then the elements after it) known and
        in range (LibraryError, ValueError); nothing is built."""
        self.spec("control_laws", law.name).values(law, _width(law))
        for item in elements:
            self.spec("chain", item.name).values(item, n_a)

    def law_source(self, item: ObjectItem, gains: GainsTable | None = None) -> GainSet:
        """The laws of ``item`` for every motion: the gains table's for vsc and pid (which
        take no parameters here; ``gains`` required), else a :class:`PluginLaws` of the
        plug-in."""
        spec = self.spec("control_laws", item.name)
        if spec.gains:
            if item.params:
                raise LibraryError(f"{item.name}: takes its gains from the gains files; set "
                                   "them with gains(strategy, ...) instead of parameters")
            if gains is None:
                raise LibraryError(f"{item.name}: its gains come from a gains table; none given")
            try:
                return gains.gain_set(item.name)
            except GainsError as exc:
                raise LibraryError(str(exc)) from None
        spec.values(item, _width(item))            # names and ranges checked now
        return PluginLaws({}, source=f"control law {item.text()} ({spec.origin})",
                          description=spec.doc, make=lambda n: self._law(item, n))

    def _law(self, item: ObjectItem, n: int) -> ControlLaw:
        law = self.build("control_laws", item, n)
        if not isinstance(law, ControlLaw) or law.n != n:
            raise LibraryError(f"{item.text()}: built {law!r}, not a control law of {n} "
                               "coordinates (attributes n, surface; update(t, q_c, qd_c, "
                               "ref), reset())")
        return law

    def elements(self, items: Sequence[ObjectItem], n_a: int) -> tuple[Element, ...]:
        """The chain elements of ``items`` for n_a active joints."""
        out: list[Element] = []
        for item in items:
            el = self.build("chain", item, n_a)
            if not isinstance(el, ChainElement | TorqueLimiter):
                raise LibraryError(f"{item.text()}: built {el!r}, not a chain element "
                                   "(update(t, tau_a) -> tau_a, reset())")
            if isinstance(el, TorqueLimiter):
                el.check(n_a)
            out.append(el)
        return tuple(out)

    def trajectory_item(self, text: str) -> ObjectItem:
        """The trajectory object written ``text`` (``name`` or ``name(key=value, ...)``: a
        goal's profile, ``trajectory(...)``, the trajectory node's ``profile``), its name known
        and its parameters in range (LibraryError); nothing is built."""
        from uarm_msgs_py.errors import MessageError
        from uarm_msgs_py.mode import parse_object

        try:
            item = parse_object(text)
        except MessageError as exc:
            raise LibraryError(str(exc)) from None
        self.spec("trajectories", item.name).values(item, _width(item))
        return item

    def trajectory(self, item: ObjectItem, times: Sequence[float], points: Any) -> Trajectory:
        """The trajectory object ``item`` through ``points`` at ``times``."""
        pts = np.asarray(points, dtype=float)
        traj = self.build("trajectories", item, pts.shape[-1] if pts.ndim == 2 else 0,
                          times, pts)
        if not isinstance(traj, Trajectory):
            raise LibraryError(f"{item.text()}: built {traj!r}, not a trajectory (dim, "
                               "t_start, t_end, sample(t))")
        return traj


@dataclass(frozen=True)
class PluginLaws(GainSet):
    """A plug-in law as the goals take their laws: ``law(motion)`` builds a fresh one for
    the motion's controlled joints (the same for every strategy; no gains entries)."""

    make: Callable[[int], ControlLaw] = field(default=lambda n: None, repr=False)  # type: ignore[assignment]

    def key(self, strategy: Strategy | str, phase: int | None = None) -> str:
        return Strategy(strategy).value

    def gains_for(self, strategy: Strategy | str, phase: int | None = None) -> Any:
        raise GainsError(f"{self.source}: a plug-in law has no gains entries")

    def law(self, motion: Motion, phase: int | None = None) -> ControlLaw:
        return self.make(motion.roles.n_a)


class Chain:
    """The controller's elements after the law, applied in order every cycle (a
    :class:`~uarm_ros.control.laws.TorqueStage`). One object for the controller's life:
    :meth:`replace` swaps the elements in one assignment (the next cycle uses them), so
    every controller holding it sees the switch. ``count``: cycles in which a limiter cut."""

    def __init__(self, elements: Sequence[Element] = (),
                 items: Sequence[ObjectItem] = ()) -> None:
        self.elements = tuple(elements)
        self.items = tuple(items)
        self.count = 0

    def replace(self, elements: Sequence[Element],
                items: Sequence[ObjectItem]) -> None:
        for el in elements:
            el.reset()
        self.elements, self.items = tuple(elements), tuple(items)

    def check(self, n_a: int) -> None:
        for el in self.elements:
            if isinstance(el, TorqueLimiter):
                el.check(n_a)

    def torque_limit(self, n_a: int) -> Array | None:
        """(n_a,) N m: the most torque the chain's torque limiters let through at each active
        joint (the smallest of them), or None without one."""
        lims = [np.broadcast_to(el.limits, (n_a,)) for el in self.elements
                if isinstance(el, TorqueLimiter)]
        return np.min(np.stack(lims), axis=0) if lims else None

    def limit(self, tau_a: Array, joints: Sequence[int], t: float = math.nan
              ) -> tuple[Array, tuple[int, ...]]:
        limited: tuple[int, ...] = ()
        for el in self.elements:
            if isinstance(el, TorqueLimiter):
                tau_a, cut = el.limit(tau_a, joints)
                limited = (*limited, *(j for j in cut if j not in limited))
            else:
                tau_a = el.update(t, tau_a)
        if limited:
            self.count += 1
        return tau_a, limited

    def reset(self) -> None:
        self.count = 0
        for el in self.elements:
            el.reset()

    def describe(self) -> str:
        return ", ".join(i.text() for i in self.items) or "none"


def probe(laws: GainSet | None, elements: Sequence[Element], motion: Motion, t: float,
          q: Array, qd: Array) -> None:
    """One update of a fresh law of ``motion`` (``laws``; None: none probed), holding the
    measured state, and of every element, then reset: LibraryError naming the object when
    one raises or gives what is not n_a finite numbers. The controller runs it before a
    switch, at the start of a cycle (a few microseconds for the built-ins)."""
    n_a = motion.roles.n_a
    stage: list[tuple[str, Callable[[], Any], Callable[[], None]]] = []
    if laws is not None:
        c = list(motion.controlled)
        q_c, qd_c = np.asarray(q, dtype=float)[c], np.asarray(qd, dtype=float)[c]
        law = laws.law(motion)
        hold = Reference(q_c, np.zeros_like(q_c), np.zeros_like(q_c))
        stage.append((laws.source, lambda: law.update(t, q_c, qd_c, hold), law.reset))
    for el in elements:
        stage.append((repr(el), _first_update(el, t, n_a), el.reset))
    for name, call, reset in stage:
        try:
            out = np.asarray(call(), dtype=float)
        except Exception as exc:  # noqa: BLE001 - a user's object: any error refuses it
            raise LibraryError(f"{name}: raised in its first update: "
                               f"{type(exc).__name__}: {exc}") from None
        finally:
            reset()
        if out.shape != (n_a,) or not np.all(np.isfinite(out)):
            raise LibraryError(f"{name}: its first update gave {out.tolist()}; expected "
                               f"{n_a} finite numbers")


def _width(item: ObjectItem) -> int:
    """The coordinates ``item``'s lists are for (1 when it gives none): a law's n is known
    only per motion, where a mismatch refuses the motion."""
    return max((len(v) for _, v in item.params if isinstance(v, tuple)), default=1)


def _first_update(el: Element, t: float, n_a: int) -> Callable[[], Any]:
    zero = np.zeros(n_a)
    if isinstance(el, TorqueLimiter):
        return lambda: el.limit(zero, tuple(range(1, n_a + 1)))[0]
    return lambda: el.update(t, zero)


# ------------------------------------------------------------------ the built-ins
def _torque_limiter(n: int, limit: Array) -> TorqueLimiter:
    return TorqueLimiter(limit)


_torque_limiter.__doc__ = "Limits |tau_a,i| to limit_i (N m); every limited cycle is reported."


def _from_gains(n: int) -> ControlLaw:
    raise LibraryError("vsc and pid laws are made from the gains files (law_source)")


def _setpoint(times: Sequence[float], points: Array) -> Trajectory:
    """The set-point generator: the last point at once."""
    return SetPoint(np.asarray(points, dtype=float)[-1], float(times[0]))


def _quintic(times: Sequence[float], points: Array) -> Trajectory:
    """The fifth-order polynomial of chapter 5 from the first point to the last."""
    p = np.asarray(points, dtype=float)
    return QuinticTrajectory(p[0], p[-1], float(times[0]), float(times[-1]))


def _register_builtins(lib: Library) -> None:
    for name in CONTROLLERS:
        lib.register("control_laws", name, _from_gains, params=(), gains=True)
    lib.register("chain", "torque_limiter", _torque_limiter, params=(
        Param("limit", 15.0, "N m", lo=0.0, lo_open=True,
              doc="most torque commanded at an active joint (0.25 N m stall x 60:1 gear)"),))
    lib.register("trajectories", "setpoint", _setpoint, params=())
    lib.register("trajectories", "linear", LinearInterpolation, params=())
    lib.register("trajectories", "cubic", CubicSplineTrajectory, params=())
    lib.register("trajectories", "quintic", _quintic, params=())


def parse_chain(items: Sequence[str], lib: Library, n_a: int
                ) -> tuple[ObjectItem, tuple[ObjectItem, ...]]:
    """The law and the elements of a configured chain (``[vsc, torque_limiter]``), every
    name and parameter checked (LibraryError, ValueError)."""
    from uarm_msgs_py.mode import parse_object
    parsed = [parse_object(s) for s in items]
    if not parsed:
        raise LibraryError("chain: empty; give the control law first, then the elements after it")
    law, rest = parsed[0], tuple(parsed[1:])
    lib.check_chain(law, rest, n_a)
    return law, rest

