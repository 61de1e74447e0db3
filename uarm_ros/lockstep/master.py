"""The lockstep master (the plant): the roster, the epochs, and the barrier that lets the
simulation step from tick k to k+1 (:mod:`uarm_ros.lockstep.protocol` is the protocol).

Pure Python, driven by callbacks: the plant's adapter hands the master every Join and Done
(:meth:`LockstepMaster.on_join`, :meth:`~LockstepMaster.on_done`) and calls
:meth:`~LockstepMaster.advance` after each of them and after every arrival on the plant's
own inputs; the master answers through its :class:`MasterPort` (publish an epoch, publish
tick k's clock and outputs, step the simulation with the actuation of tick k).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from uarm_msgs_py.errors import MessageError
from uarm_ros.lockstep.member import Input
from uarm_ros.lockstep.protocol import (
    MASTER,
    Done,
    Epoch,
    Join,
    Member,
    Schedule,
    delay0_cycle,
    first_due,
    period_of,
)


class MasterPort(Protocol):
    """What the master asks of the plant."""

    def publish_epoch(self, epoch: Epoch) -> None: ...

    def publish_tick(self, k: int, t_ns: int, signal: bool) -> None:
        """``/clock`` = t_k, the tick signal when ``signal``, and the outputs stamped t_k."""

    def step(self, k: int) -> None:
        """Step from tick ``k`` to ``k + 1`` with the inputs just taken (the actuation of k)."""

    def info(self, text: str) -> None: ...

    def warning(self, text: str) -> None: ...

    def error(self, text: str) -> None: ...


class LockstepMaster:
    """The master's side of the protocol. ``inputs``: the plant's own state inputs (their
    ``delay`` 0: the actuation of the tick); ``outputs``: its state topics; ``expect``: the
    members to wait for before tick 0."""

    def __init__(self, dt_ns: int, *, inputs: Sequence[Input], outputs: Sequence[str],
                 expect: Sequence[str], port: MasterPort) -> None:
        self.dt_ns = dt_ns
        self.inputs, self.port = inputs, port
        self.k = 0                       # the current tick: the simulation is at t_k
        self.version = 0
        self.started = False
        self.expect = list(expect)
        self.members: dict[str, Member] = {MASTER: Member(
            MASTER, 1, 0, {i.topic: i.delay for i in inputs if i.delay is not None},
            tuple(outputs))}
        self.sessions: dict[str, str] = {}
        self.joins: dict[str, Join] = {}          # requests not yet admitted
        self.refused: dict[str, str] = {}
        self.acks: dict[str, int] = {}
        self.done: dict[str, int] = {}
        self.holds: set[str] = set()
        self._event_counts: dict[str, dict[str, int]] = {}
        self._event_base: dict[str, dict[str, int]] = {}   # counts of earlier sessions
        self._events_dirty = False
        self._restarts: dict[str, int] = {}    # event topic -> restarts of its publishers
        self._published = -1
        self._progress = (0.0, -1)
        self._stall_said = ""            # what the last stall warning said ("": none)
        self.schedule = Schedule(self._epoch(0))

    # ------------------------------------------------------------ epochs
    def _epoch(self, version: int, resend: bool = False) -> Epoch:
        return Epoch(version, self.k, self.k, self.dt_ns, dict(self.members),
                     self._event_totals(), resend, dict(self.refused), dict(self._restarts))

    def _event_totals(self) -> dict[str, int]:
        totals: dict[str, int] = {}
        for name in set(self._event_counts) | set(self._event_base):
            counts = self._event_counts.get(name, {})
            base = self._event_base.get(name, {})
            for topic in set(counts) | set(base):
                c = counts.get(topic, 0) + base.get(topic, 0)
                if c:
                    totals[topic] = totals.get(topic, 0) + c
        return totals

    def _publish_epoch(self) -> None:
        self.version += 1
        epoch = self._epoch(self.version)
        self.schedule = Schedule(epoch)
        self.port.publish_epoch(epoch)

    # ------------------------------------------------------------ the members tell
    def on_join(self, join: Join) -> None:
        if join.node == MASTER:
            return
        old = self.sessions.get(join.node)
        if join.node in self.members and old is not None and old != join.session:
            # a restarted node: the same member, a new session; its event counts start again
            base = self._event_base.setdefault(join.node, {})
            for topic, c in self._event_counts.pop(join.node, {}).items():
                base[topic] = base.get(topic, 0) + c
            self._events_dirty = True
            for topic in self.members[join.node].events_out:
                self._restarts[topic] = self._restarts.get(topic, 0) + 1
            self.sessions[join.node] = join.session
            self.done[join.node] = -1
            self.holds.discard(join.node)
            self.port.info(f"lockstep: {join.node} restarted; resending tick {self.k}")
            self.resend()
        self.joins[join.node] = join

    def on_done(self, d: Done) -> None:
        if d.node not in self.members or self.sessions.get(d.node) != d.session:
            return
        self.acks[d.node] = max(self.acks.get(d.node, 0), d.epoch)
        self.done[d.node] = max(self.done.get(d.node, -1), d.tick)
        if d.hold:
            self.holds.add(d.node)
        else:
            self.holds.discard(d.node)
        if d.events != self._event_counts.get(d.node, {}):
            self._event_counts[d.node] = dict(d.events)
            self._events_dirty = True

    # ------------------------------------------------------------ admission
    def _admit(self) -> bool:
        """Apply the pending joins and leaves at this tick boundary; True if the roster changed."""
        changed = False
        for name, join in list(self.joins.items()):
            del self.joins[name]
            if join.leave:
                if name in self.members:
                    del self.members[name]
                    for table in (self.acks, self.done, self.sessions):
                        table.pop(name, None)
                    self.holds.discard(name)
                    changed = True
                continue
            try:
                period = period_of(join.rate_hz, self.dt_ns)
            except MessageError as exc:
                self._refuse(name, str(exc))
                continue
            current = self.members.get(name)
            if current is not None and self.sessions.get(name) == join.session and (
                    current.period == period and dict(current.inputs) == dict(join.inputs)
                    and current.outputs == join.outputs and current.events_out == join.events_out
                    and current.events_in == join.events_in):
                continue
            since = first_due(period, self.k)
            if current is not None and current.period == period:
                since = current.since if current.since <= self.k else since
            member = Member(name, period, since, dict(join.inputs), join.outputs,
                            join.events_out, join.events_in)
            clash = [t for t in member.outputs for m in self.members.values()
                     if m.name != name and t in m.outputs]
            if clash:
                self._refuse(name, f"{clash} already published by another member")
                continue
            cycle = delay0_cycle({**self.members, name: member})
            if cycle:
                self._refuse(name, f"its delay-0 inputs close a cycle {' -> '.join(cycle)}; "
                                   "give one of them delay 1")
                continue
            self.members[name] = member
            self.sessions[name] = join.session
            self.refused.pop(name, None)
            self.done.setdefault(name, -1)
            changed = True
        return changed

    def _refuse(self, name: str, why: str) -> None:
        self.refused[name] = why
        self.port.error(f"lockstep: refused {name}: {why}")
        self.port.publish_epoch(self._epoch(self.version))

    def _start(self) -> bool:
        if not self.started:
            if any(n not in self.joins and n not in self.members for n in self.expect):
                return False
            self._admit()
            self.started = True
            self._publish_epoch()
            self.port.info(f"lockstep: started with {sorted(self.members)}")
        return True

    # ------------------------------------------------------------ the barrier
    def acked(self) -> bool:
        """Every member has acknowledged the current epoch."""
        v = self.version
        return all(self.acks.get(n, 0) >= v for n in self.members if n != MASTER)

    def ready(self) -> bool:
        """Tick k is complete: nobody holds, every Done owed is in, the inputs are in."""
        if self.holds:
            return False
        k, done = self.k, self.done
        for name in self.schedule.waits_for(k):
            if done.get(name, -1) < k:
                return False
        return all(self._input_in(inp) for inp in self.inputs)

    def advance(self, burst: int) -> bool:
        """Step through at most ``burst`` complete ticks; True when it stopped only because
        the burst was used up (call again soon, after yielding to other work)."""
        if not self._start():
            return False
        for _ in range(burst):
            if not self.acked():
                return False
            if self._published < self.k:
                self._publish_tick()
            if not self.ready():
                return False
            k, dt = self.k, self.dt_ns
            for inp in self.inputs:
                j = self.schedule.required_tick(inp.topic, k, inp.delay or 0)
                if j is None:
                    inp.take_latest()
                else:
                    inp.take(j * dt)
            self.port.step(k)
            self.k += 1
            changed = self._admit() if self.joins else False
            if self._events_dirty:
                self._events_dirty = False
                changed = changed or self._event_totals() != dict(self.schedule.epoch.events)
            if changed:
                self._publish_epoch()
        return True

    def _publish_tick(self) -> None:
        k = self.k
        self.port.publish_tick(k, k * self.dt_ns, self.schedule.tick_signal(k))
        self._published = k

    # ------------------------------------------------------------ lost messages
    def resend(self) -> None:
        """Publish the epoch again with ``resend`` and the current tick's outputs."""
        if not self.started:
            return
        self.port.publish_epoch(self._epoch(self.version, resend=True))
        if self._published == self.k:
            self._published = -1
            if self.acked():
                self._publish_tick()

    def check_stall(self, now_s: float, resend_s: float) -> None:
        """Called now and then (wall time ``now_s``): after ``resend_s`` without a step,
        say what the run waits for and :meth:`resend` -- once, and again only when that
        changes (a sequencer holding an idle run for minutes is said once, not every
        ``resend_s``); the run stepping again is said once too. A run waiting only for
        members that hold it is said but not resent (nothing to recover)."""
        last_time, last_k = self._progress
        if self.k != last_k:
            self._progress = (now_s, self.k)
            if self._stall_said:
                self._stall_said = ""
                self.port.info(f"lockstep: progress again (tick {self.k})")
        elif self.started and now_s - last_time > resend_s:
            self._progress = (now_s, self.k)
            waiting = sorted(n for n in self.schedule.waits_for(self.k)
                             if self.done.get(n, -1) < self.k)
            unacked = sorted(n for n in self.members
                             if n != MASTER and self.acks.get(n, 0) < self.version)
            inputs = [i.topic for i in self.inputs if not self._input_in(i)]
            # only held (a member planning or guarding a motion): nothing was lost, and a
            # resend would publish the tick's outputs twice (a duplicate joint state that
            # makes two runs of one command differ); the holder releases with its Done
            held_only = bool(self.holds) and not (waiting or unacked or inputs)
            why = (f"waiting for done {waiting}, ack {unacked}, hold {sorted(self.holds)}, "
                   f"inputs {inputs}")
            if why != self._stall_said:
                self._stall_said = why
                then = ("held only: not resending, the holder releases it" if held_only else
                        f"resending every {resend_s} s until it steps")
                say = self.port.info if held_only else self.port.warning  # held: by design
                say(f"lockstep: no progress at tick {self.k} for {resend_s} s ({why}); {then} "
                    "(said again only when this changes)")
            if not held_only:
                self.resend()

    def _input_in(self, inp: Input) -> bool:
        j = self.schedule.required_tick(inp.topic, self.k, inp.delay or 0)
        return j is None or inp.has(j * self.dt_ns)
