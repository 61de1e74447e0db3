"""Gains per control strategy from YAML (config/gains/*.yaml).

Schema::

    description: "Table 4.4 (Example 4.1)"     # optional, free text
    gains:                                      # one entry per strategy
      P:  {gamma: 10, p: 20, eps: 0.2}          # VSC (4.38): scalars apply to every controlled joint
      AP: {gamma: [10, 10], p: [10, 10], eps: [0.2, 0.2]}   # lists: one per controlled joint,
      A:  {gamma: [10, 2], p: 10, eps: 0.2}                 #   in the motion's controlled order
      P2: {gamma: 12, p: 10, eps: 0.2}          # optional: the 2nd P phase of a sequence (else P)
    #   A:  {kp: 100, kd: 20, ki: 0}            # PID (4.9) instead: keys kp, kd, ki
    torque_limit: 2.0                           # optional, N m, one or one per active joint
    breakaway:                                  # optional: the VSC entries become BreakawayVSC
      integral_time: 0.2                        #   s   (uarm_ros/control/breakaway.py: the
      window: 0.25                              #   s      integral action that breaks a joint
      still_band_deg: 0.087890625               #   deg    stalled by dry friction away, inert
      deadband_deg: 0.0439453125                #   deg    where nothing stalls); {} = defaults

Strategy keys are ``A``, ``P``, ``AP`` and ``P1``, ``P2``, ... (Tables 4.11 and 4.13 give
gains per P phase). Units: gamma 1/s, p rad/s^2, eps rad/s (the tables' "rd s^-1");
kp 1/s^2, kd 1/s, ki 1/s^3. Every error names the file, the field and what is allowed.
The entries' keys and the strategy keys are the interfaces' (:data:`uarm_msgs_py.mode.GAIN_NAMES`,
:data:`~uarm_msgs_py.mode.STRATEGY_KEY`); each control object is one entry of
:data:`GAIN_KINDS` (its gains record and its law), so a new one (an integral term, a
friction compensation) is one entry more.

:class:`GainsTable` is the controller's run-time table: entries by control object (``vsc``,
``pid``) and strategy key; :meth:`GainsTable.gain_set` gives the :class:`GainSet` of one
kind; :meth:`GainsTable.merged` completes a partial ``gains(...)`` command from the current
entry (of the key, else of the strategy it falls back to: P1 -> P). The PID defaults
(:data:`DEFAULT_PID`: kp 100 1/s^2, kd 20 1/s, ki 0: a critically damped outer loop at 10
rad/s) are our choice; the text gives no PID gains.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from uarm_msgs_py.mode import GAIN_NAMES, STRATEGY_KEY
from uarm_ros.control.breakaway import Breakaway, BreakawayVSC, breakaway_from_dict, breakaway_to_dict
from uarm_ros.control.errors import GainsError
from uarm_ros.control.laws import ControlLaw, PIDController, TorqueLimiter, VariableStructureController
from uarm_ros.model import Motion, Strategy
from uarm_ros.yaml_files import read_yaml

Value = float | tuple[float, ...]       # a scalar applies to every joint, a tuple is per joint

_TOP_KEYS = {"description", "gains", "torque_limit", "breakaway"}


@dataclass(frozen=True)
class VSCGains:
    """Gamma, P and eps of (4.38)-(4.41)."""

    gamma: Value
    p: Value
    eps: Value


@dataclass(frozen=True)
class PIDGains:
    """Kp, Kd and Ki of (4.9)."""

    kp: Value
    kd: Value
    ki: Value


Gains = VSCGains | PIDGains


class GainKind(NamedTuple):
    """One control object of the gains files: its gains record, whether a gain may be 0,
    and the law it makes for ``n`` controlled coordinates."""

    record: type
    allow_zero: bool
    law: Callable[[Any, int], ControlLaw]


GAIN_KINDS: dict[str, GainKind] = {
    "vsc": GainKind(VSCGains, False,
                    lambda g, n: VariableStructureController(g.gamma, g.p, g.eps, n=n)),
    "pid": GainKind(PIDGains, True, lambda g, n: PIDController(g.kp, g.kd, g.ki, n=n)),
}
"""The control objects by name (the keys of :data:`~uarm_msgs_py.mode.GAIN_NAMES`)."""


def kind_of(gains: Gains) -> str:
    """The control object ("vsc", "pid") of a gains record."""
    return next(k for k, v in GAIN_KINDS.items() if isinstance(gains, v.record))


def _expected() -> str:
    return " or ".join(f"{list(GAIN_NAMES[k])} ({k.upper()})" for k in GAIN_KINDS)


def _number(value: Any, where: str, allow_zero: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise GainsError(f"{where}: {value!r} is not a number")
    v = float(value)
    if not (v == v and abs(v) != float("inf")) or v < 0 or (v == 0 and not allow_zero):
        raise GainsError(f"{where}: {value!r}; must be a finite number {'>= 0' if allow_zero else '> 0'}")
    return v


def _value(raw: Any, where: str, allow_zero: bool) -> Value:
    if isinstance(raw, list):
        if not raw:
            raise GainsError(f"{where}: an empty list; give one number or one per controlled joint")
        return tuple(_number(v, f"{where}[{i}]", allow_zero) for i, v in enumerate(raw))
    return _number(raw, where, allow_zero)


def _entry(raw: Any, where: str) -> Gains:
    if not isinstance(raw, dict):
        raise GainsError(f"{where}: expected a mapping with keys {_expected()}")
    keys = set(raw)
    kind = next((k for k in GAIN_KINDS if keys == set(GAIN_NAMES[k])), None)
    if kind is None:
        raise GainsError(f"{where}: keys {sorted(keys)}; expected exactly {_expected()}")
    spec = GAIN_KINDS[kind]
    values = {k: _value(raw[k], f"{where}.{k}", allow_zero=spec.allow_zero)
              for k in GAIN_NAMES[kind]}
    lengths = {len(v) for v in values.values() if isinstance(v, tuple)}
    if len(lengths) > 1:
        raise GainsError(f"{where}: lists of different lengths {sorted(lengths)}; give one value "
                         "per controlled joint in each list")
    gains: Gains = spec.record(**values)
    return gains


@dataclass(frozen=True)
class GainSet:
    """The gains of every strategy (and P phase) of one file, an optional torque limit and an
    optional breakaway integral (the VSC laws are then :class:`BreakawayVSC`)."""

    entries: Mapping[str, Gains]
    torque_limit: Value | None = None
    source: str = "<dict>"
    description: str = ""
    breakaway: Breakaway | None = None

    def key(self, strategy: Strategy | str, phase: int | None = None) -> str:
        """The entry used for ``strategy``: for the ``phase``-th P motion (1-based)
        ``P<phase>`` when the file has it, else the strategy's own entry."""
        key = Strategy(strategy).value
        if key == "P" and phase is not None and f"P{phase}" in self.entries:
            return f"P{phase}"
        if key in self.entries:
            return key
        raise GainsError(f"{self.source}: gains: no entry for strategy {key}"
                         f"{'' if phase is None else f' (P phase {phase})'}; "
                         f"the file defines {sorted(self.entries)}")

    def gains_for(self, strategy: Strategy | str, phase: int | None = None) -> Gains:
        """The gains for ``strategy`` (see :meth:`key`)."""
        return self.entries[self.key(strategy, phase)]

    def law(self, motion: Motion, phase: int | None = None) -> ControlLaw:
        """A fresh control law for ``motion`` (its n_a controlled joints), from this file."""
        key = self.key(motion.strategy, phase)
        g = self.entries[key]
        n = motion.roles.n_a
        for name, v in vars(g).items():
            if isinstance(v, tuple) and len(v) != n:
                raise GainsError(
                    f"{self.source}: gains.{key}.{name}: {len(v)} values but the "
                    f"{motion.strategy.value} motion controls {n} joints "
                    f"{motion.controlled_joints}; give one number or one per controlled joint"
                )
        if self.breakaway is not None and isinstance(g, VSCGains):
            return BreakawayVSC(g.gamma, g.p, g.eps, n=n, breakaway=self.breakaway)
        return GAIN_KINDS[kind_of(g)].law(g, n)

    def within(self, lock_tol: float) -> GainSet:
        """This set with its breakaway dead band no wider than the lock tolerance ``lock_tol``
        (rad; :meth:`Breakaway.within`): the drivers' goals run their laws so."""
        if self.breakaway is None:
            return self
        b = self.breakaway.within(lock_tol)
        return self if b is self.breakaway else dataclasses.replace(self, breakaway=b)

    def laws(self, motions: Sequence[Motion]) -> tuple[ControlLaw, ...]:
        """A fresh law for each phase of a sequence (e.g. ``phase_motions(...)``), the P
        phases numbered 1, 2, ... in order (so ``P1``, ``P2`` entries apply)."""
        out: list[ControlLaw] = []
        k = 0
        for m in motions:
            if m.strategy is Strategy.P:
                k += 1
                out.append(self.law(m, phase=k))
            else:
                out.append(self.law(m))
        return tuple(out)

    def limiter(self, n_a: int) -> TorqueLimiter | None:
        """The torque limiter of ``torque_limit`` (None when the file sets none)."""
        if self.torque_limit is None:
            return None
        lim = self.torque_limit
        if isinstance(lim, tuple) and len(lim) != n_a:
            raise GainsError(f"{self.source}: torque_limit: {len(lim)} values for {n_a} active "
                             "joints; give one number or one per active joint")
        return TorqueLimiter(lim)


def gains_from_dict(data: Any, source: str = "<dict>") -> GainSet:
    """Validate a parsed gains mapping (schema above); ``source`` names it in errors."""
    if not isinstance(data, dict):
        raise GainsError(f"{source}: the file must hold a mapping with a 'gains' entry")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise GainsError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    raw = data.get("gains")
    if not isinstance(raw, dict) or not raw:
        raise GainsError(f"{source}: gains: expected a mapping from strategy (A, P, AP, P1, ...) "
                         "to its gains")
    entries: dict[str, Gains] = {}
    for key, value in raw.items():
        if not isinstance(key, str) or not STRATEGY_KEY.fullmatch(key):
            raise GainsError(f"{source}: gains.{key}: unknown strategy; allowed: A, P, AP, "
                             "P1, P2, ... (the k-th P phase)")
        entries[key] = _entry(value, f"{source}: gains.{key}")
    limit = None
    if data.get("torque_limit") is not None:
        limit = _value(data["torque_limit"], f"{source}: torque_limit", allow_zero=False)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise GainsError(f"{source}: description: {description!r} is not a string")
    breakaway = None
    if "breakaway" in data:
        breakaway = breakaway_from_dict(data["breakaway"] or {}, f"{source}: breakaway")
        for key, g in entries.items():
            if isinstance(g, VSCGains):
                gamma = min(g.gamma) if isinstance(g.gamma, tuple) else g.gamma
                try:
                    breakaway.require_inert(gamma)
                except GainsError as exc:
                    raise GainsError(f"{source}: gains.{key}: {exc}") from None
    return GainSet(entries=entries, torque_limit=limit, source=source, description=description,
                   breakaway=breakaway)


def load_gains(path: str | Path) -> GainSet:
    """Load a :class:`GainSet` from a YAML file in the schema above."""
    p = Path(path)
    data = read_yaml(p, GainsError, "gains file")
    return gains_from_dict(data, source=str(p))


# ------------------------------------------------------------------ the run-time table
DEFAULT_PID = {"kp": 100.0, "kd": 20.0, "ki": 0.0}
"""Our PID default for every strategy: u = qdd_d + 20 e' + 100 e (critically damped, 10 rad/s)."""


def default_pid_gains() -> GainSet:
    """:data:`DEFAULT_PID` for the strategies A, P and AP, as a gains set."""
    return gains_from_dict({"gains": {k: dict(DEFAULT_PID) for k in ("A", "P", "AP")}},
                           "default PID (kp 100, kd 20, ki 0)")


def _as_value(v: Any) -> float | tuple[float, ...]:
    return tuple(float(x) for x in v) if isinstance(v, list | tuple) else float(v)


def _as_json(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


class GainsTable:
    """Gains entries by control object (``vsc``, ``pid``) and strategy key, and the VSC file's
    breakaway integral (its VSC laws are then :class:`~uarm_ros.control.breakaway.BreakawayVSC`)."""

    def __init__(self, entries: Mapping[str, Mapping[str, Mapping[str, Any]]],
                 source: str = "", breakaway: Breakaway | None = None) -> None:
        self.entries: dict[str, dict[str, dict[str, Any]]] = {
            kind: {k: {n: _as_value(v) for n, v in e.items()} for k, e in
                   entries.get(kind, {}).items()} for kind in GAIN_NAMES}
        self.source = source
        self.breakaway = breakaway      # the VSC file's breakaway integral (None: plain VSC)
        self._sets: dict[str, GainSet] = {}

    @classmethod
    def from_files(cls, vsc_file: str, pid_file: str = "") -> GainsTable:
        """Entries of ``vsc_file`` (any kind; usually VSC) and ``pid_file`` ('' = our PID
        default for A, P and AP)."""
        files = [load_gains(vsc_file)]
        source = vsc_file
        if pid_file:
            files.append(load_gains(pid_file))
            source += f" + {pid_file}"
        else:
            files.append(default_pid_gains())
            source += " + default PID (kp 100, kd 20, ki 0)"
        entries: dict[str, dict[str, dict[str, Any]]] = {k: {} for k in GAIN_KINDS}
        for gs in files:
            for key, g in gs.entries.items():
                entries[kind_of(g)][key] = dict(vars(g))
        return cls(entries, source, files[0].breakaway)

    def to_json_table(self) -> dict[str, dict[str, dict[str, Any]]]:
        return {kind: {k: {n: _as_json(v) for n, v in e.items()} for k, e in table.items()}
                for kind, table in self.entries.items()}

    def gain_set(self, kind: str) -> GainSet:
        """The core's GainSet of the ``kind`` entries (GainsError when there are none)."""
        hit = self._sets.get(kind)
        if hit is None:
            table = self.entries[kind]
            if not table:
                raise GainsError(f"no {kind} gains: set them with gains(strategy, "
                                 f"{'=, '.join(GAIN_NAMES[kind])}=)")
            data: dict[str, Any] = {
                "gains": {k: {n: _as_json(v) for n, v in e.items()} for k, e in table.items()}}
            if kind == "vsc" and self.breakaway is not None:
                data["breakaway"] = breakaway_to_dict(self.breakaway)
            hit = self._sets[kind] = gains_from_dict(data, source=f"{kind} gains ({self.source})")
        return hit

    def merged(self, kind: str, strategy: str, values: Mapping[str, Any]) -> dict[str, Any]:
        """The complete entry ``gains(strategy, **values)`` gives: the values given over the
        current entry of ``strategy`` (or of the key it falls back to, P<k> -> P). ValueError
        when something is missing, of the wrong kind or not a valid gain."""
        if not STRATEGY_KEY.fullmatch(strategy):
            raise GainsError(f"gains: strategy {strategy!r}; allowed: A, P, AP, P1, P2, ...")
        names = GAIN_NAMES[kind]
        wrong = sorted(set(values) - set(names))
        if wrong:
            raise GainsError(f"gains {strategy}: {wrong} are not {kind} gains (the {kind} "
                             f"controller takes {list(names)})")
        table = self.entries[kind]
        base = table.get(strategy)
        if base is None and strategy.startswith("P") and strategy[1:].isdigit():
            base = table.get("P")
        missing = [n for n in names if n not in values and (base is None or n not in base)]
        if missing:
            raise GainsError(f"gains {strategy}: no {kind} entry for {strategy} yet, so give "
                             f"every gain; missing {missing}")
        entry = {n: _as_value(values[n]) if n in values else base[n]  # type: ignore[index]
                 for n in names}
        check = {"gains": {strategy: {n: _as_json(v) for n, v in entry.items()}}}
        gains_from_dict(check, f"gains({strategy}, ...)")      # GainsError with the reason
        return entry

    def set(self, kind: str, strategy: str, entry: Mapping[str, Any]) -> None:
        """Replace (or add) one complete entry."""
        self.entries[kind][strategy] = {n: _as_value(v) for n, v in entry.items()}
        self._sets.pop(kind, None)
        if "(changed)" not in self.source:
            self.source += " (changed)"
