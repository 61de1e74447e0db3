"""The base of every node of the graph: parameters from specs, inputs and outputs, the cycle
at a fixed rate, and the lockstep protocol (:mod:`uarm_msgs_py.lockstep`).

A node of the graph is a thin :class:`UarmNode` subclass (ros2/examples style): it declares
its parameters (``PARAMS``), builds its core objects and its inputs and outputs in
:meth:`UarmNode.setup`, and does one module cycle in :meth:`UarmNode.cycle`. It never
sleeps and never loops: the base calls ``cycle`` at ``rate_hz``.

Lifecycle::

    node = EncoderNode(context=ctx, overrides={"rate_hz": 500.0}, lockstep=False)
        # 1. parameters declared from PARAMS (overrides validated: a bad one raises
        #    rclpy's InvalidParameterValueException with the reason)
        # 2. setup(): the subclass creates its core objects, inputs and outputs
        # 3. the cycle starts: a timer at rate_hz (real time), or joining the lockstep
    executor.add_node(node); executor.spin() ...
    node.stop()          # on_stop() (the actuator engages the brakes), then no more cycles
    node.destroy_node()  # stop() if not yet done

Each cycle (real time: the timer; lockstep: a due tick whose inputs are in):

1. every :class:`StateInput` takes its value for the cycle (``value``, ``stamp_ns``,
   ``fresh``: a new message since the previous cycle);
2. every :class:`EventInput` applies its pending events (its handler runs for each);
3. ``cycle(tick)`` runs; it publishes through :class:`Output` objects.

Parameters: ``self.p.<name>`` holds the current values. A set request is validated by
each spec, then by :meth:`UarmNode.check_parameters` (cross-parameter rules); a refusal
returns the reason to the caller and changes nothing. After a change
:meth:`UarmNode.on_parameters` runs; ``rate_hz`` changes the cycle's period at once (in
lockstep the node joins again with the new rate, admitted at the next tick boundary).
Every node publishes its cycle statistics on ``/uarm/diagnostics`` once a second.

Lockstep: the node joins with the topics of its inputs (``delay`` 0 or 1; None for an input
it never waits for) and outputs, and runs the cycle of each tick it is due at once that
tick's inputs are in (the module docstring of :mod:`uarm_msgs_py.lockstep` is the
protocol). ``tick.t`` is then exactly ``k dt``, and the node's ROS clock
(``get_clock()``, timers on it) is simulated time, set to ``t_k`` before the cycle of
tick ``k``; it does not listen to ``/clock`` (``use_sim_time`` stays false: its clock is
driven by the ticks, which costs nothing per tick, where a /clock subscription per node
costs about 45 us). A node with no delay-0 input from a member due at its every tick
(a sequencer) subscribes to ``/lockstep/tick`` to learn of its ticks.
:meth:`UarmNode.lockstep_hold` and :meth:`UarmNode.lockstep_leave` are for nodes that
pause the run (a sequencer with nothing to do) or stop taking part. An event output
(``output(..., event=True)``) is published from ``cycle`` (or while holding the run, before
releasing it): the Done that follows reports it to the plant.
"""

from __future__ import annotations

import time
import uuid
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Generic, NamedTuple, TypeVar, cast

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType, ROSClock
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time as RosTime
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String

from uarm_msgs_py import qos as Q
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.lockstep import MASTER, Done, Epoch, Join, Schedule, first_due
from uarm_msgs_py.names import (
    DIAGNOSTICS,
    LOCKSTEP_DONE,
    LOCKSTEP_EPOCH,
    LOCKSTEP_JOIN,
    LOCKSTEP_TICK,
)
from uarm_ros.nodes.params import ParamError, ParamSpec

T = TypeVar("T")
_NS = 1_000_000_000
_PTYPE = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
          "float": ParameterType.PARAMETER_DOUBLE, "str": ParameterType.PARAMETER_STRING,
          "bool[]": ParameterType.PARAMETER_BOOL_ARRAY,
          "int[]": ParameterType.PARAMETER_INTEGER_ARRAY,
          "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
          "str[]": ParameterType.PARAMETER_STRING_ARRAY}
USE_SIM_TIME = "use_sim_time"
_CLOCK_SUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
LOCKSTEP_RETRY_S = 0.005
"""Wall-clock period at which a lockstep node re-checks a cycle blocked on DDS matching."""


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * _NS + stamp.nanosec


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
    reason in ``error``. ``time_ns`` is when the value counts as received: its arrival on
    the node's clock (real time) or its stamp (lockstep)."""

    def __init__(self, node: UarmNode, topic: str, msgtype: type, convert: Callable[[Any], T],
                 delay: int | None, qos: QoSProfile | None) -> None:
        self.node, self.topic, self.convert, self.delay = node, topic, convert, delay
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
        self._buffer: dict[int, T] = {}
        lockstep = node.lockstep and delay is not None
        if qos is None:
            qos = Q.LOCKSTEP_INPUT_QOS if lockstep else Q.qos_for(topic)
        self._lockstep = lockstep
        self.sub = node.create_subscription(msgtype, topic, self._callback, qos)

    def _callback(self, msg: Any) -> None:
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
        if self._lockstep:
            buf = self._buffer
            buf[stamp] = value
            if len(buf) > 16:
                del buf[min(buf)]
            self.node._ls_on_input(stamp, self.topic)
        else:
            self._latest, self._latest_stamp = value, stamp
            self._latest_arrival = self.node._clock_ns()

    # ------------------------------------------------------------ cycle side
    def _take_latest(self) -> None:
        if self._lockstep:           # lockstep input without a member producer
            if self._buffer:
                stamp = max(self._buffer)
                self.fresh = stamp != self.stamp_ns
                self.value, self.stamp_ns, self.time_ns = self._buffer[stamp], stamp, stamp
            else:
                self.fresh = False
            return
        self.fresh = self.received != self._taken
        self._taken = self.received
        self.value, self.stamp_ns = self._latest, self._latest_stamp
        self.time_ns = self._latest_arrival

    def _has(self, stamp: int) -> bool:
        return stamp in self._buffer

    def _take(self, stamp: int) -> None:
        self.fresh = stamp != self.stamp_ns
        self.value, self.stamp_ns, self.time_ns = self._buffer[stamp], stamp, stamp
        for old in [s for s in self._buffer if s < stamp]:
            del self._buffer[old]


class EventInput:
    """Event messages (commands, requests) the node applies at the start of its next cycle,
    in the order received, by calling ``handler(msg)`` for each. In lockstep, exactly the
    events the protocol counts for the cycle (see :mod:`uarm_msgs_py.lockstep`).
    A handler may raise MessageError: the event is reported and dropped."""

    def __init__(self, node: UarmNode, topic: str, msgtype: type,
                 handler: Callable[[Any], None], qos: QoSProfile | None) -> None:
        self.node, self.topic, self.handler = node, topic, handler
        self.received = 0
        self.applied = 0
        self.baseline: int | None = None
        self._queue: deque[Any] = deque()
        self.sub = node.create_subscription(msgtype, topic, self._callback,
                                            qos if qos is not None else Q.COMMAND_QOS)

    def _callback(self, msg: Any) -> None:
        self._queue.append(msg)
        self.received += 1
        if self.node.lockstep:
            self.node._ls_try_run()

    @property
    def pending(self) -> int:
        return len(self._queue)

    def _apply(self, count: int | None = None) -> None:
        n = len(self._queue) if count is None else count
        for _ in range(n):
            msg = self._queue.popleft()
            self.applied += 1
            try:
                self.handler(msg)
            except MessageError as exc:
                self.node.get_logger().warning(f"{self.topic}: event refused: {exc}")


class Output:
    """A publisher of the node. State outputs keep their last message (re-published on a
    lockstep resend); event outputs count what they publish (the lockstep Done reports it)."""

    def __init__(self, node: UarmNode, topic: str, msgtype: type, qos: QoSProfile | None,
                 event: bool, lockstep: bool = True) -> None:
        self.node, self.topic, self.event, self.lockstep = node, topic, event, lockstep
        if qos is None:
            kind_qos = Q.qos_for(topic)
            if node.lockstep and lockstep and not event and kind_qos is Q.STATE_QOS:
                kind_qos = Q.LOCKSTEP_STATE_QOS
            qos = kind_qos
        self.pub: Any = node.create_publisher(msgtype, topic, qos)
        self.count = 0
        self.last: Any = None

    def publish(self, msg: Any) -> None:
        self.pub.publish(msg)
        if self.event:
            self.count += 1
        else:
            self.last = msg

    def matched(self) -> int:
        """Subscriptions matched with this publisher now."""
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


class _EpochView(NamedTuple):
    """A lockstep node's view of one epoch: its member record, the inputs it waits for
    (input, producer period, producer since, delay), the inputs it takes as they are, its
    event inputs (counted or not) and its event outputs with their member readers."""

    schedule: Schedule
    me: Any
    waits: list[tuple[StateInput[Any], int, int, int]]
    latest: list[StateInput[Any]]
    events: list[tuple[EventInput, bool]]
    event_outs: list[tuple[Output, int]]


class UarmNode(Node):
    """A node of the graph (see the module docstring). Subclasses set ``NAME`` (the registry
    name and default node name), ``PARAMS`` (including a ``rate_hz`` spec), and implement
    :meth:`setup` and :meth:`cycle`."""

    NAME: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[ParamSpec, ...]] = ()
    LOCKSTEP_MASTER: ClassVar[bool] = False

    def __init__(self, *, name: str | None = None, context: Any = None,
                 overrides: Mapping[str, Any] | None = None, lockstep: bool = False,
                 **node_kw: Any) -> None:
        self.lockstep = bool(lockstep)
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
        self._stopped = False
        self._timer: Any = None
        self.stats = _CycleStats()
        self.inputs: list[StateInput[Any]] = []
        self.events: list[EventInput] = []
        self.outputs: list[Output] = []
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._declaring = True
        current: dict[str, Any] = {}
        for spec in self.PARAMS:
            p = self.declare_parameter(spec.name, _ros_value(spec.default),
                                       _descriptor(spec))
            current[spec.name] = spec.coerce(_from_ros(p.value))
        self._declaring = False
        self.p = Params(current)
        self._cycle_count = 0
        self._last_timer_ns = 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, Q.STATE_QOS)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)
        self._ls_init()
        self.setup()
        self._start()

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

    def diagnostics(self) -> dict[str, Any]:
        """Node-specific values for ``/uarm/diagnostics``."""
        return {}

    # ------------------------------------------------------------ inputs and outputs
    def state_input(self, topic: str, msgtype: type, convert: Callable[[Any], T], *,
                    delay: int | None = 0, qos: QoSProfile | None = None) -> StateInput[T]:
        """A state input (``delay``: its lockstep delay, 0 or 1, None: never waited for)."""
        if delay not in (0, 1, None):
            raise ValueError(f"delay {delay!r}; allowed: 0, 1 or None")
        inp: StateInput[T] = StateInput(self, topic, msgtype, convert, delay, qos)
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

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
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
            self._restart_cycle()
        self.on_parameters(changed)

    # ------------------------------------------------------------ cycling
    def _clock_ns(self) -> int:
        """The node's clock in ns: the system clock read directly when the node runs on it
        (rcl's system time is CLOCK_REALTIME; ``clock.now()`` costs ~12 us per call)."""
        if self._system_clock:
            return time.time_ns()
        return self.get_clock().now().nanoseconds

    def _start(self) -> None:
        if self.lockstep:
            if not self.LOCKSTEP_MASTER:
                self._ls_join()
        else:
            self._timer = self.create_timer(1.0 / self.p.rate_hz, self._on_timer)

    def _restart_cycle(self) -> None:
        if self.lockstep:
            if not self.LOCKSTEP_MASTER:
                self._ls_join()
            return
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / self.p.rate_hz, self._on_timer)

    def run_cycle(self, t: float | Tick) -> None:
        """One cycle now, at time ``t`` (s, or a Tick), with the latest value of every input
        and every pending event, as a real-time cycle does (tests and tools drive a node
        with it without spinning)."""
        tick = t if isinstance(t, Tick) else Tick(self._cycle_count, round(t * _NS), float(t))
        for inp in self.inputs:
            inp._take_latest()
        for ev in self.events:
            if ev._queue:
                ev._apply()
        self._run(tick)

    def _on_timer(self) -> None:
        if self._stopped:
            return
        for inp in self.inputs:
            inp._take_latest()
        for ev in self.events:
            if ev._queue:
                ev._apply()
        t_ns = self._clock_ns()
        period_ns = _NS / self.p.rate_hz
        if self._last_timer_ns > 0 and t_ns - self._last_timer_ns > 1.5 * period_ns:
            self.stats.late += 1
        self._last_timer_ns = t_ns
        self._run(Tick(self._cycle_count, t_ns, t_ns * 1e-9))

    def _run(self, tick: Tick) -> None:
        w0 = time.perf_counter()
        self.cycle(tick)
        w1 = time.perf_counter()
        self._cycle_count += 1
        self.stats.record(w1, w1 - w0)

    def stop(self) -> None:
        """Run :meth:`on_stop` and stop cycling (idempotent)."""
        if self._stopped:
            return
        try:
            self.on_stop()
        finally:
            self._stopped = True
            if self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = None

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()

    # ------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        now = time.perf_counter()
        values = {"rate_hz": self.p.rate_hz, "achieved_hz": round(self.stats.achieved_hz(now), 2),
                  "cycles": self.stats.cycles, "late": self.stats.late,
                  "cycle_us_p50": round(self.stats.percentile_us(0.5), 1),
                  "cycle_us_p99": round(self.stats.percentile_us(0.99), 1),
                  "lockstep": self.lockstep}
        values.update(self.diagnostics())
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_name(),
                                  message="lockstep" if self.lockstep else "real time",
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    # ------------------------------------------------------------ lockstep (member side)
    def _ls_init(self) -> None:
        self.session = uuid.uuid4().hex[:12]
        self._epochs: list[_EpochView] = []             # known epochs, oldest first
        self._ls_current = -1                      # the latest tick known to have started
        self._ls_last = -1                         # the last tick this node ran
        self._ls_acked = 0
        self._ls_hold = False
        self._ls_member = False
        self._ls_left = False
        self._ls_refused = ""
        self._ls_retry: Any = None
        self._ls_clock_sub: Any = None
        self._ls_dt_ns = 0
        if not self.lockstep:
            return
        # The node's ROS clock follows the simulation: set to t_k before each cycle of tick
        # k (an rclpy TimeSource without a node subscribes to nothing).
        self._ls_clock = cast(ROSClock, self.get_clock())
        self._ls_time_source = TimeSource()
        self._ls_time_source.attach_clock(self._ls_clock)
        self._ls_time_source.ros_time_is_active = True
        self._ls_clock.set_ros_time_override(RosTime(nanoseconds=0))
        if self.LOCKSTEP_MASTER:
            return
        self._ls_join_pub = self.create_publisher(String, LOCKSTEP_JOIN, Q.LATCHED_QOS)
        self._ls_done_pub = self.create_publisher(String, LOCKSTEP_DONE, Q.LOCKSTEP_QOS)
        self._ls_epoch_sub = self.create_subscription(String, LOCKSTEP_EPOCH, self._ls_on_epoch,
                                                      Q.LATCHED_QOS)

    def lockstep_join_message(self) -> Join:
        return Join(self._name, self.session, self.p.rate_hz,
                    {i.topic: i.delay for i in self.inputs if i.delay is not None},
                    tuple(o.topic for o in self.outputs if not o.event and o.lockstep),
                    tuple(o.topic for o in self.outputs if o.event and o.lockstep),
                    tuple(e.topic for e in self.events), leave=self._ls_left)

    def _ls_join(self) -> None:
        self._ls_join_pub.publish(String(data=self.lockstep_join_message().to_json()))

    def lockstep_leave(self) -> None:
        """Stop taking part from the next tick boundary on (nobody waits for this node)."""
        self._ls_left = True
        self._ls_join()

    def lockstep_rejoin(self) -> None:
        self._ls_left = False
        self._ls_join()

    def lockstep_hold(self, hold: bool) -> None:
        """Ask the plant not to step (True) or release it (False); effective at once."""
        self._ls_hold = bool(hold)
        self._ls_send_done()

    @property
    def lockstep_member(self) -> bool:
        return self._ls_member

    def _ls_send_done(self) -> None:
        counts = {o.topic: o.count for o in self.outputs if o.event}
        self._ls_done_pub.publish(String(data=Done(
            self._name, self.session, self._ls_last, self._ls_acked, counts,
            self._ls_hold).to_json()))

    def _ls_on_epoch(self, msg: String) -> None:
        try:
            epoch = Epoch.from_json(msg.data)
        except MessageError as exc:
            self.warn_once("epoch", str(exc))
            return
        name = self._name
        why = epoch.refused.get(name, "")
        if why and why != self._ls_refused:
            self.get_logger().error(f"lockstep: the plant refused this node: {why}")
        self._ls_refused = why
        self._ls_dt_ns = epoch.dt_ns
        if not self._epochs or epoch.version > self._epochs[-1].schedule.epoch.version:
            first = not self._epochs
            self._epochs.append(self._ls_plan(Schedule(epoch)))
            del self._epochs[:-4]
            if first:
                for ev in self.events:
                    ev.baseline = epoch.events.get(ev.topic, 0)
        self._ls_member = self._epochs[-1].me is not None
        self._ls_update_trigger()
        self._ls_current = max(self._ls_current, epoch.tick)
        self._ls_acked = max(self._ls_acked, epoch.version)
        if epoch.resend and self._ls_last >= 0:
            for out in self.outputs:
                if not out.event and out.last is not None:
                    out.pub.publish(out.last)
        self._ls_send_done()
        self._ls_try_run()

    def _ls_update_trigger(self) -> None:
        """Subscribe to ``/lockstep/tick`` only when no delay-0 input tells this node of its
        ticks (``Schedule.signalled``)."""
        sch = self._epochs[-1].schedule
        me = sch.members.get(self._name)
        triggered = me is not None and sch.signalled(self._name)
        if me is not None and not triggered and self._ls_clock_sub is None:
            self._ls_clock_sub = self.create_subscription(ClockMsg, LOCKSTEP_TICK,
                                                          self._ls_on_clock, _CLOCK_SUB_QOS)
        elif (triggered or me is None) and self._ls_clock_sub is not None:
            self.destroy_subscription(self._ls_clock_sub)
            self._ls_clock_sub = None

    def _ls_on_clock(self, msg: ClockMsg) -> None:
        if self._ls_dt_ns:
            k = stamp_ns(msg.clock) // self._ls_dt_ns
            if k > self._ls_current:
                self._ls_current = k
            self._ls_try_run()

    def _ls_on_input(self, stamp: int, topic: str) -> None:
        dt = self._ls_dt_ns
        if dt:
            k = stamp // dt
            if k > self._ls_current:
                self._ls_current = k
            p = self._epochs[-1].schedule.producer.get(topic)
            if p is not None and stamp % (dt * p.period):
                self.warn_once(f"stamp:{topic}", f"lockstep: {topic} stamped {stamp} ns, not a tick "
                               f"of its producer {p.name} (every {p.period} steps of {dt} ns): "
                               "a lockstep node stamps its outputs with tick.stamp; this "
                               "message is never the one a cycle waits for")
        self._ls_try_run()

    def _ls_plan(self, sch: Schedule) -> _EpochView:
        """What this node waits for under one epoch (built once per epoch)."""
        me = sch.members.get(self._name)
        waits, latest = [], []
        for inp in self.inputs:
            p = sch.producer.get(inp.topic) if inp._lockstep else None
            if p is not None:
                waits.append((inp, p.period, p.since, inp.delay or 0))
            else:
                latest.append(inp)
        events = [(ev, ev.topic in sch.event_topics) for ev in self.events]
        outs = [(o, sum(1 for m in sch.members.values() if o.topic in m.events_in))
                for o in self.outputs if o.event and o.lockstep]
        return _EpochView(sch, me, waits, latest, events, [x for x in outs if x[1] > 0])

    def _ls_at(self, k: int) -> _EpochView:
        for plan in reversed(self._epochs):
            if plan.schedule.epoch.from_tick <= k:
                return plan
        return self._epochs[0]

    def _ls_next_tick(self) -> int | None:
        """The next tick this node is due at and may run (None: none yet)."""
        if not self._epochs:
            return None
        me = self._epochs[-1].me
        if me is None:
            return None
        if self._ls_last < 0:
            return first_due(me.period, max(self._ls_current, me.since))
        return first_due(me.period, max(self._ls_last + 1, me.since))

    def _ls_try_run(self) -> None:
        if self._stopped or not self._epochs:
            return
        name = self._name
        while True:
            k = self._ls_next_tick()
            if k is None or k > self._ls_current:
                return
            plan = self._ls_at(k)
            if plan.me is None or not plan.me.due(k):
                return
            sch = plan.schedule
            dt = sch.epoch.dt_ns
            for inp, period, since, delay in plan.waits:
                j = ((k - delay) // period) * period
                if j >= since and j * dt not in inp._buffer:
                    return
            counts: list[int | None] = []
            for ev, counted in plan.events:
                if counted:
                    need = sch.epoch.events.get(ev.topic, 0) - (ev.baseline or 0) - ev.applied
                    if need > ev.pending:
                        return
                    counts.append(max(need, 0))
                else:
                    counts.append(None)
            for out, consumers in plan.event_outs:
                if out.matched() < consumers:
                    self._ls_arm_retry()
                    return
            for inp, period, since, delay in plan.waits:
                j = ((k - delay) // period) * period
                if j >= since:
                    inp._take(j * dt)
                else:
                    inp._take_latest()
            for inp in plan.latest:
                inp._take_latest()
            for (ev, _), count in zip(plan.events, counts, strict=True):
                ev._apply(count)
            t_ns = k * dt
            self._ls_clock.set_ros_time_override(RosTime(nanoseconds=t_ns))
            self._run(Tick(k, t_ns, t_ns * 1e-9))
            self._ls_last = k
            if not sch.implied(name, k):
                self._ls_send_done()

    def _ls_arm_retry(self) -> None:
        if self._ls_retry is None:
            self._ls_retry = self.create_timer(LOCKSTEP_RETRY_S, self._ls_on_retry,
                                               clock=self._steady)

    def _ls_on_retry(self) -> None:
        timer, self._ls_retry = self._ls_retry, None
        if timer is not None:
            self.destroy_timer(timer)
        self._ls_try_run()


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
    if spec.lo is not None and spec.hi is not None:
        if spec.kind == "float":
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                         to_value=float(spec.hi), step=0.0)]
        elif spec.kind == "int":
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                            step=1)]
    return d


def master_name() -> str:
    return MASTER
