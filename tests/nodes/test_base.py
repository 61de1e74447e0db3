"""The node base (uarm_ros.nodes.base, .drivers): contained callbacks, the input-triggered
cycle, the age of a state input, parameters checked at run time as at start. Nodes on a
real executor where the behaviour is about spinning; waits are on conditions."""

from __future__ import annotations

import json
import math
import re
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from tests.msgs.ros_env import spin_until
from uarm_msgs_py.convert import actuation_to_msg, counts_to_msg, msg_to_actuation
from uarm_msgs_py.names import ACTUATOR_STATUS, CONTROLLER_ACTUATION, ENCODER_COUNTS, JOINT_STATES
from uarm_msgs_py.qos import STATE_LOG_QOS, STATE_QOS, STATUS_QOS
from uarm_ros.nodes.actuator_node import ActuatorNode
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.drivers import SILENCE_CYCLES
from uarm_ros.nodes.encoder_node import EncoderNode
from uarm_ros.nodes.params import ParamError, ParamSpec, rate_spec
from uarm_ros.nodes.registry import NODES
from uarm_ros.nodes.run import make_executor


class Faulty(UarmNode):
    """Raises where a test asks: in its cycle, an event handler, a subscription callback,
    a parameter check or reaction."""

    NAME = "faulty"
    PARAMS = (rate_spec(200.0), ParamSpec("gain", 1.0, "a parameter whose checks can raise"))

    def setup(self) -> None:
        self.raise_in_cycle: BaseException | None = None
        self.handled: list[str] = []
        self.events_in = self.event_input("/faulty/events", String, self._on_event)
        self.create_subscription(String, "/faulty/raw", self._on_raw, 10)
        self.raw: list[str] = []
        self.service = self.create_service(Trigger, "/faulty/trigger", self._serve)

    def cycle(self, tick: Tick) -> None:
        if self.raise_in_cycle is not None:
            exc, self.raise_in_cycle = self.raise_in_cycle, None
            raise exc

    def _on_event(self, msg: String) -> None:
        if msg.data == "boom":
            raise KeyError("no such thing")
        self.handled.append(msg.data)

    def _on_raw(self, msg: String) -> None:
        self.raw.append(msg.data)
        if msg.data == "boom":
            raise ValueError("x" * 5000)

    def _serve(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        raise ZeroDivisionError("division by zero")

    def check_parameters(self, values: dict) -> str | None:
        if values["gain"] == 13.0:
            raise RuntimeError("unlucky")
        return None

    def on_parameters(self, changed: dict) -> None:
        if self.p.gain == 7.0:
            raise ArithmeticError("seven")


@pytest.fixture
def executor(ctx):
    ex = make_executor(ctx)
    yield ex
    ex.shutdown()


def test_an_exception_in_a_cycle_is_logged_once_counted_and_the_node_goes_on(ctx, executor):
    """Issue 13: a RecursionError from a timer callback made bringup exit."""
    node = Faulty(context=ctx)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: node.stats.cycles >= 5)
        node.raise_in_cycle = RecursionError("maximum recursion depth exceeded")
        assert spin_until(executor, lambda: node.faults.get("cycle") == 1)
        n = node.stats.cycles
        node.raise_in_cycle = RecursionError("again")
        assert spin_until(executor, lambda: node.faults.get("cycle") == 2
                          and node.stats.cycles >= n + 10)       # it went on cycling
        assert [k for k in node._warned if k.startswith("fault:")] == [
            "fault:cycle:RecursionError"]                        # logged once per kind
    finally:
        executor.remove_node(node)
        node.destroy_node()


def test_a_cycling_node_beats_when_its_diagnostics_timer_is_late(ctx, executor):
    """The heartbeat (diagnostics, 1 Hz timer) also comes from the cycle once the timer has
    not published for DIAGNOSTICS_LATE_S: a live node is never taken for dead because its
    timer lags (here the timer is cancelled outright)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from uarm_msgs_py.names import DIAGNOSTICS
    from uarm_ros.nodes.base import DIAGNOSTICS_LATE_S

    t0 = time.monotonic()
    node = Faulty(context=ctx)
    node._diag_timer.cancel()
    listener = Node("beats", context=ctx)
    beats: list[float] = []
    listener.create_subscription(DiagnosticArray, DIAGNOSTICS, lambda m: beats.extend(
        time.monotonic() for st in m.status if st.name == "faulty"), STATE_LOG_QOS)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        assert spin_until(executor, lambda: len(beats) >= 2, timeout=10)
        assert node.stats.cycles > 0
        assert beats[0] - t0 >= DIAGNOSTICS_LATE_S              # not from the timer
        assert beats[1] - beats[0] == pytest.approx(DIAGNOSTICS_LATE_S, abs=0.5)
    finally:
        executor.remove_node(node)
        executor.remove_node(listener)
        node.destroy_node()
        listener.destroy_node()


def test_event_handlers_and_subscriptions_are_contained_message_by_message(ctx, executor):
    node = Faulty(context=ctx)
    user = Node("faulty_user", context=ctx)
    executor.add_node(node)
    executor.add_node(user)
    events = user.create_publisher(String, "/faulty/events", 10)
    raw = user.create_publisher(String, "/faulty/raw", 10)
    try:
        assert spin_until(executor, lambda: events.get_subscription_count() > 0
                          and raw.get_subscription_count() > 0)
        for text in ("a", "boom", "b"):
            events.publish(String(data=text))
            raw.publish(String(data=text))
        assert spin_until(executor, lambda: node.handled == ["a", "b"] and len(node.raw) == 3)
        assert node.faults == {"event /faulty/events": 1, "subscription /faulty/raw": 1}
    finally:
        executor.remove_node(node)
        executor.remove_node(user)
        node.destroy_node()
        user.destroy_node()


def test_a_fault_log_quotes_a_short_excerpt_of_a_huge_message(ctx):
    node = Faulty(context=ctx)
    logged: list[str] = []
    node.get_logger = lambda: type("L", (), {"error": lambda self, t: logged.append(t)})()
    try:
        node.fault("subscription /faulty/raw", ValueError("x" * 5000))
        assert len(logged) == 1 and "... (5000 characters)" in logged[0]
        assert len(logged[0]) < 600
    finally:
        node.destroy_node()


def test_a_service_callback_that_raises_answers_the_default_response(ctx, executor):
    node = Faulty(context=ctx)
    user = Node("faulty_client", context=ctx)
    executor.add_node(node)
    executor.add_node(user)
    client = user.create_client(Trigger, "/faulty/trigger")
    try:
        assert spin_until(executor, client.service_is_ready)
        future = client.call_async(Trigger.Request())
        assert spin_until(executor, future.done)
        assert future.result().success is False
        assert node.faults == {"service /faulty/trigger": 1}
    finally:
        executor.remove_node(node)
        executor.remove_node(user)
        node.destroy_node()
        user.destroy_node()


def test_parameter_callbacks_that_raise_refuse_or_are_contained(ctx):
    node = Faulty(context=ctx)
    try:
        [r] = node.set_parameters([Parameter("gain", value=13.0)])
        assert not r.successful
        assert r.reason == "refused: the check raised RuntimeError: unlucky"
        assert node.p.gain == 1.0
        [r] = node.set_parameters([Parameter("gain", value=7.0)])   # accepted; reaction raised
        assert r.successful and node.p.gain == 7.0
        assert node.faults == {"parameters": 2}
    finally:
        node.destroy_node()


# ---------------------------------------------------------------- input-triggered cycles
def test_an_input_triggered_node_cycles_once_per_arrival_and_on_its_own_clock_in_silence(
        ctx, executor):
    """The encoder with trigger: input publishes one joint state per counts message, at
    once; when the counts stop, a cycle runs every SILENCE_CYCLES periods anyway."""
    enc = EncoderNode(context=ctx, overrides={"rate_hz": 1000.0, "trigger": "input"})
    user = Node("counts_source", context=ctx)
    seen: list[JointState] = []
    user.create_subscription(JointState, JOINT_STATES, seen.append, STATE_LOG_QOS)
    pub = user.create_publisher(JointState, ENCODER_COUNTS, STATE_QOS)
    executor.add_node(enc)
    executor.add_node(user)
    try:
        assert enc.driver.kind == "input"
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                          and enc.joint_states.matched() > 0)
        t0 = time.time_ns()
        for i in range(20):
            pub.publish(counts_to_msg(np.array([i, 0, 0]), t0 + i * 1_000_000,
                                      tau=np.zeros(3)))
            assert spin_until(executor, lambda i=i: enc.published == i + 1, timeout=5)
        assert spin_until(executor, lambda: len(seen) == 20)
        assert [m.header.stamp.nanosec for m in seen] == [
            (t0 + i * 1_000_000) % 1_000_000_000 for i in range(20)]
        cycles = enc.stats.cycles
        silence = SILENCE_CYCLES / 1000.0
        start = time.monotonic()
        assert spin_until(executor, lambda: enc.stats.cycles >= cycles + 5, timeout=10)
        assert time.monotonic() - start >= 4 * silence       # on its own clock, not faster
        assert enc.published == 20                           # nothing new to publish
    finally:
        for n in (enc, user):
            executor.remove_node(n)
            n.destroy_node()


def test_with_trigger_input_the_watchdog_still_fires_when_commands_stop(ctx, executor):
    """Commands at 1 kHz for 0.2 s, then none: the actuator, cycling on its commands,
    engages every brake from its own clock within the timeout and a silence period
    (20 ms + 5 ms here; 80 ms allowed for a loaded machine), as its status says."""
    act = ActuatorNode(context=ctx, overrides={"rate_hz": 1000.0, "trigger": "input",
                                               "watchdog_cycles": 20})
    user = Node("command_source", context=ctx)
    outputs: list = []
    statuses: list[dict] = []
    user.create_subscription(JointState, "/uarm/actuator/actuation",
                             lambda m: outputs.append(msg_to_actuation(m, 3)), STATE_LOG_QOS)
    user.create_subscription(String, ACTUATOR_STATUS, lambda m: statuses.append(json.loads(m.data)),
                             STATUS_QOS)
    pub = user.create_publisher(JointState, CONTROLLER_ACTUATION, STATE_QOS)
    sent = [0]
    start = [0.0]

    def send() -> None:
        if time.monotonic() - start[0] < 0.2:
            pub.publish(actuation_to_msg(np.array([1.0, 0, 0]), np.array([False, True, True]),
                                         time.time_ns()))
            sent[0] += 1

    executor.add_node(act)
    executor.add_node(user)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                          and act.actuation.matched() > 0)
        start[0] = time.monotonic()
        user.create_timer(0.001, send)
        assert spin_until(executor, lambda: act.trips == 1 and outputs[-1].tau[0] == 0.0
                          and statuses[-1]["watchdog"] == "tripped", timeout=10)
        assert sum(a.tau[0] == 1.0 for a in outputs) > 50             # it forwarded them
        assert msg_to_actuation(act.actuation.last, 3).brakes.tolist() == [False, True, True]
        age = float(re.match(r"no command for ([0-9.]+) s", statuses[-1]["message"])[1])
        assert 0.02 <= age < 0.08
        assert sent[0] > 50 and act.stats.cycles >= sent[0] // 2
    finally:
        for n in (act, user):
            executor.remove_node(n)
            n.destroy_node()


# ---------------------------------------------------------------- the age of an input
def test_a_state_input_knows_the_age_of_its_value(make):
    act = make(ActuatorNode)
    assert act.command.age_s(10**18) == math.inf                # nothing received
    act.command.receive(actuation_to_msg(np.zeros(3), np.zeros(3, bool), 5_000_000_000))
    act.run_cycle(Tick(0, act.now_ns(), 0.0))
    arrival = act.command.time_ns
    assert act.command.stamp_ns == 5_000_000_000                   # the message's stamp
    assert abs(arrival - time.time_ns()) < 1e9                     # received: the node clock
    assert act.command.age_s(arrival + 250_000_000) == pytest.approx(0.25)


# ---------------------------------------------------------------- parameters at run time
def out_of_range(spec: ParamSpec):
    """A value each check of ``spec`` refuses, or None."""
    if spec.choices:
        return "bogus"
    if spec.kind not in ("int", "float"):
        return None
    if spec.hi is not None:
        return spec.hi * 10 if spec.kind == "float" else int(spec.hi) + 1
    if spec.lo is not None:
        return spec.lo - 1
    if spec.check is not None:
        return -1.0 if spec.kind == "float" else -1
    return None


@pytest.mark.parametrize("name", list(NODES))
def test_every_range_is_checked_at_run_time_as_at_start(make, ctx, name):
    """Issue 13: rate_hz 1e9 was accepted at run time. For every node and every parameter
    that may change at run time, a value out of its range is refused with the same reason
    at start (ParamError) and at run time (the set's reason), and changes nothing."""
    cls = NODES[name].load()
    node = make(cls)
    checked = []
    for spec in cls.PARAMS:
        bad = out_of_range(spec)
        if spec.read_only or bad is None or spec.reason(spec.coerce(bad)) is None:
            continue
        reason = spec.reason(spec.coerce(bad))
        with pytest.raises(ParamError, match=re.escape(reason)):
            cls(context=ctx, overrides={spec.name: bad})
        before = node.get_parameter(spec.name).value
        [r] = node.set_parameters([Parameter(spec.name, value=bad)])
        assert not r.successful and r.reason == reason, spec.name
        assert node.get_parameter(spec.name).value == before
        checked.append(spec.name)
    rate_fixed = next(s for s in cls.PARAMS if s.name == "rate_hz").read_only    # the plant's
    assert checked and ("rate_hz" in checked or rate_fixed)


class Stops(UarmNode):
    """Records its on_stop; its setup raises when asked (``fail``)."""

    NAME = "stops"
    PARAMS = (rate_spec(100.0), ParamSpec("fail", False, "raise in setup"))
    stopped_calls: list[str] = []

    def setup(self) -> None:
        if self.p.fail:
            raise RuntimeError("setup failed on purpose")

    def cycle(self, tick: Tick) -> None:
        return

    def on_stop(self) -> None:
        Stops.stopped_calls.append(self.get_name())


def test_stop_skips_on_stop_when_setup_never_finished(ctx):
    """Issue 13: on_stop ran on a node whose setup had raised (the plant's on_stop then
    failed on attributes setup never made, a traceback after the one-line error)."""
    Stops.stopped_calls.clear()
    node = Stops.__new__(Stops)
    with pytest.raises(RuntimeError, match="setup failed on purpose"):
        Stops.__init__(node, context=ctx, overrides={"fail": True})
    node.stop()
    assert Stops.stopped_calls == [] and node.stopped
    node.destroy_node()
    ok = Stops(context=ctx)
    ok.stop()
    assert Stops.stopped_calls == ["stops"]
    ok.destroy_node()
    assert Stops.stopped_calls == ["stops"]                # once (stop is idempotent)


def test_graph_remove_without_stop_runs_no_on_stop(ctx, tmp_path):
    """Issue 13: Graph.remove(name, stop=False) still ran on_stop (through destroy_node), so
    a test of a SIGKILL got the actuator's last safe command all the same."""
    from tests.integration.session import write_config
    from uarm_ros.nodes.bringup import Graph

    with Graph(["actuator"], config=str(write_config(tmp_path / "g.yaml")), lockstep=False,
               context=ctx) as g:
        act = g["actuator"]
        calls: list[str] = []
        act.on_stop = lambda: calls.append("on_stop")
        sent = act.actuation.count
        g.remove("actuator", stop=False)
        assert calls == [] and act.stopped
        assert act.actuation.count == sent                 # no last command either
        g.add("actuator")
        act2 = g["actuator"]
        act2.on_stop = lambda: calls.append("on_stop 2")
        g.remove("actuator")
        assert calls == ["on_stop 2"]
