"""A lockstep member (every node but the plant): when to run a cycle, which message of each
input it reads, when to tell the master (:mod:`uarm_ros.lockstep.protocol` is the protocol).

Pure Python, driven by callbacks: the node's adapter hands the member every protocol
message (:meth:`LockstepMember.on_epoch`, :meth:`~LockstepMember.on_tick_signal`) and every
input arrival (:meth:`~LockstepMember.on_input`, :meth:`~LockstepMember.on_event`); the
member answers through its :class:`MemberPort` (send a Join or a Done, run the cycle of a
tick, re-publish the outputs). Its inputs, event queues and event outputs are the node's
own objects, seen through the small protocols below, so a test drives a member tick by
tick with plain objects and no ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Generic, NamedTuple, Protocol, TypeVar

from uarm_ros.lockstep.protocol import Done, Epoch, Join, Member, Schedule, first_due

T = TypeVar("T")


class TickBuffer(Generic[T]):
    """The values of one waited-for state input by stamp (ns): the message of every tick
    until a cycle has read it (the newest ``size`` kept)."""

    def __init__(self, size: int = 16) -> None:
        self.size = size
        self._items: dict[int, T] = {}

    def put(self, stamp_ns: int, value: T) -> None:
        items = self._items
        items[stamp_ns] = value
        if len(items) > self.size:
            del items[min(items)]

    def __contains__(self, stamp_ns: int) -> bool:
        return stamp_ns in self._items

    def take(self, stamp_ns: int) -> T:
        """The value stamped ``stamp_ns``; every older one is dropped (it stays: a slower
        producer's message is read again at the consumer's next ticks)."""
        items = self._items
        value = items[stamp_ns]
        for old in [s for s in items if s < stamp_ns]:
            del items[old]
        return value

    def latest(self) -> tuple[int, T] | None:
        if not self._items:
            return None
        stamp = max(self._items)
        return stamp, self._items[stamp]


class Input(Protocol):
    """A state input as the member sees it (``delay`` None: never waited for)."""

    topic: str
    delay: int | None

    def has(self, stamp_ns: int) -> bool: ...

    def take(self, stamp_ns: int) -> None: ...

    def take_latest(self) -> None: ...


class EventQueue(Protocol):
    """An event input: messages received and not yet applied (``pending``), ``applied``."""

    topic: str
    applied: int

    @property
    def pending(self) -> int: ...

    def apply(self, count: int | None = None) -> None: ...


class EventOutput(Protocol):
    """An event output: how many it published, how many readers are matched now."""

    topic: str
    count: int

    def matched(self) -> int: ...


class MemberPort(Protocol):
    """What a member asks of its node."""

    def send_join(self, join: Join) -> None: ...

    def send_done(self, done: Done) -> None: ...

    def run_cycle(self, k: int, t_ns: int) -> None:
        """The node's cycle of tick ``k`` (its inputs are taken, its events applied)."""

    def republish(self) -> None:
        """Publish the last message of every state output again (a resend)."""

    def want_tick_signal(self, wanted: bool) -> None:
        """Subscribe to ``/lockstep/tick`` (True) or not."""

    def retry_later(self) -> None:
        """Call :meth:`LockstepMember.try_run` again soon (an event reader not matched yet)."""

    def warn_once(self, key: str, text: str) -> None: ...

    def error(self, text: str) -> None: ...


class _View(NamedTuple):
    """This member's view of one epoch: its record, the inputs it waits for (input,
    producer period, producer since, delay), the inputs it takes as they are, its event
    inputs (counted or not) and its event outputs with their member readers, until they
    are all matched (then the list is emptied: a reader that leaves makes a new epoch)."""

    schedule: Schedule
    me: Member | None
    waits: list[tuple[Input, int, int, int]]
    latest: list[Input]
    events: list[tuple[EventQueue, bool]]
    unmatched: list[tuple[EventOutput, int]]


class LockstepMember:
    """One node's side of the protocol. ``outputs``: its state topics; ``events_in`` /
    ``event_outputs``: its event inputs and outputs (only those declared to the protocol)."""

    def __init__(self, name: str, session: str, rate_hz: float, *, inputs: Sequence[Input],
                 events: Sequence[EventQueue], outputs: Sequence[str],
                 event_outputs: Sequence[EventOutput], port: MemberPort) -> None:
        self.name, self.session, self.rate_hz = name, session, float(rate_hz)
        self.inputs, self.events, self.outputs = inputs, events, outputs
        self.event_outputs, self.port = event_outputs, port
        self.current = -1            # the latest tick known to have started
        self.last = -1               # the last tick this member ran
        self.refused = ""            # why the master refused this member ('' = it did not)
        self._views: list[_View] = []            # known epochs, oldest first
        self._acked = 0
        self._hold = False
        self._left = False
        self._dt_ns = 0
        self._baseline: dict[str, int] = {}      # event counts before this member's first epoch
        self._restarts: dict[str, int] = {}      # the epochs' restarts per event topic, seen

    # ------------------------------------------------------------ the node asks
    @property
    def admitted(self) -> bool:
        """In the roster of the latest epoch."""
        return bool(self._views) and self._views[-1].me is not None

    def join(self) -> None:
        """Ask to take part (again, after a rate change) with the node's inputs and outputs."""
        self.port.send_join(Join(
            self.name, self.session, self.rate_hz,
            {i.topic: i.delay for i in self.inputs if i.delay is not None},
            tuple(self.outputs), tuple(o.topic for o in self.event_outputs),
            tuple(e.topic for e in self.events), leave=self._left))

    def set_rate(self, rate_hz: float) -> None:
        self.rate_hz = float(rate_hz)
        self.join()

    def leave(self) -> None:
        """Ask to stop taking part: the master takes this member out at the tick boundary
        after the request reaches it; until then it is due as before."""
        self._left = True
        self.join()

    def hold(self, hold: bool) -> None:
        """Ask the master not to step (True) or release it (False); effective at once."""
        self._hold = bool(hold)
        self.send_done()

    def send_done(self) -> None:
        self.port.send_done(Done(self.name, self.session, self.last, self._acked,
                                 {o.topic: o.count for o in self.event_outputs}, self._hold))

    # ------------------------------------------------------------ the protocol tells
    def on_epoch(self, epoch: Epoch) -> None:
        why = epoch.refused.get(self.name, "")
        if why and why != self.refused:
            self.port.error(f"lockstep: the plant refused this node: {why}")
        self.refused = why
        self._dt_ns = epoch.dt_ns
        if not self._views or epoch.version > self._views[-1].schedule.epoch.version:
            if not self._views:
                self._baseline = {e.topic: epoch.events.get(e.topic, 0) for e in self.events}
                self._restarts = dict(epoch.restarts)
            for ev in self.events:
                restarts = epoch.restarts.get(ev.topic, 0)
                if restarts > self._restarts.get(ev.topic, 0):
                    # a publisher came back: every event received so far counts as counted
                    # (its killed session's last ones may never have been, or never sent)
                    self._restarts[ev.topic] = restarts
                    self._baseline[ev.topic] = (epoch.events.get(ev.topic, 0) - ev.applied
                                                - ev.pending)
            self._views.append(self._view(Schedule(epoch)))
            del self._views[:-4]
        sch = self._views[-1].schedule
        self.port.want_tick_signal(self.name in sch.members and not sch.signalled(self.name))
        self.current = max(self.current, epoch.tick)
        self._acked = max(self._acked, epoch.version)
        if epoch.resend and self.last >= 0:
            self.port.republish()
        self.send_done()
        self.try_run()

    def on_tick_signal(self, t_ns: int) -> None:
        if self._dt_ns:
            self.current = max(self.current, t_ns // self._dt_ns)
            self.try_run()

    def on_input(self, topic: str, stamp_ns: int) -> None:
        """A state message on ``topic`` stamped ``stamp_ns`` arrived (and is buffered)."""
        dt = self._dt_ns
        if dt and self._views:
            self.current = max(self.current, stamp_ns // dt)
            p = self._views[-1].schedule.producer.get(topic)
            if p is not None and stamp_ns % (dt * p.period):
                self.port.warn_once(
                    f"stamp:{topic}", f"lockstep: {topic} stamped {stamp_ns} ns, not a tick of "
                    f"its producer {p.name} (every {p.period} steps of {dt} ns): a lockstep "
                    "node stamps its outputs with tick.stamp; this message is never the one "
                    "a cycle waits for")
        self.try_run()

    def on_event(self) -> None:
        """An event message arrived (and is queued)."""
        self.try_run()

    # ------------------------------------------------------------ running
    def _view(self, sch: Schedule) -> _View:
        """What this member waits for under one epoch (built once per epoch)."""
        waits: list[tuple[Input, int, int, int]] = []
        latest: list[Input] = []
        for inp in self.inputs:
            p = sch.producer.get(inp.topic) if inp.delay is not None else None
            if p is not None:
                waits.append((inp, p.period, p.since, inp.delay or 0))
            else:
                latest.append(inp)
        events = [(ev, ev.topic in sch.event_topics) for ev in self.events]
        outs = [(o, sum(1 for m in sch.members.values() if o.topic in m.events_in))
                for o in self.event_outputs]
        return _View(sch, sch.members.get(self.name), waits, latest, events,
                     [x for x in outs if x[1] > 0])

    def _view_at(self, k: int) -> _View:
        for view in reversed(self._views):
            if view.schedule.epoch.from_tick <= k:
                return view
        return self._views[0]

    def next_tick(self) -> int | None:
        """The next tick this member is due at and may run (None: none yet)."""
        if not self._views:
            return None
        me = self._views[-1].me
        if me is None:
            return None
        start = self.current if self.last < 0 else self.last + 1
        return first_due(me.period, max(start, me.since))

    def try_run(self) -> None:
        """Run every cycle that is due and whose inputs are in."""
        while True:
            k = self.next_tick()
            if k is None or k > self.current:
                return
            view = self._view_at(k)
            if view.me is None or not view.me.due(k):
                return
            sch = view.schedule
            dt = sch.epoch.dt_ns
            for inp, period, since, delay in view.waits:
                j = ((k - delay) // period) * period
                if j >= since and not inp.has(j * dt):
                    return
            counts: list[int | None] = []
            for ev, counted in view.events:
                if counted:
                    need = sch.epoch.events.get(ev.topic, 0) - self._baseline.get(ev.topic, 0) \
                        - ev.applied
                    if need > ev.pending:
                        return
                    counts.append(max(need, 0))
                else:
                    counts.append(None)
            if view.unmatched:                       # no event published before it is read
                if any(out.matched() < readers for out, readers in view.unmatched):
                    self.port.retry_later()
                    return
                view.unmatched.clear()
            for inp, period, since, delay in view.waits:
                j = ((k - delay) // period) * period
                if j >= since:
                    inp.take(j * dt)
                else:
                    inp.take_latest()
            for inp in view.latest:
                inp.take_latest()
            for (ev, _), count in zip(view.events, counts, strict=True):
                ev.apply(count)
            self.port.run_cycle(k, k * dt)
            self.last = k
            if sch.owes_done(self.name, k):
                self.send_done()
