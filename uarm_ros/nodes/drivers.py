"""The cycle drivers of :class:`~uarm_ros.nodes.base.UarmNode`: what calls a node's cycle.

One per node, chosen at construction (:func:`make_driver`):

- :class:`TimerDriver` (real time, ``trigger: timer`` or a node without a trigger input):
  a timer at ``rate_hz`` on the node's clock;
- :class:`InputDriver` (real time, ``trigger: input``): every arrival on the trigger input
  runs the cycle at once; a timer on the node's clock runs one every ``SILENCE_CYCLES``
  periods while the input is silent;
- :class:`MemberDriver` (lockstep): the rclpy side of a
  :class:`~uarm_ros.lockstep.LockstepMember`;
- :class:`MasterDriver` (lockstep, the plant): the rclpy side of a
  :class:`~uarm_ros.lockstep.LockstepMaster`.

A driver hears every input arrival (``on_input``, ``on_event``) and answers a node's rate
change (``restart``), ``stop``, and the lockstep requests ``hold`` and ``leave``. Every
callback it creates goes through the node's ``create_*`` and is contained.
"""

from __future__ import annotations

import time
import uuid
from functools import lru_cache
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, cast

from rclpy.clock import ROSClock
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time as RosTime
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String

from uarm_msgs_py import qos as Q
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.names import CLOCK, LOCKSTEP_DONE, LOCKSTEP_EPOCH, LOCKSTEP_JOIN, LOCKSTEP_TICK
from uarm_ros.lockstep import Done, Epoch, Join, LockstepMaster, LockstepMember
from uarm_ros.nodes.base import Subscribers, Tick, ns_to_stamp

if TYPE_CHECKING:
    from uarm_ros.nodes.base import StateInput, UarmNode

_NS = 1_000_000_000
SILENCE_CYCLES = 5
"""Input-triggered nodes: while the trigger input is silent, a cycle every this many periods."""
LOCKSTEP_RETRY_S = 0.005
"""Wall-clock period at which a lockstep node re-checks a cycle blocked on DDS matching."""
MASTER_BURST = 50
"""Lockstep master: most ticks stepped before yielding to the executor (with the local bus a
whole run would otherwise go on inside one callback, and DDS messages -- a Join, a Done, a
user's command -- would wait for it)."""
MASTER_CHECK_S = 0.1
"""Lockstep master: wall-clock period of the check for a stalled run."""
_TICK_SUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)


class Driver(Protocol):
    kind: ClassVar[str]

    def start(self) -> None: ...

    def restart(self) -> None: ...

    def stop(self) -> None: ...

    def on_input(self, inp: StateInput[Any], stamp_ns: int) -> None: ...

    def on_event(self) -> None: ...

    def hold(self, hold: bool) -> None: ...

    def leave(self) -> None: ...


class MasterNode(Protocol):
    """What the lockstep master's driver asks of the plant node."""

    def publish_outputs(self, t_ns: int) -> None: ...

    def step_tick(self) -> None:
        """One simulation step with the actuation input's value."""


def make_driver(node: UarmNode) -> Driver:
    """The driver the node's mode and parameters ask for."""
    if node.lockstep:
        return MasterDriver(node) if node.LOCKSTEP_MASTER else MemberDriver(node)
    if getattr(node.p, "trigger", "timer") == "input":
        return InputDriver(node)
    return TimerDriver(node)


class _RealTime:
    """What the real-time drivers share; lockstep requests are refused."""

    kind: ClassVar[str] = ""

    def __init__(self, node: UarmNode) -> None:
        self.node = node
        self.timer: Any = None

    def _cycle_now(self) -> None:
        node = self.node
        if not node.stopped:
            t_ns = node.now_ns()
            node.run_cycle(Tick(node.stats.cycles, t_ns, t_ns * 1e-9))

    def _set_timer(self, period_s: float, callback: Any) -> None:
        self.stop()
        self.timer = self.node.create_timer(period_s, callback)

    def stop(self) -> None:
        if self.timer is not None:
            self.node.destroy_timer(self.timer)
            self.timer = None

    def on_event(self) -> None:
        return

    def hold(self, hold: bool) -> None:
        raise RuntimeError(f"{self.node.get_name()}: lockstep_hold outside lockstep")

    def leave(self) -> None:
        raise RuntimeError(f"{self.node.get_name()}: lockstep_leave outside lockstep")


class TimerDriver(_RealTime):
    """A timer at ``rate_hz``; a cycle more than 1.5 periods after the previous is counted
    ``late``."""

    kind: ClassVar[str] = "timer"

    def __init__(self, node: UarmNode) -> None:
        super().__init__(node)
        self._last_ns = 0

    def start(self) -> None:
        self._set_timer(1.0 / self.node.p.rate_hz, self._on_timer)

    restart = start

    def _on_timer(self) -> None:
        node = self.node
        now = node.now_ns()
        if self._last_ns > 0 and now - self._last_ns > 1.5 * _NS / node.p.rate_hz:
            node.stats.late += 1
        self._last_ns = now
        self._cycle_now()

    def on_input(self, inp: StateInput[Any], stamp_ns: int) -> None:
        return


class InputDriver(_RealTime):
    """The trigger input's arrivals run the cycle; the silence timer (every
    ``SILENCE_CYCLES`` periods of ``rate_hz``) runs one when none came since its last call."""

    kind: ClassVar[str] = "input"

    def __init__(self, node: UarmNode) -> None:
        super().__init__(node)
        self._seen = -1

    def start(self) -> None:
        if not any(i.trigger for i in self.node.inputs):
            raise TypeError(f"{type(self.node).__name__}: trigger 'input' but no state input "
                            "declared with trigger=True")
        self._set_timer(SILENCE_CYCLES / self.node.p.rate_hz, self._on_silence)

    restart = start

    def on_input(self, inp: StateInput[Any], stamp_ns: int) -> None:
        if inp.trigger:
            self._cycle_now()

    def _on_silence(self) -> None:
        count = self.node.stats.cycles
        if count == self._seen:
            self._cycle_now()
        self._seen = self.node.stats.cycles


@lru_cache(maxsize=2)
def _sim_time(t_ns: int) -> RosTime:
    """The rclpy Time of tick time ``t_ns``, made once for every node of a process that
    sets its clock to it (about 1.5 us each)."""
    return RosTime(nanoseconds=t_ns)


def _simulated_clock(node: UarmNode) -> tuple[ROSClock, TimeSource]:
    """The node's ROS clock as simulated time, set by the driver (an rclpy TimeSource
    without a node subscribes to nothing; the driver keeps it)."""
    clock = cast(ROSClock, node.get_clock())
    source = TimeSource()
    source.attach_clock(clock)
    source.ros_time_is_active = True
    clock.set_ros_time_override(RosTime(nanoseconds=0))
    return clock, source


class MemberDriver:
    """The rclpy side of a lockstep member: /lockstep/join, /lockstep/done out,
    /lockstep/epoch and (when the schedule says) /lockstep/tick in."""

    kind: ClassVar[str] = "lockstep"

    def __init__(self, node: UarmNode) -> None:
        self.node = node
        self.clock, self._time_source = _simulated_clock(node)
        self.member: LockstepMember | None = None
        self._join_pub = node.create_publisher(String, LOCKSTEP_JOIN, Q.LATCHED_QOS)
        self._done_pub = node.create_publisher(String, LOCKSTEP_DONE, Q.LOCKSTEP_QOS)
        self._tick_sub: Any = None
        self._retry: Any = None
        node.create_subscription(String, LOCKSTEP_EPOCH, self._on_epoch, Q.LATCHED_QOS)

    # ------------------------------------------------------------ Driver
    def start(self) -> None:
        """Join with the inputs and outputs the node's setup made."""
        node = self.node
        self.member = LockstepMember(
            node.get_name(), uuid.uuid4().hex[:12], node.p.rate_hz,
            inputs=node.inputs, events=node.events,
            outputs=[o.topic for o in node.outputs if not o.event and o.lockstep],
            event_outputs=[o for o in node.outputs if o.event and o.lockstep], port=self)
        self.member.join()

    def _live(self) -> LockstepMember | None:
        return None if self.node.stopped else self.member

    def restart(self) -> None:
        if self.member is not None:
            self.member.set_rate(self.node.p.rate_hz)

    def stop(self) -> None:
        return

    def on_input(self, inp: StateInput[Any], stamp_ns: int) -> None:
        member = self._live()
        if member is not None:
            member.on_input(inp.topic, stamp_ns)

    def on_event(self) -> None:
        member = self._live()
        if member is not None:
            member.on_event()

    def hold(self, hold: bool) -> None:
        if self.member is not None:
            self.member.hold(hold)

    def leave(self) -> None:
        if self.member is not None:
            self.member.leave()

    # ------------------------------------------------------------ MemberPort
    def send_join(self, join: Join) -> None:
        self._join_pub.publish(String(data=join.to_json()))

    def send_done(self, done: Done) -> None:
        self._done_pub.publish(String(data=done.to_json()))

    def run_cycle(self, k: int, t_ns: int) -> None:
        self.clock.set_ros_time_override(_sim_time(t_ns))
        self.node.run(Tick(k, t_ns, t_ns * 1e-9))

    def republish(self) -> None:
        for out in self.node.outputs:
            if not out.event and out.last is not None:
                out.publish(out.last)

    def want_tick_signal(self, wanted: bool) -> None:
        node = self.node
        if wanted and self._tick_sub is None:
            self._tick_sub = node.create_subscription(ClockMsg, LOCKSTEP_TICK, self._on_tick,
                                                      _TICK_SUB_QOS)
        elif not wanted and self._tick_sub is not None:
            node.destroy_subscription(self._tick_sub)
            self._tick_sub = None

    def retry_later(self) -> None:
        if self._retry is None:
            self._retry = self.node.create_timer(LOCKSTEP_RETRY_S, self._on_retry,
                                                 clock=self.node.steady)

    def warn_once(self, key: str, text: str) -> None:
        self.node.warn_once(key, text)

    def error(self, text: str) -> None:
        self.node.get_logger().error(text)

    # ------------------------------------------------------------ callbacks
    def _on_epoch(self, msg: String) -> None:
        try:
            epoch = Epoch.from_json(msg.data)
        except MessageError as exc:
            self.node.warn_once("epoch", str(exc))
            return
        member = self._live()
        if member is not None:
            member.on_epoch(epoch)

    def _on_tick(self, msg: ClockMsg) -> None:
        member = self._live()
        if member is not None:
            member.on_tick_signal(msg.clock.sec * _NS + msg.clock.nanosec)

    def _on_retry(self) -> None:
        timer, self._retry = self._retry, None
        if timer is not None:
            self.node.destroy_timer(timer)
        member = self._live()
        if member is not None:
            member.try_run()


class MasterDriver:
    """The rclpy side of the lockstep master (the plant): /lockstep/epoch, /clock and
    /lockstep/tick out, /lockstep/join and /lockstep/done in; a zero-period timer
    continues a burst of ticks after yielding to the executor, a steady timer checks for
    a stalled run."""

    kind: ClassVar[str] = "lockstep master"

    def __init__(self, node: UarmNode) -> None:
        self.node = node
        self.clock, self._time_source = _simulated_clock(node)
        self.master: LockstepMaster | None = None
        self._burst: Any = None
        self._stepped = 0                     # ticks stepped since the last yield
        self._clock_pub = node.create_publisher(ClockMsg, CLOCK, Q.CLOCK_QOS)
        self._clock_readers = Subscribers(self._clock_pub)
        self._clock_msg = ClockMsg()
        self._tick_pub = node.create_publisher(ClockMsg, LOCKSTEP_TICK, Q.COMMAND_QOS)
        self._tick_msg = ClockMsg()
        self._epoch_pub = node.create_publisher(String, LOCKSTEP_EPOCH, Q.LATCHED_QOS)

    @property
    def plant(self) -> MasterNode:
        return cast(MasterNode, self.node)

    # ------------------------------------------------------------ Driver
    def start(self) -> None:
        node = self.node
        p = node.p
        self.master = LockstepMaster(
            round(_NS / p.rate_hz), inputs=node.inputs,
            outputs=tuple(o.topic for o in node.outputs if not o.event and o.lockstep),
            expect=[n.strip() for n in p.lockstep_expect.split(",") if n.strip()], port=self)
        node.create_subscription(String, LOCKSTEP_JOIN, self._on_join, Q.STATUS_QOS)
        node.create_subscription(String, LOCKSTEP_DONE, self._on_done, Q.LOCKSTEP_QOS)
        node.create_timer(MASTER_CHECK_S, self._check_stall, clock=node.steady)
        self.advance()

    def restart(self) -> None:
        return                       # the plant's rate is read-only

    def stop(self) -> None:
        return

    def on_input(self, inp: StateInput[Any], stamp_ns: int) -> None:
        self.advance()

    def on_event(self) -> None:
        return

    def hold(self, hold: bool) -> None:
        raise RuntimeError("the lockstep master does not hold its own run")

    def leave(self) -> None:
        raise RuntimeError("the lockstep master cannot leave its own run")

    # ------------------------------------------------------------ MasterPort
    def publish_epoch(self, epoch: Epoch) -> None:
        self._epoch_pub.publish(String(data=epoch.to_json()))

    def publish_tick(self, k: int, t_ns: int, signal: bool) -> None:
        self.clock.set_ros_time_override(_sim_time(t_ns))
        stamp = None
        if self._clock_readers():                  # nobody listens: nothing to send
            stamp = self._clock_msg.clock = ns_to_stamp(t_ns)
            self._clock_pub.publish(self._clock_msg)
        if signal:
            self._tick_msg.clock = stamp if stamp is not None else ns_to_stamp(t_ns)
            self._tick_pub.publish(self._tick_msg)
        self.plant.publish_outputs(t_ns)

    def step(self, k: int) -> None:
        node = self.node
        w0 = time.perf_counter()
        self.plant.step_tick()
        w1 = time.perf_counter()
        node.stats.record(w1, w1 - w0)

    def info(self, text: str) -> None:
        self.node.get_logger().info(text)

    def warning(self, text: str) -> None:
        self.node.get_logger().warning(text)

    def error(self, text: str) -> None:
        self.node.get_logger().error(text)

    # ------------------------------------------------------------ callbacks
    def advance(self) -> None:
        """Step what is complete, at most MASTER_BURST ticks between two yields."""
        master = self.master
        if self.node.stopped or master is None:
            return
        budget = MASTER_BURST - self._stepped
        if budget > 0:
            k0 = master.k
            more = master.advance(budget)
            self._stepped += master.k - k0
            if not more and self._stepped < MASTER_BURST:
                return
        if self._burst is None:
            self._burst = self.node.create_timer(0.0, self._on_burst, clock=self.node.steady)

    def _on_burst(self) -> None:
        timer, self._burst = self._burst, None
        if timer is not None:
            self.node.destroy_timer(timer)
        self._stepped = 0
        self.advance()

    def _on_join(self, msg: String) -> None:
        try:
            join = Join.from_json(msg.data)
        except MessageError as exc:
            self.node.warn_once("join", str(exc))
            return
        if self.master is not None:
            self.master.on_join(join)
        self.advance()

    def _on_done(self, msg: String) -> None:
        try:
            done = Done.from_json(msg.data)
        except MessageError as exc:
            self.node.warn_once("done", str(exc))
            return
        if self.master is not None:
            self.master.on_done(done)
        self.advance()

    def _check_stall(self) -> None:
        if self.master is not None and not self.node.stopped:
            self.master.check_stall(time.monotonic(), self.node.p.lockstep_resend_s)
