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
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uarm_ros.control.breakaway import Breakaway, BreakawayVSC, breakaway_from_dict
from uarm_ros.control.errors import GainsError
from uarm_ros.control.laws import ControlLaw, PIDController, TorqueLimiter, VariableStructureController
from uarm_ros.model import Motion, Strategy
from uarm_ros.yaml_files import read_yaml

Value = float | tuple[float, ...]       # a scalar applies to every joint, a tuple is per joint

_VSC_KEYS = ("gamma", "p", "eps")
_PID_KEYS = ("kp", "kd", "ki")
_TOP_KEYS = {"description", "gains", "torque_limit", "breakaway"}
_STRATEGY_KEY = re.compile(r"A|AP|P|P[1-9][0-9]*")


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
        raise GainsError(f"{where}: expected a mapping with keys {list(_VSC_KEYS)} (VSC) "
                         f"or {list(_PID_KEYS)} (PID)")
    keys = set(raw)
    if keys == set(_VSC_KEYS):
        values = {k: _value(raw[k], f"{where}.{k}", allow_zero=False) for k in _VSC_KEYS}
        gains: Gains = VSCGains(**values)
    elif keys == set(_PID_KEYS):
        values = {k: _value(raw[k], f"{where}.{k}", allow_zero=True) for k in _PID_KEYS}
        gains = PIDGains(**values)
    else:
        raise GainsError(f"{where}: keys {sorted(keys)}; expected exactly {list(_VSC_KEYS)} (VSC) "
                         f"or {list(_PID_KEYS)} (PID)")
    lengths = {len(v) for v in values.values() if isinstance(v, tuple)}
    if len(lengths) > 1:
        raise GainsError(f"{where}: lists of different lengths {sorted(lengths)}; give one value "
                         "per controlled joint in each list")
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
        if isinstance(g, VSCGains):
            if self.breakaway is None:
                return VariableStructureController(g.gamma, g.p, g.eps, n=n)
            return BreakawayVSC(g.gamma, g.p, g.eps, n=n, breakaway=self.breakaway)
        return PIDController(g.kp, g.kd, g.ki, n=n)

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
        if not isinstance(key, str) or not _STRATEGY_KEY.fullmatch(key):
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
