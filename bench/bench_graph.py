"""The node graph's timing: achieved rates, sense-to-actuate latency, CPU, lockstep speed.

    .venv/bin/python bench/bench_graph.py [--window 6] [--warmup 2] [--quick]

Graph: plant, encoder, actuator, trajectory and a controller (the test stand-in, a PD on
joint 1 holding it at 10 deg: tests/nodes/standin.py; ``--controller registry`` runs the
registry's controller node instead), on the 3-link UARM (config/uarm.yaml).

Real time (wall clock), for each rate set (all at 1 kHz; servo nodes at 500 Hz):
- one process, for each executor (events = rclpy.experimental.EventsExecutor, single,
  multi): every node's achieved cycle rate over the window against its nominal rate
  (cycles / wall time; the issue asks >= 99%), the latency from the sample time of the
  counts a joint state was made of to the arrival at the plant of the torque computed from
  it (p50/p99), the process's CPU (% of one core), and per-node cycle cost p50/p99;
- one process per node (``bringup --only``): the same rates (from each node's
  ``/uarm/diagnostics``), the plant's latency figures and each process's CPU.
Lockstep: the real-time factor (simulated / wall seconds) in one process and one process
per node.
Figures depend on the machine and its load (2 shared cores here): run it idle.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uarm_ros.nodes.bringup import Graph  # noqa: E402
from uarm_ros.nodes.param_file import DEFAULT_CONFIG  # noqa: E402
from uarm_ros.nodes.run import make_executor, spin_until  # noqa: E402

NODES = ["plant", "encoder", "actuator", "trajectory", "controller"]
STANDIN = "tests.nodes.standin:StandInController"
CLK = os.sysconf("SC_CLK_TCK")


REAL_CONTROLLER = False
"""Set by --controller: the registry's controller node instead of the stand-in."""


def controller_classes() -> dict[str, str]:
    return {} if REAL_CONTROLLER else {"controller": STANDIN}


def rates(servo: float) -> dict[str, dict[str, object]]:
    over: dict[str, dict[str, object]] = {n: {"rate_hz": servo} for n in
                                          ("encoder", "actuator", "controller")}
    if not REAL_CONTROLLER:
        over["controller"].update(setpoint_deg=10.0, follow_reference=False)
    return over


def pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


# ---------------------------------------------------------------- real time, one process
def one_process(executor: str, servo: float, warmup: float, window: float) -> dict:
    over = rates(servo)
    g = Graph(NODES, executor=executor, overrides=over, node_classes=controller_classes())
    try:
        g.spin_for(warmup)
        c0 = {n: node.stats.cycles for n, node in g.nodes.items()}
        g.plant_node.latency_ns.clear()
        w0, cpu0, sim0 = time.monotonic(), time.process_time(), g.plant_node.sim_time
        g.spin_for(window)
        wall, cpu = time.monotonic() - w0, time.process_time() - cpu0
        out = {"cpu": 100 * cpu / wall, "nodes": {},
               "sim_rate": (g.plant_node.sim_time - sim0) / wall}
        for n, node in g.nodes.items():
            achieved = (node.stats.cycles - c0[n]) / wall
            d = list(node.stats.durations)
            out["nodes"][n] = (node.p.rate_hz, achieved, 1e6 * pct(d, 0.5), 1e6 * pct(d, 0.99))
        lat = [x / 1e3 for x in g.plant_node.latency_ns]
        out["latency"] = (pct(lat, 0.5), pct(lat, 0.99), len(lat))
        out["overrun"] = g.plant_node.overrun_steps
        out["steps"] = g.plant_node.sim_time
    finally:
        g.close()
    return out


# ---------------------------------------------------------------- one process per node
def config_file(servo: float, tmp: Path) -> Path:
    """config/uarm.yaml with the servo nodes at ``servo`` Hz (and the stand-in controller)."""
    import re

    base = DEFAULT_CONFIG.read_text().split("bringup:")[0]
    for node in ("encoder", "actuator", "controller"):
        base = re.sub(rf"(\n{node}:\n  ros__parameters:\n    rate_hz: )[0-9.]+",
                      rf"\g<1>{servo}", base)
    if not REAL_CONTROLLER:
        base = re.sub(r"\ncontroller:\n  ros__parameters:\n(    .*\n)+",
                      f"\ncontroller:\n  ros__parameters:\n    rate_hz: {servo}\n"
                      "    setpoint_deg: 10.0\n    follow_reference: false\n", base)
    classes = "" if REAL_CONTROLLER else f'    node_classes: ["controller={STANDIN}"]\n'
    nodes = ", ".join(NODES)
    p = tmp / f"graph_{int(servo)}.yaml"
    p.write_text(base + f"bringup:\n  ros__parameters:\n    nodes: [{nodes}]\n{classes}")
    return p


def proc_cpu(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def diagnostics_listener():
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from uarm_msgs_py.names import DIAGNOSTICS

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node("bench_graph_listener", context=ctx)
    latest: dict[str, dict[str, str]] = {}

    def on(msg: DiagnosticArray) -> None:
        for st in msg.status:
            latest[st.name] = {kv.key: kv.value for kv in st.values}

    node.create_subscription(DiagnosticArray, DIAGNOSTICS, on, 100)
    ex = make_executor(ctx)
    ex.add_node(node)
    return ctx, node, ex, latest


def processes(servo: float, lockstep: bool, warmup: float, window: float, tmp: Path) -> dict:
    cfg = config_file(servo, tmp)
    cmd = [sys.executable, "-m", "uarm_ros.bringup", "--processes", "--config", str(cfg)]
    if lockstep:
        cmd.append("--lockstep")
    parent = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                              start_new_session=True)
    ctx, node, ex, latest = diagnostics_listener()
    try:
        spin_until(ex, lambda: all(n in latest for n in NODES), timeout=60)
        spin_until(ex, lambda: False, timeout=warmup)
        children = [int(p) for p in subprocess.run(
            ["pgrep", "-P", str(parent.pid)], capture_output=True, text=True).stdout.split()]
        cpu0 = {pid: proc_cpu(pid) for pid in children}
        sim0 = float(latest.get("plant", {}).get("sim_time_s", "nan"))
        w0 = time.monotonic()
        spin_until(ex, lambda: False, timeout=window)
        wall = time.monotonic() - w0
        cpu = {pid: 100 * (proc_cpu(pid) - c) / wall for pid, c in cpu0.items()
               if Path(f"/proc/{pid}").exists()}
        sim1 = float(latest.get("plant", {}).get("sim_time_s", "nan"))
        out = {"nodes": {n: (float(latest[n]["rate_hz"]), float(latest[n]["achieved_hz"]),
                             float(latest[n]["cycle_us_p50"]), float(latest[n]["cycle_us_p99"]))
                         for n in NODES if n in latest},
               "cpu": sum(cpu.values()), "cpu_each": sorted(cpu.values(), reverse=True),
               "latency": (float(latest["plant"].get("latency_us_p50", "nan")),
                           float(latest["plant"].get("latency_us_p99", "nan")), 0),
               "rtf": (sim1 - sim0) / wall if lockstep else float("nan")}
    finally:
        parent.send_signal(signal.SIGINT)
        try:
            parent.wait(timeout=30)
        except subprocess.TimeoutExpired:
            parent.kill()
        ex.shutdown()
        node.destroy_node()
        import rclpy
        rclpy.try_shutdown(context=ctx)
    return out


# ---------------------------------------------------------------- lockstep, one process
def lockstep_one_process(sim: float, servo: float) -> tuple[float, float]:
    over = rates(servo)
    g = Graph(NODES, lockstep=True, overrides=over, node_classes=controller_classes())
    try:
        spin_until(g.executor, lambda: g.plant_node.sim_time >= 0.2, timeout=60)
        s0, w0, c0 = g.plant_node.sim_time, time.monotonic(), time.process_time()
        spin_until(g.executor, lambda: g.plant_node.sim_time >= s0 + sim, timeout=600)
        wall = time.monotonic() - w0
        return (g.plant_node.sim_time - s0) / wall, 100 * (time.process_time() - c0) / wall
    finally:
        g.close()


def show(title: str, r: dict) -> None:
    lat = r["latency"]
    print(f"\n{title}: CPU {r['cpu']:.0f}% of one core"
          + (f" (per process {', '.join(f'{c:.0f}' for c in r['cpu_each'])})" if "cpu_each" in r
             else "")
          + f"; sense-to-actuate latency p50 {lat[0]:.0f} us, p99 {lat[1]:.0f} us"
          + (f"; simulated/wall time {r['sim_rate']:.3f} (overrun {r['overrun']} steps)"
             if "overrun" in r else ""))
    print(f"  {'node':<11}{'nominal Hz':>11}{'achieved Hz':>12}{'ratio':>8}{'cycle p50 us':>14}"
          f"{'p99 us':>9}")
    for n, (nom, ach, p50, p99) in r["nodes"].items():
        print(f"  {n:<11}{nom:>11.0f}{ach:>12.1f}{100 * ach / nom:>7.1f}%{p50:>14.1f}{p99:>9.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=6.0, help="measured seconds per run")
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--sim", type=float, default=5.0, help="lockstep: simulated seconds")
    ap.add_argument("--quick", action="store_true", help="events executor and 1 kHz only")
    ap.add_argument("--only", choices=("realtime", "lockstep"), help="one half of the benchmark")
    ap.add_argument("--controller", choices=("standin", "registry"), default="standin",
                    help="the test stand-in PD (default) or the registry's controller node")
    a = ap.parse_args()
    global REAL_CONTROLLER
    REAL_CONTROLLER = a.controller == "registry"
    import platform

    import rclpy

    print(f"graph benchmark: {', '.join(NODES)} (controller: "
          f"{'registry node' if REAL_CONTROLLER else 'test stand-in PD'}); python "
          f"{platform.python_version()}, rclpy {rclpy.__file__.split('/')[-3]}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    servos = [1000.0] if a.quick else [1000.0, 500.0]
    executors = ["events"] if a.quick else ["events", "single", "multi"]
    with tempfile.TemporaryDirectory() as tmp:
        for servo in servos if a.only != "lockstep" else []:
            for ex in executors:
                show(f"real time, one process, {ex} executor, servo nodes at {servo:.0f} Hz",
                     one_process(ex, servo, a.warmup, a.window))
            show(f"real time, one process per node, servo nodes at {servo:.0f} Hz",
                 processes(servo, False, a.warmup, a.window, Path(tmp)))
        print()
        for servo in servos if a.only != "realtime" else []:
            rtf, cpu = lockstep_one_process(a.sim, servo)
            print(f"lockstep, one process (events executor), servo nodes at {servo:.0f} Hz: "
                  f"real-time factor {rtf:.2f} (CPU {cpu:.0f}%)")
            r = processes(servo, True, a.warmup, a.window, Path(tmp))
            print(f"lockstep, one process per node, servo nodes at {servo:.0f} Hz: real-time "
                  f"factor {r['rtf']:.2f} (CPU {r['cpu']:.0f}% over {len(r['cpu_each'])} "
                  "processes)")


if __name__ == "__main__":
    main()
