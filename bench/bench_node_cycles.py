"""Each servo node's cost per cycle, without the executor or DDS (prints figures).

    .venv/bin/python bench/bench_node_cycles.py [--cycles 3000]

For the plant, the encoder, the controller (a ptp goal running: Example 4.3's first P
motion) and the actuator: one message handed to the trigger input's ``receive`` (the
conversion) and one cycle at 1 kHz (the core's work, the output's conversion and publish:
on DDS with no subscriber), median over 5 batches, in us. The input messages are made
beforehand. This is the node's own share of a cycle in the graph; the transport (DDS or
the local bus) comes on top (bench/bench_graph.py). Run it idle; figures depend on the
machine (2 shared cores here).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from uarm_msgs_py.controller_msgs import ControllerGoal  # noqa: E402
from uarm_msgs_py.convert import (  # noqa: E402
    actuation_to_msg,
    counts_to_msg,
    joint_state_to_msg,
    stamp_from_ns,
)
from uarm_ros.nodes.actuator_node import ActuatorNode  # noqa: E402
from uarm_ros.nodes.base import Tick  # noqa: E402
from uarm_ros.nodes.controller_node import ControllerNode  # noqa: E402
from uarm_ros.nodes.encoder_node import EncoderNode  # noqa: E402
from uarm_ros.nodes.plant_node import PlantNode  # noqa: E402

MS = 1_000_000
T0 = 1_000_000_000


def measure(step: Callable[[int], None], cycles: int, reps: int = 5) -> float:
    k = 0
    for _ in range(300):
        k += 1
        step(k)
    batches = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(cycles):
            k += 1
            step(k)
        batches.append((time.perf_counter() - t) / cycles * 1e6)
    return statistics.median(batches)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=3000)
    a = ap.parse_args()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    timer = {"trigger": "timer"}            # driven by hand: no cycle on receive
    plant = PlantNode(context=ctx)
    enc = EncoderNode(context=ctx, overrides={"rate_hz": 1000.0, **timer})
    act = ActuatorNode(context=ctx, overrides={"rate_hz": 1000.0, **timer})
    ctl = ControllerNode(context=ctx, overrides={"rate_hz": 1000.0, **timer})
    zero = np.zeros(3)
    cmds = [actuation_to_msg(np.array([0.1 * (i % 3), 0, 0]), np.array([False, True, False]),
                             stamp_from_ns(T0 + i * MS)) for i in range(64)]
    counts = [counts_to_msg(np.array([i % 7, 0, 0], dtype=np.int64), stamp_from_ns(T0 + i * MS),
                            tau=zero) for i in range(64)]
    states = [joint_state_to_msg(np.array([1e-3 * (i % 5), 0, 0]), zero, zero,
                                 stamp_from_ns(T0 + i * MS)) for i in range(64)]

    def plant_step(k: int) -> None:
        plant.actuation.receive(cmds[k % 64])
        plant.run_cycle(Tick(k, T0 + k * MS, 1.0 + k * 1e-3))

    def encoder_step(k: int) -> None:
        enc.counts.receive(counts[k % 64])
        enc.run_cycle(Tick(k, T0 + k * MS, 1.0 + k * 1e-3))

    def controller_step(k: int) -> None:
        ctl.joints.receive(states[k % 64])
        ctl.run_cycle(Tick(k, T0 + k * MS, 1.0 + k * 1e-3))

    def actuator_step(k: int) -> None:
        act.command.receive(cmds[k % 64])
        act.run_cycle(Tick(k, act.command.time_ns, 0.0))

    ctl.joints.receive(states[0])
    ctl.run_cycle(Tick(0, T0, 1.0))
    ctl.goal_in.receive(String(data=ControllerGoal(7, "ptp", target=(1.5, 1.5, 1.5)).to_json()))
    print(f"node cost per cycle, us (receive + cycle; load {os.getloadavg()[0]:.2f}):")
    for name, step in (("plant", plant_step), ("encoder", encoder_step),
                       ("controller", controller_step), ("actuator", actuator_step)):
        print(f"  {name:<11}{measure(step, a.cycles):8.1f}")
    for node in (plant, enc, act, ctl):
        node.destroy_node()
    rclpy.try_shutdown(context=ctx)


if __name__ == "__main__":
    main()
