"""What the controller and the sequencer nodes agree on, in pure Python: the motion of a
``move`` or a brake command, the Cartesian motion's unlocked joints, and the gains table
(VSC and PID entries per strategy) with its partial updates.

- :func:`move_motion`: ``move(j, ...)`` of an active joint is the A motion of the active
  joints (every brake engaged); of a passive joint the motion controlling it with the
  lowest-numbered n_a - 1 active joints (P for one actuator, AP otherwise), its brake
  released, every other brake engaged (section 4.2).
- :func:`brake_motion`: the motion after ``lock(...)`` / ``unlock(...)`` from the current
  one: the unlocked passive joints are controlled (section 4.2 controls every unlocked joint),
  completed by the lowest-numbered active joints.
- :func:`cartesian_motion`: section 4.7 needs exactly two free joints: the active ones and
  the lowest-numbered passive joints that make two, unless the goal names them.
- :class:`GainsTable`: the control objects' gains by kind (``vsc``, ``pid``) and strategy
  key (A, P, AP, P1, ...), and the VSC file's breakaway integral (its VSC laws are then
  :class:`~uarm_ros.control.breakaway.BreakawayVSC`); :meth:`GainsTable.gain_set` gives the core's
  :class:`~uarm_ros.control.GainSet` of one kind; :meth:`GainsTable.merged` completes a
  partial ``gains(...)`` command from the current entry (of the key, else of the strategy
  it falls back to: P1 -> P). The PID defaults (kp 100 1/s^2, kd 20 1/s, ki 0: a critically
  damped outer loop at 10 rad/s) are our choice; the text gives no PID gains.

Joints 0-based. Raises ValueError (JointRolesError, GainsError) with the reason.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from uarm_msgs_py.controller_msgs import GAIN_NAMES
from uarm_ros.control.breakaway import Breakaway, breakaway_to_dict
from uarm_ros.control.cartesian import CartesianMotion
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import GainSet, VSCGains, gains_from_dict, load_gains
from uarm_ros.model import JointRoles, JointRolesError, Motion

DEFAULT_PID = {"kp": 100.0, "kd": 20.0, "ki": 0.0}
"""Our PID default for every strategy: u = qdd_d + 20 e' + 100 e (critically damped, 10 rad/s)."""
_KEY = re.compile(r"A|AP|P|P[1-9][0-9]*")


def move_motion(roles: JointRoles, joint: int) -> Motion:
    """The motion of ``move(joint, ...)`` (module docstring)."""
    if not 0 <= joint < roles.n:
        raise JointRolesError(f"joint {joint + 1}: the arm has joints 1..{roles.n}")
    if joint in roles.active:
        return roles.motion(controlled=roles.active)
    others = tuple(roles.active[:roles.n_a - 1])
    return roles.motion(controlled=(joint, *others))


def brake_motion(roles: JointRoles, current: Motion, lock: Sequence[int] = (),
                 unlock: Sequence[int] = ()) -> Motion:
    """The motion once ``lock`` joints are braked and ``unlock`` ones released."""
    bad = [j + 1 for j in (*lock, *unlock) if j not in roles.passive]
    if bad:
        raise JointRolesError(f"joints {bad} have no brake; the passive joints are "
                              f"{roles.passive_joints}")
    unlocked = [j for j in current.unlocked if j not in lock]
    unlocked += [j for j in unlock if j not in unlocked]
    if len(unlocked) > roles.n_a:
        raise JointRolesError(
            f"unlocking {[j + 1 for j in unlocked]}: at most n_a = {roles.n_a} passive joint(s) "
            "may be unlocked at a time, each of them controlled (sections 3.1, 4.2)")
    extra = tuple(roles.active[:roles.n_a - len(unlocked)])
    return roles.motion(controlled=(*sorted(unlocked), *extra), unlocked=unlocked)


def cartesian_motion(roles: JointRoles, axis: str,
                     unlocked: Sequence[int] | None = None) -> CartesianMotion:
    """Section 4.7's motion of the tip coordinate ``axis`` (module docstring)."""
    if unlocked is None:
        need = max(0, 2 - roles.n_a)
        if len(roles.passive) < need:
            raise JointRolesError(f"Cartesian control needs {need} passive joint(s) to unlock; "
                                  f"the arm has {roles.passive_joints}")
        unlocked = roles.passive[:need]
    return CartesianMotion.make(roles, axis, tuple(unlocked))


def _as_value(v: Any) -> float | tuple[float, ...]:
    return tuple(float(x) for x in v) if isinstance(v, list | tuple) else float(v)


def _as_json(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


class GainsTable:
    """Gains entries by control object (``vsc``, ``pid``) and strategy key."""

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
            files.append(gains_from_dict({"gains": {s: dict(DEFAULT_PID) for s in
                                                    ("A", "P", "AP")}}, "default PID"))
            source += " + default PID (kp 100, kd 20, ki 0)"
        entries: dict[str, dict[str, dict[str, Any]]] = {"vsc": {}, "pid": {}}
        for gs in files:
            for key, g in gs.entries.items():
                kind = "vsc" if isinstance(g, VSCGains) else "pid"
                entries[kind][key] = dict(vars(g))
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
        if not _KEY.fullmatch(strategy):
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
