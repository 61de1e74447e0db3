"""The lockstep protocol (``--lockstep``): deterministic runs on simulated time, faster than
real time. The message schemas and the one set of rules every participant applies: the
master (:mod:`uarm_ros.lockstep.master`, the plant) and the members
(:mod:`uarm_ros.lockstep.member`, every other node). Pure Python.

Time
    The plant is the master. Tick ``k`` is simulated time ``t_k = k dt`` (``dt`` = the plant
    step, ``dt_ns`` in the epoch). The plant publishes ``/clock`` = ``t_k`` (while anyone
    subscribes) and its outputs stamped ``t_k`` (encoder counts, true state), then steps to
    ``t_{k+1}`` with the actuation of tick ``k`` once tick ``k`` is complete. Every
    participant's ROS clock is simulated time: it is set to ``t_k`` before the
    participant's cycle of tick ``k``; ``/clock`` is for other tools (a recorder with
    ``use_sim_time``). A member learns of its ticks from its delay-0 inputs; one with none
    from a member due at each of its ticks (a sequencer, an actuator without a controller)
    gets ``/lockstep/tick`` (``rosgraph_msgs/Clock``), which the plant publishes at the
    ticks such a member is due (:meth:`Schedule.tick_signal`).

Participants and periods
    A node joins by publishing a :class:`Join` (``/lockstep/join``, latched): its rate, the
    state topics it waits for (``inputs``: topic -> delay 0 or 1), the state topics it
    publishes (``outputs``) and the event topics it publishes and reads (``events_out``,
    ``events_in``). The plant admits joins at tick boundaries and publishes the roster as
    an :class:`Epoch` (``/lockstep/epoch``, latched) valid from ``from_tick`` on. A member
    with period ``P`` (= plant rate / its rate, an integer) is *due* at the ticks
    ``k >= since`` with ``k % P == 0`` and runs exactly one cycle at each of them, never
    skipping one.

What a cycle at tick k reads (the determinism rule)
    - A state input ``X`` with delay ``d`` whose producer ``N`` (period ``P_N``) is a member:
      exactly the message ``N`` published at tick ``j = P_N floor((k - d) / P_N)``, i.e. the
      one stamped ``t_j`` (the node waits until it has it). Delay 0 is the data flow of the
      tick (counts -> encoder -> joint states -> controller -> actuation -> actuator ->
      plant, and trajectory -> reference -> controller); delay 1 breaks a loop (the encoder
      reads the torque applied during the previous step; a sequencer reads the controller's
      state of the previous tick). Delay-0 edges between non-master members must form no
      cycle (a join that would close one is refused).
      Every periodic lockstep message is therefore stamped with the tick of the cycle that
      published it.
    - A state input without a member producer: the latest message received (not waited for).
    - Event topics (``events_out``: mode requests, goals, statuses): the events published by
      members in ticks ``< k`` are applied at the start of the first cycle at or after ``k``,
      in the order received, exactly as many as the epoch counts (the node waits for them).
      A node reports its cumulative count per event topic in its :class:`Done`; when a
      count changes the plant publishes a new epoch before the next tick. Events on a topic
      no member publishes (a user's script) are applied when they arrive (not deterministic).

When the plant steps (the barrier)
    Before stepping from ``k`` to ``k+1`` the plant has (1) the actuation of tick ``k`` (its
    own delay-0 input), (2) a :class:`Done` for tick ``k`` from every member that *owes* one
    at ``k`` (:meth:`Schedule.owes_done`), (3) an acknowledgement of the current epoch from
    every member, and (4) no member holding. A member due at ``k`` owes a Done when its
    completion is not *implied*, or when it publishes events that a member due at one of
    the ticks ``k+1 .. k+P`` (``P`` its period) reads: the plant must count them before that
    member's cycle, and a Done carries the counts. Its completion is implied when one of
    its state outputs is a delay-0 input of a member due at ``k`` that is the plant or
    itself implied: its output was needed to finish the tick. So the servo chain sends no
    Done at all; a controller at 1 kHz whose statuses a 50 Hz sequencer reads sends one at
    the tick before each sequencer cycle (50 a second, not 1000); a trajectory node or a
    sequencer whose events a 1 kHz controller reads, one per cycle. A Done with nothing new
    (an acknowledgement of no epoch, no change of hold or counts) is never asked for.
    Because no producer runs tick ``k+1`` before every consumer finished ``k``, a reader
    never loses a message it needs (state subscriptions keep 10, events 100).

Hold
    A member may set ``hold`` in its Done (a sequencer with nothing to do): the plant does
    not step until it clears it with another Done. Commands from outside (``send``) then
    land at a tick that does not depend on wall-clock timing.

Restarts and lost messages
    Members are known by name: a node that is destroyed without leaving stays in the roster
    and the run waits for it (a lockstep run never goes on without a member). When a node
    of that name joins again (a new ``session``), or nothing has happened for
    ``lockstep_resend_s`` of wall time, the plant re-publishes the epoch with ``resend``
    and the tick's ``/clock`` and outputs; every member that already ran the current tick
    re-publishes its last outputs (and Done). A node that never ran a cycle starts at the
    first tick it is due at on or after the latest tick it knows of.
    ``leave`` (explicit) removes a member at the first tick boundary after the master
    receives it (until then the member is due and waited for as before, so it keeps
    cycling): from then nobody waits for its outputs (the actuator's watchdog then sees the
    controller's commands stop).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import reduce
from typing import Any

from uarm_msgs_py.errors import MessageError, json_object

MASTER = "plant"
"""The name of the lockstep master (the plant node)."""


def _dumps(data: dict[str, Any]) -> str:
    return json.dumps(data, separators=(",", ":"), sort_keys=True)


def _delays(value: Any, what: str) -> dict[str, int]:
    if not isinstance(value, dict) or any(d not in (0, 1) or isinstance(d, bool)
                                          for d in value.values()):
        raise MessageError(f"lockstep {what}: inputs {value!r}; expected topic -> delay 0 or 1")
    return {str(k): int(v) for k, v in value.items()}


@dataclass(frozen=True)
class Join:
    """A node asks to take part (or, ``leave``, to stop taking part)."""

    node: str
    session: str
    rate_hz: float
    inputs: Mapping[str, int] = field(default_factory=dict)
    outputs: tuple[str, ...] = ()
    events_out: tuple[str, ...] = ()
    events_in: tuple[str, ...] = ()
    leave: bool = False

    def to_json(self) -> str:
        return _dumps({"node": self.node, "session": self.session, "rate_hz": self.rate_hz,
                       "inputs": dict(self.inputs), "outputs": list(self.outputs),
                       "events_out": list(self.events_out), "events_in": list(self.events_in),
                       "leave": self.leave})

    @classmethod
    def from_json(cls, text: str) -> Join:
        d = json_object(text, "lockstep join")
        try:
            rate = float(d["rate_hz"])
            if not (math.isfinite(rate) and rate > 0):
                raise MessageError(f"lockstep join: rate_hz {rate}; must be > 0")
            return cls(str(d["node"]), str(d["session"]), rate,
                       _delays(d.get("inputs", {}), "join"), tuple(d.get("outputs", ())),
                       tuple(d.get("events_out", ())), tuple(d.get("events_in", ())),
                       bool(d.get("leave", False)))
        except (KeyError, TypeError, ValueError) as exc:
            raise MessageError(f"lockstep join: {exc!r} in {text!r}") from None


@dataclass(frozen=True)
class Member:
    """A participant as admitted: ``period`` in plant steps, due from tick ``since``."""

    name: str
    period: int
    since: int
    inputs: Mapping[str, int] = field(default_factory=dict)
    outputs: tuple[str, ...] = ()
    events_out: tuple[str, ...] = ()
    events_in: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"period": self.period, "since": self.since, "inputs": dict(self.inputs),
                "outputs": list(self.outputs), "events_out": list(self.events_out),
                "events_in": list(self.events_in)}

    def due(self, k: int) -> bool:
        return k >= self.since and k % self.period == 0


@dataclass(frozen=True)
class Epoch:
    """The roster and event counts valid from tick ``from_tick`` (published by the master).

    ``tick``: the master's current tick when this was published (a tick signal: tick
    ``tick`` has started or is about to); ``events``: cumulative count of events published
    by members on each event topic in ticks < ``from_tick``; ``resend``: a request to
    re-publish the outputs of the current tick; ``refused``: joins not admitted, with why;
    ``restarts``: per event topic, how many times one of its publishers came back with a
    new session (its readers then take every event received so far as counted: a killed
    publisher's last events may never have been counted, or counted and never sent)."""

    version: int
    from_tick: int
    tick: int
    dt_ns: int
    members: Mapping[str, Member]
    events: Mapping[str, int] = field(default_factory=dict)
    resend: bool = False
    refused: Mapping[str, str] = field(default_factory=dict)
    restarts: Mapping[str, int] = field(default_factory=dict)

    def to_json(self) -> str:
        return _dumps({"version": self.version, "from_tick": self.from_tick, "tick": self.tick,
                       "dt_ns": self.dt_ns,
                       "members": {n: m.to_dict() for n, m in self.members.items()},
                       "events": dict(self.events), "resend": self.resend,
                       "refused": dict(self.refused), "restarts": dict(self.restarts)})

    @classmethod
    def from_json(cls, text: str) -> Epoch:
        d = json_object(text, "lockstep epoch")
        try:
            members = {n: Member(n, int(m["period"]), int(m["since"]),
                                 _delays(m.get("inputs", {}), "epoch"),
                                 tuple(m.get("outputs", ())), tuple(m.get("events_out", ())),
                                 tuple(m.get("events_in", ())))
                       for n, m in d["members"].items()}
            return cls(int(d["version"]), int(d["from_tick"]), int(d["tick"]), int(d["dt_ns"]),
                       members, {str(k): int(v) for k, v in d.get("events", {}).items()},
                       bool(d.get("resend", False)), dict(d.get("refused", {})),
                       {str(k): int(v) for k, v in d.get("restarts", {}).items()})
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise MessageError(f"lockstep epoch: {exc!r}") from None


@dataclass(frozen=True)
class Done:
    """A member finished tick ``tick`` (-1: none yet) and knows epoch ``epoch``.

    ``events``: how many messages this node instance has published on each of its event
    topics so far; ``hold``: do not step until a later Done clears it."""

    node: str
    session: str
    tick: int
    epoch: int
    events: Mapping[str, int] = field(default_factory=dict)
    hold: bool = False

    def to_json(self) -> str:
        return _dumps({"node": self.node, "session": self.session, "tick": self.tick,
                       "epoch": self.epoch, "events": dict(self.events), "hold": self.hold})

    @classmethod
    def from_json(cls, text: str) -> Done:
        d = json_object(text, "lockstep done")
        try:
            return cls(str(d["node"]), str(d["session"]), int(d["tick"]), int(d["epoch"]),
                       {str(k): int(v) for k, v in d.get("events", {}).items()},
                       bool(d.get("hold", False)))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise MessageError(f"lockstep done: {exc!r}") from None


def period_of(rate_hz: float, dt_ns: int) -> int:
    """The period in plant steps of a node cycling at ``rate_hz``; MessageError unless the
    plant rate is an integer multiple of it."""
    steps = 1e9 / (rate_hz * dt_ns)
    period = round(steps)
    if period < 1 or abs(steps - period) > 1e-9 * steps:
        raise MessageError(
            f"rate {rate_hz:g} Hz does not divide the plant rate {1e9 / dt_ns:g} Hz; in lockstep "
            "every rate must be the plant rate divided by an integer")
    return period


def first_due(period: int, k: int) -> int:
    """The first tick >= k at which a node of this period is due."""
    return -(-k // period) * period


class Schedule:
    """The rules of the module docstring applied to one epoch (the same answers for every
    participant). Ticks are integers; every per-tick answer is cached by the tick's phase
    in the epoch's hyperperiod (the lcm of the periods) once every member is due."""

    def __init__(self, epoch: Epoch) -> None:
        self.epoch = epoch
        self.members = dict(epoch.members)
        self.producer: dict[str, Member] = {}
        for m in self.members.values():
            for topic in m.outputs:
                self.producer[topic] = m
        self.event_topics = {t for m in self.members.values() for t in m.events_out}
        self._period = reduce(math.lcm, (m.period for m in self.members.values()), 1)
        self._settled = max((m.since for m in self.members.values()), default=0)
        self._implied: dict[tuple[str, int], bool] = {}
        self._owes: dict[tuple[str, int], bool] = {}
        self._waits: dict[int, frozenset[str]] = {}
        self._signal: dict[int, bool] = {}

    def _key(self, k: int) -> int:
        return k % self._period if k >= self._settled else -1 - k

    def required_tick(self, topic: str, k: int, delay: int) -> int | None:
        """The tick whose message on state ``topic`` a cycle at ``k`` reads (None: not waited)."""
        p = self.producer.get(topic)
        if p is None:
            return None
        j = ((k - delay) // p.period) * p.period
        return j if j >= p.since else None

    def implied(self, name: str, k: int) -> bool:
        """Whether the completion of ``name``'s cycle at ``k`` follows from the master's
        barrier (see the module docstring)."""
        if name == MASTER:
            return True
        key = (name, self._key(k))
        hit = self._implied.get(key)
        if hit is None:
            hit = self._implied[key] = self._compute_implied(name, k, frozenset())
        return hit

    def _compute_implied(self, name: str, k: int, seen: frozenset[str]) -> bool:
        m = self.members[name]
        if not m.due(k) or name in seen:
            return False
        seen = seen | {name}
        for c in self.members.values():
            if c.name == name or not c.due(k):
                continue
            if any(c.inputs.get(topic) == 0 for topic in m.outputs):
                if c.name == MASTER or self._compute_implied(c.name, k, seen):
                    return True
        return False

    def owes_done(self, name: str, k: int) -> bool:
        """Whether member ``name`` sends a Done after its cycle at ``k``: it is due and its
        completion is not implied, or a reader of its events is due before its next cycle."""
        m = self.members.get(name)
        if m is None or name == MASTER or not m.due(k):
            return False
        key = (name, self._key(k))
        hit = self._owes.get(key)
        if hit is None:
            hit = self._owes[key] = not self.implied(name, k) or self._counts_needed(m, k)
        return hit

    def _counts_needed(self, m: Member, k: int) -> bool:
        if not m.events_out:
            return False
        readers = [r for r in self.members.values()
                   if r.name != m.name and any(t in r.events_in for t in m.events_out)]
        return any(r.due(j) for r in readers for j in range(k + 1, k + m.period + 1))

    def signalled(self, name: str) -> bool:
        """Whether member ``name`` learns of each of its ticks from a delay-0 input (a member
        producer due at every tick it is due at); if not, the master sends it a tick signal."""
        m = self.members.get(name)
        if m is None or name == MASTER:
            return True
        return any(d == 0 and t in self.producer and m.period % self.producer[t].period == 0
                   for t, d in m.inputs.items())

    def tick_signal(self, k: int) -> bool:
        """Whether the master publishes ``/lockstep/tick`` at tick ``k``."""
        key = self._key(k)
        hit = self._signal.get(key)
        if hit is None:
            hit = self._signal[key] = any(m.due(k) and not self.signalled(n)
                                          for n, m in self.members.items())
        return hit

    def waits_for(self, k: int) -> frozenset[str]:
        """The members whose Done for tick ``k`` the master waits for."""
        key = self._key(k)
        hit = self._waits.get(key)
        if hit is None:
            hit = self._waits[key] = frozenset(n for n in self.members if self.owes_done(n, k))
        return hit


def delay0_cycle(members: Mapping[str, Member]) -> list[str] | None:
    """A cycle of delay-0 edges among the non-master members (a list of names), or None."""
    edges: dict[str, list[str]] = {}
    for m in members.values():
        if m.name == MASTER:
            continue
        edges[m.name] = [c.name for c in members.values() if c.name not in (MASTER, m.name)
                         and any(c.inputs.get(t) == 0 for t in m.outputs)]
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for c in edges.get(n, ()):
            if state.get(c) == 1:
                return path[path.index(c):] + [c]
            if c not in state:
                found = visit(c)
                if found:
                    return found
        state[n] = 2
        path.pop()
        return None

    for n in edges:
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None
