"""What the ``markers`` node costs the graph in one process (the question whether bringup
starts it by default).

    .venv/bin/python bench/bench_markers.py [--window 8] [--warmup 2] [--pairs 2]

Runs the default graph (plant, encoder, actuator, trajectory, controller, sequencer; real
time, one process, EventsExecutor) with and without ``markers`` (10 Hz) alternately,
``--pairs`` times, and prints per run: the process's CPU over the window (% of one core,
``time.process_time``, every thread: rclpy's and Fast DDS's), the servo nodes' achieved
rates (cycles / wall time against nominal) and the markers node's own cycle cost (p50/p99)
(the arm at rest: nothing is sent). Then the markers node's cycle while an arm moves (fed a
moving joint state at 500 Hz), where it draws and publishes a scene every cycle.
The figure that decides is the CPU difference between the two kinds of run, against the
spread between runs of the same kind. Quote ``uptime`` with it: 2 shared cores here.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uarm_ros.nodes.bringup import Graph  # noqa: E402

BASE = ["plant", "encoder", "actuator", "trajectory", "controller", "sequencer"]
SERVO = ("plant", "encoder", "actuator", "controller")


def run(with_markers: bool, window: float, warmup: float) -> dict[str, float]:
    names = BASE + (["markers"] if with_markers else [])
    with Graph(names) as g:
        g.spin_for(warmup)
        cycles = {n: g[n].stats.cycles for n in SERVO}
        cpu0, wall0 = time.process_time(), time.monotonic()
        g.spin_for(window)
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        out = {"cpu_pct": 100 * cpu / wall}
        for n in SERVO:
            out[f"{n}_pct"] = 100 * (g[n].stats.cycles - cycles[n]) / wall / g[n].p.rate_hz
        if with_markers:
            m = g["markers"]
            out["markers_p50_us"] = m.stats.percentile_us(0.5)
            out["markers_p99_us"] = m.stats.percentile_us(0.99)
            out["markers_published"] = m.published
        return out


def moving(window: float) -> dict[str, float]:
    """The markers node's cycle while the arm moves: fed by a 500 Hz joint state of a
    moving arm (every joint at 0.5 rad/s) and the actuator's brakes, in this process."""
    import numpy as np
    from sensor_msgs.msg import JointState

    from uarm_msgs_py.convert import joint_state_to_msg, stamp_from_seconds
    from uarm_msgs_py.names import JOINT_STATES
    from uarm_msgs_py.qos import STATE_QOS

    with Graph(["markers"]) as g:
        pub = g["markers"].create_publisher(JointState, JOINT_STATES, STATE_QOS)
        t0 = time.monotonic()

        def tick() -> None:
            t = time.monotonic() - t0
            pub.publish(joint_state_to_msg(np.full(3, 0.5 * t), np.full(3, 0.5), np.zeros(3),
                                           stamp_from_seconds(t)))

        timer = g["markers"].create_timer(0.002, tick)
        g.spin_for(window)
        g["markers"].destroy_timer(timer)
        m = g["markers"]
        return {"p50": m.stats.percentile_us(0.5), "p99": m.stats.percentile_us(0.99),
                "published": m.published, "cycles": m.stats.cycles}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=8.0)
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--pairs", type=int, default=2)
    args = ap.parse_args()
    print(f"load: {os.getloadavg()}")
    rows: dict[bool, list[dict[str, float]]] = {False: [], True: []}
    for _ in range(args.pairs):
        for with_markers in (False, True):
            r = run(with_markers, args.window, args.warmup)
            rows[with_markers].append(r)
            rates = ", ".join(f"{n} {r[f'{n}_pct']:.1f}%" for n in SERVO)
            extra = (f"; markers cycle p50 {r['markers_p50_us']:.0f} us, p99 "
                     f"{r['markers_p99_us']:.0f} us, {r['markers_published']:.0f} published"
                     if with_markers else "")
            print(f"{'with' if with_markers else 'without':>7} markers: CPU {r['cpu_pct']:.1f}% "
                  f"of a core; rates {rates}{extra}", flush=True)
    mean = {k: sum(r["cpu_pct"] for r in v) / len(v) for k, v in rows.items()}
    spread = {k: max(r["cpu_pct"] for r in v) - min(r["cpu_pct"] for r in v)
              for k, v in rows.items()}
    print(f"mean CPU without {mean[False]:.1f}% (spread {spread[False]:.1f}), with "
          f"{mean[True]:.1f}% (spread {spread[True]:.1f}): difference "
          f"{mean[True] - mean[False]:+.1f} points of a core")
    mv = moving(args.window)
    print(f"moving arm (markers alone, fed at 500 Hz): cycle p50 {mv['p50']:.0f} us, p99 "
          f"{mv['p99']:.0f} us; {mv['published']:.0f} scenes published in {mv['cycles']:.0f} "
          "cycles")
    print(f"load: {os.getloadavg()}")


if __name__ == "__main__":
    main()
