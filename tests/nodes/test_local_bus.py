"""The local bus (uarm_ros.nodes.local_bus): state messages between the nodes of one
process, in order, after the publishing callback, never inside another cycle; DDS only for
readers outside it. First with plain objects, then with real nodes and a DDS reader."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from uarm_msgs_py.names import ENCODER_COUNTS, JOINT_STATES
from uarm_msgs_py.qos import STATE_LOG_QOS
from uarm_ros.nodes.bringup import Graph
from uarm_ros.nodes.local_bus import LocalBus


@dataclass
class FakeNode:
    lockstep: bool = False


@dataclass
class Reader:
    topic: str
    node: FakeNode = field(default_factory=FakeNode)
    got: list[Any] = field(default_factory=list)
    dds: bool = False
    on_deliver: Any = None

    def attach_dds(self) -> None:
        self.dds = True

    def detach_dds(self) -> None:
        self.dds = False

    def deliver(self, msg: Any) -> None:
        self.got.append(dict(msg))
        if self.on_deliver is not None:
            self.on_deliver(msg)


@dataclass
class Producer:
    topic: str
    last: Any = None


def test_messages_wait_for_the_drain_and_come_in_the_order_published():
    bus = LocalBus()
    a, b = Reader("/x"), Reader("/y")
    for r in (a, b):
        bus.add_input(r)
    assert a.dds and b.dds                        # no local producer: on DDS
    bus.add_output(Producer("/x"))
    bus.add_output(Producer("/y"))
    assert not a.dds and not b.dds                # a local producer: no DDS subscription
    a.on_deliver = lambda msg: bus.send(bus.readers("/y"), {"from": msg["n"]})
    bus.send(bus.readers("/x"), {"n": 1})
    bus.send(bus.readers("/x"), {"n": 2})
    assert a.got == [] and bus.pending == 2       # nothing delivered inside the publisher
    bus.drain()
    assert a.got == [{"n": 1}, {"n": 2}]
    assert b.got == [{"from": 1}, {"from": 2}]    # queued by a delivery, delivered after it
    assert bus.pending == 0


def test_a_drain_inside_a_delivery_returns_at_once():
    bus = LocalBus()
    order: list[str] = []
    a, b = Reader("/x"), Reader("/y")
    bus.add_input(a)
    bus.add_input(b)

    def nested(msg: Any) -> None:
        bus.send(bus.readers("/y"), {"n": 9})
        bus.drain()                               # what every callback's end does
        order.append(f"a done, y got {len(b.got)}")

    a.on_deliver = nested
    b.on_deliver = lambda msg: order.append("b")
    bus.send(bus.readers("/x"), {"n": 1})
    bus.drain()
    assert order == ["a done, y got 0", "b"]      # b's cycle never ran inside a's


def test_the_last_local_producer_leaving_puts_readers_back_on_dds():
    bus = LocalBus()
    p1, p2 = Producer("/x"), Producer("/x")
    r = Reader("/x")
    bus.add_output(p1)
    bus.add_input(r)
    assert not r.dds
    bus.add_output(p2)
    bus.remove_output(p1)
    assert not r.dds
    bus.remove_output(p2)
    assert r.dds


def test_in_lockstep_a_new_reader_gets_the_producers_last_message():
    """As the transient-local DDS profile of a lockstep state topic gives it."""
    bus = LocalBus()
    bus.add_output(Producer("/x", last={"n": 7}))
    late = Reader("/x", FakeNode(lockstep=True))
    real_time = Reader("/x")
    bus.add_input(late)
    bus.add_input(real_time)
    bus.drain()
    assert late.got == [{"n": 7}] and real_time.got == []


def test_a_removed_reader_gets_nothing_more():
    bus = LocalBus()
    r, s = Reader("/x"), Reader("/x")
    bus.add_input(r)
    bus.add_input(s)
    bus.send(bus.readers("/x"), {"n": 1})
    bus.remove_input(r)
    bus.drain()
    assert r.got == [] and s.got == [{"n": 1}]


# ---------------------------------------------------------------- real nodes
def test_nodes_on_one_bus_deliver_in_process_and_dds_readers_outside_still_get_all(ctx):
    with Graph(["plant", "encoder"], context=ctx) as g:
        enc, plant = g["encoder"], g.plant_node
        assert enc.counts.sub is None                # the plant is local: no DDS reader
        outside = Node("outside_reader", context=ctx)
        seen: list[JointState] = []
        outside.create_subscription(JointState, JOINT_STATES, seen.append, STATE_LOG_QOS)
        g.executor.add_node(outside)
        try:
            assert g.spin_until(lambda: len(seen) >= 200, timeout=30)
            assert enc.counts.received >= len(seen)
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in seen]
            assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
            assert np.all(np.diff(stamps) > 0)
            g.remove("plant")                        # its counts now come from elsewhere
            assert enc.counts.sub is not None and enc.counts.sub.topic_name == ENCODER_COUNTS
            assert plant.counts_out.topic == ENCODER_COUNTS
        finally:
            g.executor.remove_node(outside)
            outside.destroy_node()
