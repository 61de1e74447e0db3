"""The lockstep master and members as plain objects, tick by tick, without ROS: a small
in-memory network (:class:`Net`) carries their Joins, Dones and epochs and the nodes'
state and event messages in the order sent, so every step of the protocol can be watched
(issue 8: "unit tests drive member and master tick by tick without ROS")."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from uarm_ros.lockstep import (
    MASTER,
    Done,
    Epoch,
    Join,
    LockstepMaster,
    LockstepMember,
    TickBuffer,
)

DT = 1_000_000          # 1 kHz plant
COUNTS, JS, ACT, CMD = "/counts", "/joint_states", "/actuation", "/command"
STATUS, GOAL = "/status", "/goal"


# ---------------------------------------------------------------- the nodes' parts
@dataclass
class FakeInput:
    """A state input: what a node's StateInput offers the protocol."""

    topic: str
    delay: int | None
    buffer: TickBuffer[int] = field(default_factory=TickBuffer)
    value: int | None = None
    stamp: int = -1

    def has(self, stamp_ns: int) -> bool:
        return stamp_ns in self.buffer

    def take(self, stamp_ns: int) -> None:
        self.value, self.stamp = self.buffer.take(stamp_ns), stamp_ns

    def take_latest(self) -> None:
        last = self.buffer.latest()
        if last is not None:
            self.stamp, self.value = last


@dataclass
class FakeEvents:
    topic: str
    queue: deque[str] = field(default_factory=deque)
    applied: int = 0
    seen: list[str] = field(default_factory=list)

    @property
    def pending(self) -> int:
        return len(self.queue)

    def apply(self, count: int | None = None) -> None:
        for _ in range(len(self.queue) if count is None else count):
            self.seen.append(self.queue.popleft())
            self.applied += 1


@dataclass
class FakeEventOutput:
    topic: str
    count: int = 0

    def matched(self) -> int:
        return 99


# ---------------------------------------------------------------- the network
class Net:
    """Delivers, in the order sent, what the master and the members send each other. The
    master steps only when a test asks (:func:`run_until`), one tick at a time."""

    def __init__(self) -> None:
        self.queue: deque[Callable[[], None]] = deque()
        self.readers: dict[str, list[Any]] = {}      # state topic -> inputs
        self.event_readers: dict[str, list[tuple[FakeEvents, Any]]] = {}
        self.members: dict[str, LockstepMember] = {}
        self.master: LockstepMaster | None = None
        self.dones: list[Done] = []
        self.epochs: list[Epoch] = []

    def run(self) -> None:
        while self.queue:
            self.queue.popleft()()

    def state(self, topic: str, stamp: int, value: int) -> None:
        for inp, owner in self.readers.get(topic, []):
            def deliver(inp: FakeInput = inp, owner: Any = owner) -> None:
                inp.buffer.put(stamp, value)
                if not isinstance(owner, LockstepMaster):
                    owner.on_input(topic, stamp)
            self.queue.append(deliver)

    def event(self, topic: str, text: str) -> None:
        for ev, member in self.event_readers.get(topic, []):
            def deliver(ev: FakeEvents = ev, member: Any = member) -> None:
                ev.queue.append(text)
                member.on_event()
            self.queue.append(deliver)


class Node:
    """A member with its parts and a cycle (``work(k)``: what the node publishes)."""

    def __init__(self, net: Net, name: str, period: int, inputs: dict[str, int | None],
                 outputs: tuple[str, ...] = (), events_out: tuple[str, ...] = (),
                 events_in: tuple[str, ...] = (),
                 work: Callable[[Node, int], None] | None = None) -> None:
        self.net, self.name = net, name
        self.inputs = {t: FakeInput(t, d) for t, d in inputs.items()}
        self.events = {t: FakeEvents(t) for t in events_in}
        self.event_outputs = {t: FakeEventOutput(t) for t in events_out}
        self.outputs = outputs
        self.work = work
        self.ran: list[int] = []
        self.dones: list[Done] = []
        self.tick_signal_wanted = False
        self.errors: list[str] = []
        self.member = LockstepMember(name, f"{name}-s1", 1000.0 / period,
                                     inputs=list(self.inputs.values()),
                                     events=list(self.events.values()), outputs=outputs,
                                     event_outputs=list(self.event_outputs.values()), port=self)
        net.members[name] = self.member
        for inp in self.inputs.values():
            net.readers.setdefault(inp.topic, []).append((inp, self.member))
        for ev in self.events.values():
            net.event_readers.setdefault(ev.topic, []).append((ev, self.member))

    def publish_event(self, topic: str, text: str) -> None:
        self.event_outputs[topic].count += 1
        self.net.event(topic, text)

    # MemberPort
    def send_join(self, join: Join) -> None:
        master = self.net.master
        assert master is not None
        self.net.queue.append(lambda: master.on_join(join))

    def send_done(self, done: Done) -> None:
        self.dones.append(done)
        self.net.dones.append(done)
        master = self.net.master
        assert master is not None
        self.net.queue.append(lambda: master.on_done(done))

    def run_cycle(self, k: int, t_ns: int) -> None:
        assert t_ns == k * DT
        self.ran.append(k)
        if self.work is not None:
            self.work(self, k)
        for topic in self.outputs:
            self.net.state(topic, t_ns, k)

    def republish(self) -> None:
        for topic in self.outputs:
            self.net.state(topic, self.member.last * DT, self.member.last)

    def want_tick_signal(self, wanted: bool) -> None:
        self.tick_signal_wanted = wanted

    def retry_later(self) -> None:
        raise AssertionError("every event reader is matched here")

    def warn_once(self, key: str, text: str) -> None:
        raise AssertionError(text)

    def error(self, text: str) -> None:
        self.errors.append(text)


class Plant:
    """The master's port: the plant publishes counts at each tick and steps."""

    def __init__(self, net: Net, expect: list[str]) -> None:
        self.net = net
        self.actuation = FakeInput(ACT, 0)
        self.steps: list[int] = []
        self.signals: list[int] = []
        self.logs: list[str] = []
        self.master = LockstepMaster(DT, inputs=[self.actuation], outputs=(COUNTS,),
                                     expect=expect, port=self)
        net.master = self.master
        net.readers.setdefault(ACT, []).append((self.actuation, self.master))

    def publish_epoch(self, epoch: Epoch) -> None:
        self.net.epochs.append(epoch)
        for member in self.net.members.values():
            self.net.queue.append(lambda member=member: member.on_epoch(epoch))

    def publish_tick(self, k: int, t_ns: int, signal: bool) -> None:
        if signal:
            self.signals.append(k)
            for member in self.net.members.values():
                self.net.queue.append(lambda member=member: member.on_tick_signal(t_ns))
        self.net.state(COUNTS, t_ns, k)

    def step(self, k: int) -> None:
        assert self.actuation.stamp == k * DT, "stepped with another tick's actuation"
        self.steps.append(k)

    def info(self, text: str) -> None:
        self.logs.append(text)

    warning = error = info


def servo_graph(net: Net, *, controller_events: bool = True) -> dict[str, Node]:
    """Plant at 1 kHz; encoder, controller, actuator at 1 kHz; a 50 Hz sequencer reading
    the controller's statuses and sending it goals."""
    def encoder(node: Node, k: int) -> None:
        assert node.inputs[COUNTS].value == k                    # the counts of its own tick

    def controller(node: Node, k: int) -> None:
        assert node.inputs[JS].value == k
        if controller_events and k in (5, 30):
            node.publish_event(STATUS, f"status at {k}")

    def sequencer(node: Node, k: int) -> None:
        if k == 20:
            node.publish_event(GOAL, "goal at 20")

    nodes = {
        "encoder": Node(net, "encoder", 1, {COUNTS: 0}, (JS,), work=encoder),
        "controller": Node(net, "controller", 1, {JS: 0}, (CMD,),
                           (STATUS,) if controller_events else (), (GOAL,), work=controller),
        "actuator": Node(net, "actuator", 1, {CMD: 0}, (ACT,)),
        "sequencer": Node(net, "sequencer", 20, {JS: 1}, (), (GOAL,),
                          (STATUS,) if controller_events else (), work=sequencer),
    }
    return nodes


def start(net: Net, nodes: dict[str, Node]) -> Plant:
    plant = Plant(net, sorted(nodes))
    for node in nodes.values():
        node.member.join()
    net.run()
    plant.master.advance(1)        # starts the run: the epoch, tick 0
    net.run()
    return plant


def settle(net: Net, plant: Plant) -> None:
    """Deliver everything and step while the master can, one tick at a time."""
    while True:
        net.run()
        k = plant.master.k
        plant.master.advance(1)
        if plant.master.k == k and not net.queue:
            return


def run_until(net: Net, plant: Plant, k: int) -> None:
    while plant.master.k < k:
        before = plant.master.k
        net.run()
        plant.master.advance(1)
        if plant.master.k == before and not net.queue:
            raise AssertionError(f"stalled at tick {before}")


# ---------------------------------------------------------------- tests
def test_the_run_starts_when_every_expected_member_joined():
    net = Net()
    nodes = servo_graph(net)
    plant = Plant(net, sorted(nodes))
    for name in ("encoder", "controller", "actuator"):
        nodes[name].member.join()
    net.run()
    plant.master.advance(1)
    assert not plant.master.started and net.epochs == []
    nodes["sequencer"].member.join()
    net.run()
    plant.master.advance(1)
    assert plant.master.started and net.epochs[0].version == 1
    assert sorted(net.epochs[0].members) == sorted([MASTER, "actuator", "controller", "encoder",
                                                    "sequencer"])


def test_every_member_runs_every_tick_it_is_due_at_once_in_order():
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    run_until(net, plant, 100)
    assert plant.steps == list(range(plant.master.k))
    for name in ("encoder", "controller", "actuator"):
        assert nodes[name].ran[:100] == list(range(100)), name
    assert nodes["sequencer"].ran[:5] == [0, 20, 40, 60, 80]


def test_the_controller_sends_a_done_only_before_each_sequencer_cycle():
    """Issue 12: no Done without information. Besides its acknowledgements of new epochs,
    the 1 kHz controller reports at 19, 39, 59, 79 only (its status counts, which the
    sequencer's next cycle reads); the encoder and the actuator never (implied)."""
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    run_until(net, plant, 80)
    assert reports(nodes["controller"]) == [19, 39, 59, 79]
    assert reports(nodes["encoder"]) == [] and reports(nodes["actuator"]) == []
    assert reports(nodes["sequencer"]) == [0, 20, 40, 60]       # its goals: every cycle


def reports(node: Node) -> list[int]:
    """The ticks of ``node``'s Dones that acknowledge no new epoch: tick reports."""
    out, epoch = [], 0
    for d in node.dones:
        if d.epoch == epoch and d.tick >= 0:
            out.append(d.tick)
        epoch = max(epoch, d.epoch)
    return out


def test_events_land_at_the_first_cycle_after_the_tick_they_were_sent_in():
    """The controller's statuses of ticks 5 and 30 reach the sequencer's cycles at 20 and
    40; the sequencer's goal of tick 20 reaches the controller's cycle at 21, whatever the
    order in which the network delivers them."""
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    seen_at: dict[str, list[tuple[int, str]]] = {"controller": [], "sequencer": []}

    def watch(name: str, topic: str) -> None:
        node = nodes[name]
        inner = node.work

        def work(node: Node, k: int) -> None:
            for text in node.events[topic].seen[len(seen_at[name]):]:
                seen_at[name].append((k, text))
            if inner is not None:
                inner(node, k)
        node.work = work

    watch("controller", GOAL)
    watch("sequencer", STATUS)
    run_until(net, plant, 60)
    assert seen_at["sequencer"] == [(20, "status at 5"), (40, "status at 30")]
    assert seen_at["controller"] == [(21, "goal at 20")]


def test_a_hold_stops_the_master_until_released():
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    run_until(net, plant, 10)
    nodes["sequencer"].member.hold(True)
    net.run()
    k = plant.master.k
    assert "sequencer" in plant.master.holds
    settle(net, plant)
    assert plant.master.k == k
    nodes["sequencer"].member.hold(False)
    run_until(net, plant, k + 10)


def test_the_master_waits_for_the_actuation_of_the_tick():
    """The actuator is held back: the plant publishes tick k and does not step; once the
    actuation of k arrives it steps with exactly that one."""
    net = Net()
    nodes = servo_graph(net)
    actuator = nodes["actuator"]
    held: list[Callable[[], None]] = []
    original = net.state

    def state(topic: str, stamp: int, value: int) -> None:
        if topic == ACT and stamp == 7 * DT and not held:
            held.append(lambda: original(topic, stamp, value))
            return
        original(topic, stamp, value)

    net.state = state        # type: ignore[method-assign]
    plant = start(net, nodes)
    settle(net, plant)
    assert plant.master.k == 7 and actuator.ran[-1] == 7 and plant.steps == list(range(7))
    held[0]()
    run_until(net, plant, 20)
    assert plant.steps[:20] == list(range(20))


def test_a_join_at_an_odd_rate_is_refused_with_the_reason():
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    odd = Node(net, "odd", 1, {JS: 0})
    odd.member.rate_hz = 300.0
    odd.member.join()
    run_until(net, plant, 5)
    assert "odd" not in plant.master.members
    assert "rate 300 Hz does not divide the plant rate 1000 Hz" in plant.master.refused["odd"]
    assert odd.member.refused == plant.master.refused["odd"]
    assert odd.errors == [f"lockstep: the plant refused this node: {odd.member.refused}"]


def test_a_member_that_leaves_is_taken_out_at_the_next_boundary_the_master_sees():
    net = Net()
    nodes = servo_graph(net, controller_events=False)
    plant = start(net, nodes)
    run_until(net, plant, 30)
    nodes["controller"].member.leave()
    net.run()
    k = plant.master.k
    assert "controller" in plant.master.members          # until the next tick boundary
    run_until(net, plant, k + 1)
    net.run()
    assert "controller" not in plant.master.members
    assert not nodes["controller"].member.admitted and nodes["controller"].ran[-1] == k
    assert nodes["actuator"].tick_signal_wanted        # no delay-0 producer of its input now


def test_a_stall_is_said_once_and_again_only_when_what_it_waits_for_changes():
    """Issue 13: the plant logged "no progress" every lockstep_resend_s while the sequencer
    held an idle run. Now: once, again when the reason changes, and once when it steps."""
    net = Net()
    nodes = servo_graph(net, controller_events=False)
    plant = start(net, nodes)
    run_until(net, plant, 10)
    nodes["sequencer"].member.hold(True)
    net.run()
    plant.master.advance(1)
    net.run()
    k = plant.master.k
    for second in range(1, 31):                          # 30 s held, checked every second
        plant.master.check_stall(float(second), 1.0)
        net.run()
    stalls = [line for line in plant.logs if "no progress" in line]
    assert len(stalls) == 1, stalls
    assert f"no progress at tick {k} for 1.0 s" in stalls[0] and "hold ['sequencer']" in stalls[0]
    nodes["sequencer"].member.hold(False)
    net.run()
    run_until(net, plant, k + 5)
    plant.master.check_stall(31.0, 1.0)
    assert plant.logs[-1] == f"lockstep: progress again (tick {plant.master.k})"
    nodes["sequencer"].member.hold(True)                 # held again: said again
    net.run()
    plant.master.advance(1)
    net.run()
    for second in range(32, 40):
        plant.master.check_stall(float(second), 1.0)
        net.run()
    assert len([line for line in plant.logs if "no progress" in line]) == 2


def test_a_restarted_event_publisher_leaves_no_drift_in_its_readers_counts():
    """Issue 13: a publisher killed between publishing an event and reporting it in a Done
    (its last status) left its reader one event ahead of the counts for good: every later
    event was applied one event late. The master tells the readers that the topic's
    publisher restarted; they take what they received as counted, and the next event of the
    new session is applied at its own tick."""
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    run_until(net, plant, 12)
    seq = nodes["sequencer"]
    old = nodes["controller"]
    old.publish_event(STATUS, "last words")        # sent, never counted: it is killed
    net.run()
    net.members.pop("controller")
    for table in (net.readers, net.event_readers):
        for topic, readers in table.items():
            table[topic] = [(r, m) for r, m in readers if m is not old.member]
    k_new = [0]

    def works(node: Node, k: int) -> None:
        if k == k_new[0]:
            node.publish_event(STATUS, f"new at {k}")

    again = Node(net, "controller", 1, {JS: 0}, (CMD,), (STATUS,), (GOAL,), work=works)
    again.member.session = "controller-s2"
    again.member.join()
    net.run()
    k = plant.master.k
    k_new[0] = k + 10
    run_until(net, plant, k + 60)
    assert plant.master.schedule.epoch.restarts == {STATUS: 1}
    first = next(t for t in seq.ran if t > k_new[0])   # its first cycle after the event
    assert seq.events[STATUS].seen == ["status at 5", "last words", f"new at {k_new[0]}"]
    assert seq.events[STATUS].pending == 0 and first <= k + 40


def test_a_restarted_member_gets_the_tick_resent():
    """The encoder comes back with a new session: the master resends the epoch and the
    tick's outputs, and the new encoder runs from the tick the run waited at."""
    net = Net()
    nodes = servo_graph(net)
    plant = start(net, nodes)
    run_until(net, plant, 15)
    old = nodes["encoder"]
    net.members.pop("encoder")
    net.readers[COUNTS] = []
    again = Node(net, "encoder", 1, {COUNTS: 0}, (JS,))
    again.member.session = "encoder-s2"
    again.member.join()
    k = plant.master.k
    run_until(net, plant, k + 10)
    assert any("encoder restarted" in line for line in plant.logs)
    assert again.ran[0] in (k, k + 1) and again.ran == list(range(again.ran[0],
                                                               again.ran[0] + len(again.ran)))
    assert old.ran[-1] < again.ran[0]
