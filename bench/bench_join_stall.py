"""How long the servo chain stands still when a process joins or leaves the graph.

    .venv/bin/python bench/bench_join_stall.py [--joins 12] [--kill-every 3] [--in-process]

The graph runs as ``bringup --processes`` (one process per node; ``--in-process``: the one
process of plain ``bringup``), idle at 1 kHz. A watcher in this process subscribes to the
plant's encoder counts and the encoder's joint states and records every gap of more than
20 ms between the *stamps* of two consecutive messages: a gap in the stamps is a stall of
the publishing node's own loop (the topics are reliable, so nothing is dropped), however
late this watcher itself receives them. After a quiet baseline, short-lived processes join
(an rclpy node that subscribes to ``/uarm/diagnostics`` for 3 s) one after another; every
``--kill-every``-th one is killed with SIGKILL instead of ending.

What it looks for (README, "Faults"): under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
rmw_fastrtps adds Fast DDS's shared-memory transport with its default health check
(``healthy_check_timeout_ms`` 1000, retried every ``port_wait_timeout_ms`` = 333): when a
node opens the port of a participant that appeared and finds a listener's counter not yet
advanced, it sleeps 333 ms, and the node's loop can stand still meanwhile
(eProsima/Fast-DDS#6535). The controller then holds the arm on its stale rule. Intermittent:
some runs see none. Prints the gaps per phase and how many joins were followed by one.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

GAP_NS = 20_000_000
JOINER = """
import sys, time
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
rclpy.init()
node = rclpy.create_node("bench_joiner")
node.create_subscription(DiagnosticArray, "/uarm/diagnostics", lambda m: None, 10)
t0 = time.monotonic()
while time.monotonic() - t0 < float(sys.argv[1]):
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--joins", type=int, default=12, help="processes that join (default 12)")
    p.add_argument("--kill-every", type=int, default=3, metavar="K",
                   help="every K-th joiner is killed with SIGKILL (0: none; default 3)")
    p.add_argument("--baseline", type=float, default=15.0, metavar="S",
                   help="quiet seconds before the first join (default 15)")
    p.add_argument("--in-process", action="store_true",
                   help="the whole graph in one process (plain bringup)")
    a = p.parse_args()
    if a.joins < 0 or a.kill_every < 0 or not a.baseline > 0:
        p.error("--joins and --kill-every must be >= 0 and --baseline > 0")

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from uarm_msgs_py.names import ENCODER_COUNTS, JOINT_STATES
    from uarm_msgs_py.qos import STATE_LOG_QOS
    from uarm_ros.nodes.run import make_executor, spin_until

    print(f"load average {os.getloadavg()[0]:.2f}; ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}; "
          f"graph {'in one process' if a.in_process else 'one process per node'}", flush=True)
    cmd = [sys.executable, "-m", "uarm_ros.bringup"] + ([] if a.in_process else ["--processes"])
    with tempfile.TemporaryDirectory() as tmp:
        graph = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                                 stderr=open(Path(tmp) / "bringup.log", "wb"),
                                 start_new_session=True)
        rclpy.init()
        node = Node("bench_join_watch")
        ex = make_executor(None)
        ex.add_node(node)
        phase = ["warm-up"]
        last: dict[str, int] = {}
        gaps: list[tuple[str, str, float]] = []

        def on(topic: str):                                       # type: ignore[no-untyped-def]
            def f(msg: JointState) -> None:
                s = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                if topic in last and s - last[topic] > GAP_NS:
                    gaps.append((phase[0], topic, (s - last[topic]) / 1e6))
                last[topic] = s
            return f

        for topic in (ENCODER_COUNTS, JOINT_STATES):
            node.create_subscription(JointState, topic, on(topic), STATE_LOG_QOS)
        try:
            if not spin_until(ex, lambda: len(last) == 2, 120):
                print("the graph did not come up in 120 s", file=sys.stderr)
                return 1
            spin_until(ex, lambda: False, 5.0)                    # discovery settles
            phase[0] = "baseline"
            spin_until(ex, lambda: False, a.baseline)
            for k in range(a.joins):
                killed = a.kill_every > 0 and k % a.kill_every == a.kill_every - 1
                phase[0] = f"join {k + 1}"
                j = subprocess.Popen([sys.executable, "-c", JOINER, "3"], cwd=ROOT,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                spin_until(ex, lambda: False, 1.5)
                if killed:
                    j.kill()
                    phase[0] = f"after kill {k + 1}"
                spin_until(ex, lambda j=j: j.poll() is not None, 10)
                spin_until(ex, lambda: False, 1.5)
                print(f"  {k + 1}/{a.joins}{' (killed)' if killed else ''}", flush=True)
        finally:
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
            os.killpg(graph.pid, signal.SIGINT)
            try:
                graph.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(graph.pid, signal.SIGKILL)
    base = [g for g in gaps if g[0] == "baseline"]
    during = [g for g in gaps if g[0] not in ("warm-up", "baseline")]
    print(f"stamp gaps > {GAP_NS / 1e6:.0f} ms of the plant's counts and the encoder's states:")
    print(f"  baseline ({a.baseline:g} s): " +
          (", ".join(f"{t.rsplit('/', 1)[-1]} {ms:.0f} ms" for _, t, ms in base) or "none"))
    print(f"  with {a.joins} joins: " +
          (", ".join(f"{ph}: {t.rsplit('/', 1)[-1]} {ms:.0f} ms" for ph, t, ms in during)
           or "none"))
    phases = {ph for ph, _, ms in during if ms > 100}
    print(f"  joins (or kills) followed by a stall of more than 100 ms: {len(phases)} of "
          f"{a.joins}; the longest {max((ms for *_, ms in gaps), default=0):.0f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
