"""The base of every node of the graph: parameters from specs, inputs and outputs, one cycle
driver, and callbacks that no input can break.

A node of the graph is a thin :class:`UarmNode` subclass (ros2/examples style): it declares
its parameters (``PARAMS``), builds its core objects and its inputs and outputs in
:meth:`UarmNode.setup`, and does one module cycle in :meth:`UarmNode.cycle`. It never
sleeps and never loops: its *cycle driver* (:mod:`uarm_ros.nodes.drivers`) calls ``cycle``:

- ``timer``: a timer at ``rate_hz`` on the node's clock (the Chimera-faithful set-up:
  every module at its own frequency);
- ``input``: the arrival of a new message on the node's trigger input (a state input
  declared with ``trigger=True``: the encoder's counts, the controller's joint states,
  the actuator's commands) runs the cycle at once, at most one per ``rate_hz`` period of
  the message stamps; while that input is silent a timer on the node's own clock runs a
  cycle every ``SILENCE_CYCLES`` periods, so the node's safety duties go on (the
  actuator's watchdog trips, the controller sees its state age). Nodes with a trigger
  input declare the ``trigger`` parameter (:func:`uarm_ros.nodes.params.trigger_spec`);
- lockstep (``lockstep=True``): the cycle of each tick the node is due at, once that
  tick's inputs are in (:mod:`uarm_ros.lockstep`); the plant is the master.

Lifecycle::

    node = EncoderNode(context=ctx, overrides={"rate_hz": 500.0}, lockstep=False)
        # 1. parameters declared from PARAMS (overrides validated: a bad one raises
        #    ParamError with the reason); the cycle driver chosen
        # 2. setup(): the subclass creates its core objects, inputs and outputs
        # 3. the driver starts (a timer, or waiting for the trigger input, or joining the
        #    lockstep run)
    executor.add_node(node); executor.spin() ...
    node.stop()          # on_stop() (the actuator engages the brakes), then no more cycles
    node.destroy_node()  # stop() if not yet done

Each cycle:

1. every :class:`StateInput` takes its value for the cycle (``value``, ``stamp_ns``,
   ``time_ns``: when it was received on the node's clock, ``fresh``: a new message since
   the previous cycle; :meth:`StateInput.age_s` tells a stale input);
2. every :class:`EventInput` applies its pending events (its handler runs for each);
3. ``cycle(tick)`` runs; it publishes through :class:`Output` objects.

Contained callbacks: every callback of the node -- its timers, subscriptions and
services (made through ``create_timer``/``create_subscription``/``create_service`` of the
node, which wrap them), each event handler, the cycle, the lockstep protocol's callbacks,
the parameter callbacks -- runs inside :meth:`UarmNode.contained`: an exception is logged
once per place and kind with its cause, counted (``faults`` in the diagnostics), and the
node goes on; the executor never sees it. A cycle that raised is followed by
:meth:`UarmNode.on_cycle_error` (the actuator sends the safe command).

Parameters: ``self.p.<name>`` holds the current values. A set request is validated by
each spec (the same checks as at start: type, range, choices), then by
:meth:`UarmNode.check_parameters` (cross-parameter rules); a refusal returns the reason to
the caller and changes nothing. After a change :meth:`UarmNode.on_parameters` runs;
``rate_hz`` changes the cycle's period at once (in lockstep the node joins again with the
new rate, admitted at the next tick boundary). Every node publishes its cycle statistics
on ``/uarm/diagnostics`` once a second, with its instance (``host:pid:k``) as the status's
``hardware_id``: the sequencer tells two processes under one name apart by it
(:mod:`uarm_ros.nodes.instances`).

Lockstep: ``tick.t`` is exactly ``k dt``, and the node's ROS clock (``get_clock()``,
timers on it) is simulated time, set to ``t_k`` before the cycle of tick ``k``; it does
not listen to ``/clock`` (``use_sim_time`` stays false). :meth:`UarmNode.lockstep_hold`
and :meth:`UarmNode.lockstep_leave` are for nodes that pause the run (a sequencer with
nothing to do) or stop taking part. An event output (``output(..., event=True)``) is
published from ``cycle`` (or while holding the run, before releasing it).
"""

from __future__ import annotations

import math
import time
import traceback
from collections import deque
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Generic, NamedTuple, TypeVar

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from uarm_msgs_py import qos as Q
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.names import DIAGNOSTICS
from uarm_ros.lockstep import TickBuffer
from uarm_ros.nodes.instances import instance_id
from uarm_ros.nodes.params import ParamError, ParamSpec

if TYPE_CHECKING:
    from uarm_ros.nodes.drivers import Driver
    from uarm_ros.nodes.local_bus import LocalBus

T = TypeVar("T")
R = TypeVar("R")
_NS = 1_000_000_000
_PTYPE = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
          "float": ParameterType.PARAMETER_DOUBLE, "str": ParameterType.PARAMETER_STRING,
          "bool[]": ParameterType.PARAMETER_BOOL_ARRAY,
          "int[]": ParameterType.PARAMETER_INTEGER_ARRAY,
          "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
          "str[]": ParameterType.PARAMETER_STRING_ARRAY}
USE_SIM_TIME = "use_sim_time"
FAULT_TEXT_CHARS = 300
DIAGNOSTICS_LATE_S = 1.5
"""s: a cycle publishes the diagnostics (the node's heartbeat) when the 1 Hz timer has not for
this long. Seen once in a loaded full test run: the sequencer took the live encoder, busy with
its input-triggered 1 kHz cycle, for dead (no heartbeat for 3 s); the cause was not
confirmed, so whatever delays the timer, a node that cycles keeps beating."""
"""Most characters of an exception's message quoted in a fault's log line."""


def ns_to_stamp(ns: int) -> Time:
    sec, nanosec = divmod(ns, _NS)
    return Time(sec=sec, nanosec=nanosec)


class Tick(NamedTuple):
    """The time of one cycle: ``k`` (lockstep: the tick; real time: the cycle count),
    ``t_ns`` (the node's clock: simulated in lockstep) and ``t`` = ``t_ns`` in seconds."""

    k: int
    t_ns: int
    t: float

    @property
    def stamp(self) -> Time:
        return ns_to_stamp(self.t_ns)


class Params:
    """The current parameter values as attributes (``node.p.rate_hz``)."""

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.__dict__.update(values)

    def __getattr__(self, name: str) -> Any:   # only for names not set (and for typing)
        raise AttributeError(f"no parameter {name!r}; declared: {sorted(self.__dict__)}")

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def __repr__(self) -> str:
        return f"Params({self.__dict__})"


class StateInput(Generic[T]):
    """A state variable read by the node: the latest value wins (real time); in lockstep,
    the value of the tick the protocol says (``delay`` 0 or 1; None: never waited for).

    ``convert(msg)`` turns a message into the core's value (the uarm_msgs_py converters);
    a message it refuses (MessageError) is dropped and counted in ``refused`` with the
    reason in ``error``. For the cycle: ``value``, its ``stamp_ns`` (the message's stamp),
    ``time_ns`` (when it was received, on the node's clock: its arrival in real time, its
    stamp in lockstep), ``fresh`` (new since the previous cycle). ``trigger``: the input
    whose arrival runs the cycle of an input-triggered node."""

    def __init__(self, node: UarmNode, topic: str, msgtype: type, convert: Callable[[Any], T],
                 delay: int | None, qos: QoSProfile | None, trigger: bool) -> None:
        self.node, self.topic, self.convert = node, topic, convert
        self.delay, self.trigger = delay, trigger
        self.value: T | None = None
        self.stamp_ns = -1
        self.time_ns = -1
        self.fresh = False
        self.received = 0
        self.refused = 0
        self.error = ""
        self._latest: T | None = None
        self._latest_stamp = -1
        self._latest_arrival = -1
        self._taken = 0
        lockstep = node.lockstep and delay is not None
        self.buffer: TickBuffer[T] | None = TickBuffer() if lockstep else None
        self._msgtype = msgtype
        self._qos = qos if qos is not None else (Q.LOCKSTEP_INPUT_QOS if lockstep
                                                  else Q.qos_for(topic))
        self.sub: Any = None
        self.deliver = node.contained(f"subscription {topic}", self.receive)
        if node.bus is not None:
            node.bus.add_input(self)          # DDS only while no local producer has the topic
        else:
            self.attach_dds()

    def attach_dds(self) -> None:
        """Subscribe on DDS (unless subscribed)."""
        if self.sub is None:
            self.sub = self.node.create_subscription(self._msgtype, self.topic, self.receive,
                                                     self._qos)

    def detach_dds(self) -> None:
        """Drop the DDS subscription (a local producer delivers the topic)."""
        if self.sub is not None:
            self.node.destroy_subscription(self.sub)
            self.sub = None

    def receive(self, msg: Any) -> None:
        """A message arrived (the subscription's callback; tests call it directly)."""
        try:
            value = self.convert(msg)
        except MessageError as exc:
            self.refused += 1
            self.error = str(exc)
            self.node.warn_once(f"refused:{self.topic}", f"{self.topic}: message refused: {exc}")
            return
        s = msg.header.stamp
        stamp = s.sec * _NS + s.nanosec
        self.received += 1
        if self.buffer is not None:
            self.buffer.put(stamp, value)
        else:
            self._latest, self._latest_stamp = value, stamp
            self._latest_arrival = self.node.now_ns()
        self.node.driver.on_input(self, stamp)

    @property
    def latest(self) -> T | None:
        """The newest value received (taken or not)."""
        if self.buffer is not None:
            last = self.buffer.latest()
            return None if last is None else last[1]
        return self._latest

    def age_s(self, t_ns: int) -> float:
        """Seconds from the cycle's value's reception to ``t_ns`` on the node's clock
        (infinite before any value)."""
        return math.inf if self.time_ns < 0 else (t_ns - self.time_ns) / _NS

    # ------------------------------------------------------------ taking a value
    def has(self, stamp_ns: int) -> bool:
        return self.buffer is not None and stamp_ns in self.buffer

    def take(self, stamp_ns: int) -> None:
        """Lockstep: the value stamped ``stamp_ns`` becomes the cycle's."""
        assert self.buffer is not None
        self.fresh = stamp_ns != self.stamp_ns
        self.value, self.stamp_ns, self.time_ns = self.buffer.take(stamp_ns), stamp_ns, stamp_ns

    def take_latest(self) -> None:
        """The newest value received becomes the cycle's."""
        if self.buffer is not None:      # lockstep input without a member producer
            last = self.buffer.latest()
            if last is None:
                self.fresh = False
            else:
                self.fresh = last[0] != self.stamp_ns
                self.value, self.stamp_ns, self.time_ns = last[1], last[0], last[0]
            return
        self.fresh = self.received != self._taken
        self._taken = self.received
        self.value, self.stamp_ns = self._latest, self._latest_stamp
        self.time_ns = self._latest_arrival


class EventInput:
    """Event messages (commands, requests) the node applies at the start of its next cycle,
    in the order received, by calling ``handler(msg)`` for each. In lockstep, exactly the
    events the protocol counts for the cycle. A handler that raises MessageError refuses
    its message (reported once per topic, counted in ``refused``); any other exception is
    a fault (contained, counted); either way the next event is applied."""

    def __init__(self, node: UarmNode, topic: str, msgtype: type,
                 handler: Callable[[Any], None], qos: QoSProfile | None) -> None:
        self.node, self.topic, self.handler = node, topic, handler
        self.received = 0
        self.applied = 0
        self.refused = 0
        self._queue: deque[Any] = deque()
        self.sub = node.create_subscription(msgtype, topic, self.receive,
                                            qos if qos is not None else Q.COMMAND_QOS)

    def receive(self, msg: Any) -> None:
        """A message arrived (the subscription's callback; tests call it directly)."""
        self._queue.append(msg)
        self.received += 1
        self.node.driver.on_event()

    @property
    def pending(self) -> int:
        return len(self._queue)

    def apply(self, count: int | None = None) -> None:
        """Hand ``count`` (None: every) pending message to the handler, oldest first."""
        n = len(self._queue) if count is None else count
        node = self.node
        for _ in range(n):
            msg = self._queue.popleft()
            self.applied += 1
            try:
                self.handler(msg)
            except MessageError as exc:
                self.refused += 1
                node.warn_once(f"refused:{self.topic}", f"{self.topic}: event refused: {exc}")
            except Exception as exc:
                node.fault(f"event {self.topic}", exc)


class Subscribers:
    """How many DDS subscriptions match a publisher, asked of DDS once every ``every`` calls
    (about 2 us a question; a subscription matched meanwhile is seen within ``every``
    messages, which DDS discovery itself takes longer than)."""

    def __init__(self, pub: Any, every: int = 8) -> None:
        self.pub, self.every = pub, every
        self._left = 0
        self._count = 0

    def __call__(self) -> int:
        self._left -= 1
        if self._left <= 0:
            self._left = self.every
            self._count = self.pub.get_subscription_count()
        return self._count


class Output:
    """A publisher of the node. State outputs keep their last message (re-published on a
    lockstep resend); event outputs count what they publish (the lockstep Done reports it).
    A state output of a node on a :class:`~uarm_ros.nodes.local_bus.LocalBus` hands each
    message to the bus's readers of its topic, and publishes on DDS only while a
    subscription outside the bus matches it."""

    def __init__(self, node: UarmNode, topic: str, msgtype: type, qos: QoSProfile | None,
                 event: bool, lockstep: bool = True) -> None:
        self.node, self.topic, self.event, self.lockstep = node, topic, event, lockstep
        if qos is None:
            kind_qos = Q.qos_for(topic)
            if node.lockstep and lockstep and not event and kind_qos is Q.STATE_QOS:
                kind_qos = Q.LOCKSTEP_STATE_QOS
            qos = kind_qos
        self.pub: Any = node.create_publisher(msgtype, topic, qos)
        self.subscribers = Subscribers(self.pub)
        self.count = 0
        self.last: Any = None
        local = node.bus is not None and (qos is Q.STATE_QOS or qos is Q.LOCKSTEP_STATE_QOS)
        self._readers = node.bus.readers(topic) if node.bus is not None and local else None
        if node.bus is not None and local:
            node.bus.add_output(self)

    @property
    def wanted(self) -> bool:
        """Anyone reads this output: a reader on the bus, or a DDS subscription matched (as
        :class:`Subscribers` counts them: rclpy's matched events crash the EventsExecutor
        when a node is destroyed, so they are not used)."""
        return bool(self._readers) or self.subscribers() > 0

    def publish(self, msg: Any) -> None:
        readers = self._readers
        if readers is None:
            self.pub.publish(msg)
        else:
            if readers:
                self.node.bus.send(readers, msg)      # type: ignore[union-attr]
            if self.subscribers():
                self.pub.publish(msg)
        if self.event:
            self.count += 1
        else:
            self.last = msg

    def matched(self) -> int:
        """Subscriptions matched with this publisher now (asked of DDS)."""
        return self.pub.get_subscription_count()


class _CycleStats:
    """Cycle counts and durations for the diagnostics."""

    def __init__(self) -> None:
        self.cycles = 0
        self.late = 0
        self.durations: deque[float] = deque(maxlen=2000)
        self._window: deque[float] = deque(maxlen=4000)   # wall times of recent cycles

    def record(self, wall: float, duration: float) -> None:
        self.cycles += 1
        self.durations.append(duration)
        self._window.append(wall)

    def achieved_hz(self, now: float, span: float = 2.0) -> float:
        w = [t for t in self._window if t >= now - span]
        if len(w) < 2:
            return 0.0
        return (len(w) - 1) / (w[-1] - w[0]) if w[-1] > w[0] else 0.0

    def percentile_us(self, q: float) -> float:
        if not self.durations:
            return float("nan")
        d = sorted(self.durations)
        return 1e6 * d[min(len(d) - 1, int(q * len(d)))]


class UarmNode(Node):
    """A node of the graph (see the module docstring). Subclasses set ``NAME`` (the registry
    name and default node name), ``PARAMS`` (including a ``rate_hz`` spec, and a
    ``trigger`` spec when they declare a trigger input), and implement :meth:`setup` and
    :meth:`cycle`."""

    NAME: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[ParamSpec, ...]] = ()
    LOCKSTEP_MASTER: ClassVar[bool] = False

    def __init__(self, *, name: str | None = None, context: Any = None,
                 overrides: Mapping[str, Any] | None = None, lockstep: bool = False,
                 bus: LocalBus | None = None, **node_kw: Any) -> None:
        from uarm_ros.nodes.drivers import make_driver

        self.lockstep = bool(lockstep)
        self.bus = bus
        self._specs = {s.name: s for s in self.PARAMS}
        if "rate_hz" not in self._specs:
            raise TypeError(f"{type(self).__name__}.PARAMS must declare rate_hz")
        given = dict(overrides or {})
        unknown = sorted(set(given) - set(self._specs) - {USE_SIM_TIME})
        if unknown:
            raise ParamError(f"{name or self.NAME}: unknown parameter(s) {unknown}; declared: "
                             f"{sorted(self._specs)}")
        values: dict[str, Any] = {}
        for key, value in given.items():
            if key in self._specs:
                values[key] = self._specs[key].validate(value)   # ParamError with the reason
        plist = [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                 for k, v in values.items()]
        if self.lockstep:
            if given.get(USE_SIM_TIME):
                raise ParamError("use_sim_time: a lockstep node's clock is set by the lockstep "
                                 "ticks (it does not listen to /clock); leave use_sim_time false")
        elif USE_SIM_TIME in given:
            plist.append(Parameter(USE_SIM_TIME, value=bool(given[USE_SIM_TIME])))
        super().__init__(name or self.NAME, context=context, parameter_overrides=plist, **node_kw)
        self._name = self.get_name()
        self._system_clock = not self.lockstep and not self.get_parameter(USE_SIM_TIME).value
        self._warned: set[str] = set()
        self.faults: dict[str, int] = {}
        self._stopped = False
        self.stats = _CycleStats()
        self.inputs: list[StateInput[Any]] = []
        self.events: list[EventInput] = []
        self.outputs: list[Output] = []
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(
            self.contained("parameters", self._after_set_parameters))
        self._declaring = True
        current: dict[str, Any] = {}
        for spec in self.PARAMS:
            p = self.declare_parameter(spec.name, _ros_value(spec.default),
                                       _descriptor(spec))
            current[spec.name] = spec.coerce(_from_ros(p.value))
        self._declaring = False
        self.p = Params(current)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, Q.STATE_QOS)
        self.instance = instance_id()          # the heartbeat's hardware_id (nodes/instances.py)
        self._diag_at = time.perf_counter()
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=self.steady)
        self.driver: Driver = make_driver(self)
        self._set_up = False
        self.setup()
        self._set_up = True
        self.driver.start()

    # ------------------------------------------------------------ for subclasses
    def setup(self) -> None:
        """Create the core objects, inputs and outputs (parameters are in ``self.p``)."""

    def cycle(self, tick: Tick) -> None:
        """One module cycle."""
        raise NotImplementedError

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        """Cross-parameter rules on the values a set would give: None, or the reason."""
        return None

    def on_parameters(self, changed: dict[str, Any]) -> None:
        """After a validated change of ``changed`` (already in ``self.p``)."""

    def on_stop(self) -> None:
        """Before the node stops cycling (the actuator engages the brakes here)."""

    def on_cycle_error(self) -> None:
        """After a cycle that raised (contained): the node's safe reaction, if it has one."""

    def diagnostics(self) -> dict[str, Any]:
        """Node-specific values for ``/uarm/diagnostics``."""
        return {}

    # ------------------------------------------------------------ inputs and outputs
    def state_input(self, topic: str, msgtype: type, convert: Callable[[Any], T], *,
                    delay: int | None = 0, qos: QoSProfile | None = None,
                    trigger: bool = False) -> StateInput[T]:
        """A state input (``delay``: its lockstep delay, 0 or 1, None: never waited for;
        ``trigger``: its arrival runs the cycle when the node's ``trigger`` is ``input``)."""
        if delay not in (0, 1, None):
            raise ValueError(f"delay {delay!r}; allowed: 0, 1 or None")
        if trigger and any(i.trigger for i in self.inputs):
            raise ValueError(f"{topic}: a node has one trigger input at most")
        inp: StateInput[T] = StateInput(self, topic, msgtype, convert, delay, qos, trigger)
        self.inputs.append(inp)
        return inp

    def event_input(self, topic: str, msgtype: type, handler: Callable[[Any], None], *,
                    qos: QoSProfile | None = None) -> EventInput:
        ev = EventInput(self, topic, msgtype, handler, qos)
        self.events.append(ev)
        return ev

    def output(self, topic: str, msgtype: type, *, event: bool = False,
               qos: QoSProfile | None = None, lockstep: bool = True) -> Output:
        """A publisher; ``event``: an event topic; ``lockstep=False``: not declared to the
        lockstep protocol (latched descriptions, diagnostics-like outputs)."""
        out = Output(self, topic, msgtype, qos, event, lockstep)
        self.outputs.append(out)
        return out

    def warn_once(self, key: str, text: str) -> None:
        """Log a warning the first time only (hot paths report without flooding)."""
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text + " (reported once)")

    # ------------------------------------------------------------ contained callbacks
    def fault(self, where: str, exc: BaseException) -> None:
        """Count an exception contained at ``where``; log the first of each kind with its
        cause (the message cut at FAULT_TEXT_CHARS, the innermost frame)."""
        self.faults[where] = self.faults.get(where, 0) + 1
        key = f"fault:{where}:{type(exc).__name__}"
        if key in self._warned:
            return
        self._warned.add(key)
        text = str(exc)
        if len(text) > FAULT_TEXT_CHARS:
            text = f"{text[:FAULT_TEXT_CHARS]}... ({len(text)} characters)"
        frames = traceback.extract_tb(exc.__traceback__)
        at = f" at {frames[-1].filename}:{frames[-1].lineno} ({frames[-1].name})" if frames else ""
        self.get_logger().error(f"{where}: {type(exc).__name__}: {text}{at}; contained, the node "
                                "goes on (reported once per kind; counted in the diagnostics' "
                                "faults)")

    def contained(self, where: str, fn: Callable[..., R], default: Any = None
                  ) -> Callable[..., R]:
        """``fn`` whose exceptions are counted and logged (:meth:`fault`), returning
        ``default`` instead; what every callback of the node runs in. On the way out it
        delivers what the call queued on the node's local bus."""

        def call(*args: Any) -> R:
            try:
                return fn(*args)
            except Exception as exc:
                self.fault(where, exc)
                return default
            finally:
                bus = self.bus
                if bus is not None and bus.pending:
                    bus.drain()

        return call

    def create_subscription(self, msg_type: Any, topic: str, callback: Callable[[Any], None],
                            qos_profile: Any, **kw: Any) -> Any:
        """rclpy's, with the callback contained (one argument: the message)."""
        return super().create_subscription(
            msg_type, topic, self.contained(f"subscription {topic}", callback), qos_profile, **kw)

    def create_timer(self, timer_period_sec: float, callback: Callable[[], Any],
                     *args: Any, **kw: Any) -> Any:
        """rclpy's, with the callback contained."""
        name = getattr(callback, "__name__", "callback")
        return super().create_timer(timer_period_sec, self.contained(f"timer {name}", callback),
                                    *args, **kw)

    def create_service(self, srv_type: Any, srv_name: str, callback: Callable[[Any, Any], Any],
                       **kw: Any) -> Any:
        """rclpy's, with the callback contained (an exception answers the default response)."""
        def serve(request: Any, response: Any) -> Any:
            try:
                return callback(request, response)
            except Exception as exc:
                self.fault(f"service {srv_name}", exc)
                return response

        return super().create_service(srv_type, srv_name, serve, **kw)

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            return self._check_set(params)
        except Exception as exc:
            self.fault("parameters", exc)
            return SetParametersResult(successful=False, reason=f"refused: the check raised "
                                       f"{type(exc).__name__}: {str(exc)[:FAULT_TEXT_CHARS]}")

    def _check_set(self, params: list[Parameter]) -> SetParametersResult:
        merged = dict(self.p.as_dict()) if hasattr(self, "p") else {}
        for param in params:
            spec = self._specs.get(param.name)
            if spec is None:
                if param.name == USE_SIM_TIME and self.lockstep and param.value:
                    return SetParametersResult(
                        successful=False, reason="use_sim_time: a lockstep node's clock is "
                                                 "set by the lockstep ticks; it stays false")
                continue
            if spec.read_only and not self._declaring:
                return SetParametersResult(successful=False,
                                           reason=f"{spec.name}: read-only (set at start)")
            try:
                merged[spec.name] = spec.validate(_from_ros(param.value))
            except ParamError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if not self._declaring:
            why = self.check_parameters(merged)
            if why:
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        for param in params:
            if param.name == USE_SIM_TIME and not self.lockstep:
                self._system_clock = not param.value
        if self._declaring or not hasattr(self, "p"):
            return
        changed = {}
        for param in params:
            spec = self._specs.get(param.name)
            if spec is not None:
                changed[spec.name] = spec.coerce(_from_ros(param.value))
        if not changed:
            return
        self.p.__dict__.update(changed)
        if "rate_hz" in changed:
            self.driver.restart()
        self.on_parameters(changed)

    # ------------------------------------------------------------ cycling
    def now_ns(self) -> int:
        """The node's clock in ns: the system clock read directly when the node runs on it
        (rcl's system time is CLOCK_REALTIME; ``clock.now()`` costs ~6-12 us per call)."""
        if self._system_clock:
            return time.time_ns()
        return self.get_clock().now().nanoseconds

    def run_cycle(self, t: float | Tick) -> None:
        """One real-time cycle at time ``t`` (s, or a Tick): the latest value of every input,
        every pending event, then :meth:`run` (the real-time drivers call it; tests and
        tools drive a node with it without spinning)."""
        tick = t if isinstance(t, Tick) else Tick(self.stats.cycles, round(t * _NS), float(t))
        for inp in self.inputs:
            inp.take_latest()
        for ev in self.events:
            if ev.pending:
                ev.apply()
        self.run(tick)

    def run(self, tick: Tick) -> None:
        """Run the cycle of ``tick`` (contained) and count it."""
        w0 = time.perf_counter()
        try:
            self.cycle(tick)
        except Exception as exc:
            self.fault("cycle", exc)
            self.contained("on_cycle_error", self.on_cycle_error)()
        w1 = time.perf_counter()
        self.stats.record(w1, w1 - w0)
        if w1 - self._diag_at > DIAGNOSTICS_LATE_S:
            self.contained("diagnostics", self._publish_diagnostics)()   # the timer is late

    @property
    def stopped(self) -> bool:
        """:meth:`stop` has run: no more cycles."""
        return self._stopped

    def stop(self) -> None:
        """Run :meth:`on_stop` and stop cycling (idempotent)."""
        if self._stopped:
            return
        try:
            if getattr(self, "_set_up", False):      # not for a node whose setup failed
                self.contained("on_stop", self.on_stop)()
        finally:
            self._stopped = True
            driver = getattr(self, "driver", None)
            if driver is not None:
                driver.stop()

    def abandon(self) -> None:
        """Stop cycling without :meth:`on_stop`, as a SIGKILL leaves a node (no last safe
        command, no final status): what a fault test simulates in one process."""
        self._stopped = True
        driver = getattr(self, "driver", None)
        if driver is not None:
            driver.stop()

    def destroy_node(self) -> None:
        self.stop()
        bus = self.bus
        if bus is not None:
            for out in self.outputs:
                bus.remove_output(out)
            for inp in self.inputs:
                bus.remove_input(inp)
        super().destroy_node()

    # ------------------------------------------------------------ lockstep
    def lockstep_hold(self, hold: bool) -> None:
        """Ask the plant not to step (True) or release it (False); effective at once."""
        self.driver.hold(hold)

    def lockstep_leave(self) -> None:
        """Ask to stop taking part: the plant takes the node out at the tick boundary after
        the request reaches it (until then the run waits for the node as before)."""
        self.driver.leave()

    # ------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        now = self._diag_at = time.perf_counter()
        values = {"rate_hz": self.p.rate_hz, "achieved_hz": round(self.stats.achieved_hz(now), 2),
                  "cycles": self.stats.cycles, "late": self.stats.late,
                  "cycle_us_p50": round(self.stats.percentile_us(0.5), 1),
                  "cycle_us_p99": round(self.stats.percentile_us(0.99), 1),
                  "lockstep": self.lockstep, "driver": self.driver.kind,
                  "faults": sum(self.faults.values())}
        values.update(self.diagnostics())
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_name(),
                                  message="lockstep" if self.lockstep else "real time",
                                  hardware_id=self.instance,
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


# ---------------------------------------------------------------- rclpy helpers
def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _from_ros(value: Any) -> Any:
    if isinstance(value, str | bool | int | float) or value is None:
        return value
    try:
        return list(value)          # array.array, numpy arrays, lists
    except TypeError:
        return value


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(
        name=spec.name, type=_PTYPE[spec.kind],
        description=spec.description + (f" [{spec.unit}]" if spec.unit else ""),
        additional_constraints=spec.constraint_text(), read_only=spec.read_only)
    # No floating_point_range/integer_range: rclpy would refuse an out-of-range set with its
    # own message before the spec's check runs, so a value refused at start and at run time
    # would get two different reasons; the range is in additional_constraints instead.
    return d
