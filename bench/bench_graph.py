"""The node graph's timing beside a bare-rclpy anchor of the same shape, in the same run.

    .venv/bin/python bench/bench_graph.py [--window 6] [--warmup 2] [--quick]
                                          [--controller standin|registry]

Anchor (issue 12): plant timer 1 kHz -> encoder -> controller -> actuator -> plant, plain
rclpy nodes in one process on the EventsExecutor, sensor_msgs/JointState, reliable
keep-last 1, trivial arithmetic; ``timer``: every stage on its own 1 kHz timer reading the
latest message, ``input``: every stage computing on its input's arrival. For lockstep the
anchor is the same four hops free-running (each stage publishing on arrival, the plant
sending the next sample when the actuation is back): what DDS allows per tick, in one
process and with one process per stage.

The graph: plant, encoder, actuator, trajectory and a controller (the test stand-in, a PD
on joint 1 holding it at 10 deg: tests/nodes/standin.py; ``--controller registry`` runs
the registry's controller node), 3-link UARM, servo nodes at 1 kHz:
- real time, one process: for each trigger (``timer``, ``input``) with the local bus
  (``bus``: in-process delivery between the nodes, the default) and without it (``dds``);
  every node's achieved rate over the window against its nominal rate, the latency from
  the sample time of the counts a command was made of to that command's arrival at the
  plant (p50/p99), the process's CPU (% of one core), each node's cycle cost (p50/p99);
  each figure also as a ratio to the anchor of the same trigger, measured just before;
- real time, one process per node (``bringup --processes``, the shipped trigger: input):
  rates from each node's /uarm/diagnostics, the plant's latency, the CPU of every process;
- lockstep: the real-time factor (simulated / wall seconds) in one process (bus and dds)
  and with one process per node, and the ticks per second against the anchor's loops; and
  the simulated seconds per CPU second of the graph, which a loaded machine changes least.
Prints the load average first. Figures depend on the machine and its load (2 shared cores
here): the ratios are the part that survives a noisy machine.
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
from typing import Any

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uarm_ros.nodes.bringup import Graph  # noqa: E402
from uarm_ros.nodes.param_file import DEFAULT_CONFIG  # noqa: E402
from uarm_ros.nodes.run import make_executor, spin_until  # noqa: E402

NODES = ["plant", "encoder", "actuator", "trajectory", "controller"]
SERVO = ("encoder", "actuator", "controller")
STANDIN = "tests.nodes.standin:StandInController"
CLK = os.sysconf("SC_CLK_TCK")
REAL_CONTROLLER = False
"""Set by --controller: the registry's controller node instead of the stand-in."""


def pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


# ---------------------------------------------------------------- the bare-rclpy anchor
def anchor(trigger: str, warmup: float, window: float) -> dict[str, Any]:
    """The chain of the module docstring in plain rclpy: rates, latency, CPU."""
    import rclpy
    import rclpy.experimental
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = rclpy.experimental.EventsExecutor(context=ctx)
    latency: list[int] = []

    class Stage(Node):
        def __init__(self, name: str, src: str, dst: str) -> None:
            super().__init__(f"anchor_{name}", context=ctx)
            self.pub = self.create_publisher(JointState, dst, qos)
            self.out = JointState(name=["joint1", "joint2", "joint3"])
            self.latest: JointState | None = None
            self.fresh = False
            self.cycles = 0
            self.create_subscription(JointState, src, self.on_msg, qos)
            if trigger == "timer":
                self.create_timer(0.001, self.on_timer)

        def on_msg(self, msg: JointState) -> None:
            self.latest, self.fresh = msg, True
            if trigger == "input":
                self.work()

        def on_timer(self) -> None:
            if self.fresh:
                self.work()

        def work(self) -> None:
            msg = self.latest
            assert msg is not None
            self.fresh = False
            self.out.header.stamp = msg.header.stamp
            self.out.position = [2.0 * p + 1.0 for p in msg.position]
            self.pub.publish(self.out)
            self.cycles += 1

    class AnchorPlant(Node):
        def __init__(self) -> None:
            super().__init__("anchor_plant", context=ctx)
            self.pub = self.create_publisher(JointState, "/anchor/counts", qos)
            self.msg = JointState(name=["joint1", "joint2", "joint3"], position=[0.0] * 3)
            self.cycles = 0
            self.last = -1
            self.create_subscription(JointState, "/anchor/act", self.on_act, qos)
            self.create_timer(0.001, self.step)

        def step(self) -> None:
            sec, nsec = divmod(time.time_ns(), 1_000_000_000)
            self.msg.header.stamp.sec, self.msg.header.stamp.nanosec = sec, nsec
            self.pub.publish(self.msg)
            self.cycles += 1

        def on_act(self, msg: JointState) -> None:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if stamp != self.last:
                self.last = stamp
                latency.append(time.time_ns() - stamp)

    plant = AnchorPlant()
    stages = [Stage("encoder", "/anchor/counts", "/anchor/js"),
              Stage("controller", "/anchor/js", "/anchor/cmd"),
              Stage("actuator", "/anchor/cmd", "/anchor/act")]
    nodes = [plant, *stages]
    for n in nodes:
        ex.add_node(n)
    try:
        spin_until(ex, lambda: False, timeout=warmup, slice_s=0.05)
        c0 = [n.cycles for n in nodes]
        latency.clear()
        w0, cpu0 = time.monotonic(), time.process_time()
        spin_until(ex, lambda: False, timeout=window, slice_s=0.05)
        wall, cpu = time.monotonic() - w0, time.process_time() - cpu0
        lat = [x / 1e3 for x in latency]
        return {"cpu": 100 * cpu / wall, "latency": (pct(lat, 0.5), pct(lat, 0.99)),
                "rates": {name: (n.cycles - c) / wall for name, n, c in
                          zip(("plant", "encoder", "controller", "actuator"), nodes, c0,
                              strict=True)}}
    finally:
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


LOOP = ["/loop/counts", "/loop/js", "/loop/cmd", "/loop/act"]


def _loop_stage(ctx: Any, i: int, loops: list[int]) -> tuple[Any, Any]:
    """Stage ``i`` of the free-running loop: relays LOOP[i] to LOOP[i + 1] on arrival."""
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    node = Node(f"loop_{i}", context=ctx)
    pub = node.create_publisher(JointState, LOOP[(i + 1) % 4], qos)
    out = JointState(name=["joint1", "joint2", "joint3"], position=[0.0] * 3)

    def relay(msg: JointState) -> None:
        loops[0] += 1
        out.header.stamp = msg.header.stamp
        out.position = [p + 1.0 for p in msg.position]
        pub.publish(out)

    node.create_subscription(JointState, LOOP[i], relay, qos)
    return node, pub


def anchor_free_running(window: float) -> float:
    """Loops per second of the four hops publishing on arrival in one process."""
    import rclpy
    import rclpy.experimental
    from sensor_msgs.msg import JointState

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = rclpy.experimental.EventsExecutor(context=ctx)
    counts = [[0] for _ in LOOP]
    stages = [_loop_stage(ctx, i, counts[i]) for i in range(4)]
    for node, _ in stages:
        ex.add_node(node)
    try:
        spin_until(ex, lambda: all(p.get_subscription_count() for _, p in stages), timeout=10)
        stages[-1][1].publish(JointState(name=["joint1", "joint2", "joint3"], position=[0.0] * 3))
        spin_until(ex, lambda: counts[0][0] > 100, timeout=10)
        n0, w0 = counts[0][0], time.monotonic()
        spin_until(ex, lambda: False, timeout=window, slice_s=0.05)
        return (counts[0][0] - n0) / (time.monotonic() - w0)
    finally:
        ex.shutdown()
        for node, _ in stages:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def loop_stage_main(i: int, window: float) -> None:
    """One stage of the loop in its own process (``--loop-stage``); stage 3 starts the
    loop, stage 0 prints the loops per second."""
    import rclpy
    import rclpy.experimental
    from sensor_msgs.msg import JointState

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = rclpy.experimental.EventsExecutor(context=ctx)
    loops = [0]
    node, pub = _loop_stage(ctx, i, loops)
    ex.add_node(node)
    spin_until(ex, lambda: pub.get_subscription_count() > 0, timeout=30)
    if i == 3:
        spin_until(ex, lambda: False, timeout=2.0)       # every stage matched by then
        pub.publish(JointState(name=["joint1", "joint2", "joint3"], position=[0.0] * 3))
    spin_until(ex, lambda: loops[0] > 100, timeout=30)
    n0, w0 = loops[0], time.monotonic()
    spin_until(ex, lambda: False, timeout=window, slice_s=0.05)
    if i == 0:
        print((loops[0] - n0) / (time.monotonic() - w0), flush=True)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def anchor_processes(window: float) -> float:
    """Loops per second of the four hops with one process per stage."""
    procs = [subprocess.Popen([sys.executable, __file__, "--loop-stage", str(i), "--window",
                               str(window)], stdout=subprocess.PIPE, text=True)
             for i in range(4)]
    out = procs[0].communicate(timeout=window + 90)[0]
    for p in procs[1:]:
        p.wait(timeout=60)
    return float(out.strip().splitlines()[-1])


# ---------------------------------------------------------------- the graph, one process
def overrides(trigger: str) -> dict[str, dict[str, object]]:
    over: dict[str, dict[str, object]] = {n: {"rate_hz": 1000.0, "trigger": trigger}
                                          for n in SERVO}
    if not REAL_CONTROLLER:
        over["controller"].update(setpoint_deg=10.0, follow_reference=False)
    return over


def classes() -> dict[str, str]:
    return {} if REAL_CONTROLLER else {"controller": STANDIN}


def one_process(trigger: str, bus: bool, warmup: float, window: float) -> dict[str, Any]:
    g = Graph(NODES, overrides=overrides(trigger), node_classes=classes(), local_delivery=bus)
    try:
        g.spin_for(warmup)
        c0 = {n: node.stats.cycles for n, node in g.nodes.items()}
        plant = g.plant_node
        plant.latency_ns.clear()
        w0, cpu0 = time.monotonic(), time.process_time()
        g.spin_for(window)
        wall, cpu = time.monotonic() - w0, time.process_time() - cpu0
        nodes = {}
        for n, node in g.nodes.items():
            d = list(node.stats.durations)
            nodes[n] = (node.p.rate_hz, (node.stats.cycles - c0[n]) / wall,
                        1e6 * pct(d, 0.5), 1e6 * pct(d, 0.99))
        lat = [x / 1e3 for x in plant.latency_ns]
        return {"cpu": 100 * cpu / wall, "nodes": nodes, "latency": (pct(lat, 0.5), pct(lat, 0.99)),
                "overrun": plant.overrun_steps}
    finally:
        g.close()


# ---------------------------------------------------------------- one process per node
def config_file(tmp: Path, trigger: str) -> Path:
    """config/uarm.yaml with the servo nodes' trigger, the stand-in controller unless the
    registry's is asked for, and only the benchmark's nodes."""
    import yaml

    data = yaml.safe_load(DEFAULT_CONFIG.read_text())
    for n in SERVO:
        data[n]["ros__parameters"].update(rate_hz=1000.0, trigger=trigger)
    bringup = {"nodes": NODES}
    if not REAL_CONTROLLER:
        data["controller"] = {"ros__parameters": overrides(trigger)["controller"]}
        bringup["node_classes"] = [f"controller={STANDIN}"]
    data["bringup"] = {"ros__parameters": bringup}
    p = tmp / f"graph_{trigger}.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def proc_cpu(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def diagnostics_listener() -> tuple[Any, Any, Any, dict[str, dict[str, str]]]:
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


def processes(lockstep: bool, warmup: float, window: float, tmp: Path) -> dict[str, Any]:
    import rclpy

    cmd = [sys.executable, "-m", "uarm_ros.bringup", "--processes", "--config",
           str(config_file(tmp, "input"))]
    if lockstep:
        cmd.append("--lockstep")
    parent = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, start_new_session=True)
    ctx, node, ex, latest = diagnostics_listener()
    try:
        spin_until(ex, lambda: all(n in latest for n in NODES), timeout=60)
        spin_until(ex, lambda: False, timeout=warmup)
        children = [int(p) for p in subprocess.run(
            ["pgrep", "-P", str(parent.pid)], capture_output=True, text=True).stdout.split()]
        cpu0 = {pid: proc_cpu(pid) for pid in children}
        sim0 = float(latest["plant"]["sim_time_s"])
        w0 = time.monotonic()
        spin_until(ex, lambda: False, timeout=window)
        wall = time.monotonic() - w0
        cpu = {pid: 100 * (proc_cpu(pid) - c) / wall for pid, c in cpu0.items()
               if Path(f"/proc/{pid}").exists()}
        sim1 = float(latest["plant"]["sim_time_s"])
        return {"nodes": {n: (float(latest[n]["rate_hz"]), float(latest[n]["achieved_hz"]),
                              float(latest[n]["cycle_us_p50"]), float(latest[n]["cycle_us_p99"]))
                          for n in NODES if n in latest},
                "cpu": sum(cpu.values()), "cpu_each": sorted(cpu.values(), reverse=True),
                "latency": (float(latest["plant"].get("latency_us_p50", "nan")),
                            float(latest["plant"].get("latency_us_p99", "nan"))),
                "rtf": (sim1 - sim0) / wall}
    finally:
        parent.send_signal(signal.SIGINT)
        try:
            parent.wait(timeout=30)
        except subprocess.TimeoutExpired:
            parent.kill()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


# ---------------------------------------------------------------- lockstep, one process
def lockstep_one_process(sim: float, bus: bool) -> tuple[float, float]:
    g = Graph(NODES, lockstep=True, overrides=overrides("input"), node_classes=classes(),
              local_delivery=bus)
    try:
        plant = g.plant_node
        spin_until(g.executor, lambda: plant.sim_time >= 0.2, timeout=60)
        s0, w0, c0 = plant.sim_time, time.monotonic(), time.process_time()
        spin_until(g.executor, lambda: plant.sim_time >= s0 + sim, timeout=600)
        wall = time.monotonic() - w0
        return (plant.sim_time - s0) / wall, 100 * (time.process_time() - c0) / wall
    finally:
        g.close()


# ---------------------------------------------------------------- report
def per_cpu(rtf: float, cpu_percent: float) -> str:
    """Simulated seconds per CPU second the graph used: what a run costs, the figure that
    holds on a loaded machine (the real-time factor is this times the share of a core the
    graph got)."""
    return f"{rtf / (cpu_percent / 100):.2f} simulated s per CPU s"


def show(title: str, r: dict[str, Any], base: dict[str, Any] | None) -> None:
    lat = r["latency"]
    ratio = ""
    if base is not None:
        ratio = (f" = {r['cpu'] / base['cpu']:.2f} x the anchor's CPU, latency p50 "
                 f"{lat[0] / base['latency'][0]:.2f} x, p99 {lat[1] / base['latency'][1]:.2f} x")
    each = f" (per process {', '.join(f'{c:.0f}' for c in r['cpu_each'])})" if "cpu_each" in r else ""
    print(f"\n{title}: CPU {r['cpu']:.0f}% of one core{each}; sense-to-actuate p50 "
          f"{lat[0]:.0f} us, p99 {lat[1]:.0f} us{ratio}")
    print(f"  {'node':<11}{'nominal Hz':>11}{'achieved Hz':>12}{'ratio':>8}{'cycle p50 us':>14}"
          f"{'p99 us':>9}")
    for n, (nom, ach, p50, p99) in r["nodes"].items():
        print(f"  {n:<11}{nom:>11.0f}{ach:>12.1f}{100 * ach / nom:>7.1f}%{p50:>14.1f}{p99:>9.1f}")


def show_anchor(trigger: str, a: dict[str, Any]) -> None:
    rates = ", ".join(f"{n} {100 * r / 1000:.1f}%" for n, r in a["rates"].items())
    print(f"\nanchor (bare rclpy), trigger {trigger}: CPU {a['cpu']:.0f}% of one core; "
          f"sense-to-actuate p50 {a['latency'][0]:.0f} us, p99 {a['latency'][1]:.0f} us; "
          f"rates {rates}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=6.0, help="measured seconds per run")
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--sim", type=float, default=5.0, help="lockstep: simulated seconds")
    ap.add_argument("--quick", action="store_true",
                    help="trigger input with the bus only, and lockstep in one process")
    ap.add_argument("--only", choices=("realtime", "lockstep"), help="one half of the benchmark")
    ap.add_argument("--controller", choices=("standin", "registry"), default="standin",
                    help="the test stand-in PD (default) or the registry's controller node")
    ap.add_argument("--loop-stage", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.loop_stage is not None:
        loop_stage_main(a.loop_stage, a.window)
        return
    global REAL_CONTROLLER
    REAL_CONTROLLER = a.controller == "registry"
    import platform

    print(f"graph benchmark: {', '.join(NODES)} (controller: "
          f"{'registry node' if REAL_CONTROLLER else 'test stand-in PD'}); python "
          f"{platform.python_version()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    triggers = ["input"] if a.quick else ["timer", "input"]
    buses = [True] if a.quick else [True, False]
    with tempfile.TemporaryDirectory() as tmp:
        if a.only != "lockstep":
            for trigger in triggers:
                base = anchor(trigger, a.warmup, a.window)
                show_anchor(trigger, base)
                for bus in buses:
                    show(f"graph, one process, trigger {trigger}, {'bus' if bus else 'dds'}",
                         one_process(trigger, bus, a.warmup, a.window), base)
            if not a.quick:
                show("graph, one process per node, trigger input",
                     processes(False, a.warmup, a.window, Path(tmp)), None)
        if a.only != "realtime":
            loops = anchor_free_running(a.window)
            print(f"\nlockstep anchor (bare rclpy, four hops free-running): {loops:.0f} loops/s")
            for bus in buses:
                rtf, cpu = lockstep_one_process(a.sim, bus)
                print(f"lockstep, one process, {'bus' if bus else 'dds'}: real-time factor "
                      f"{rtf:.2f} (CPU {cpu:.0f}%) = {1000 * rtf / loops:.2f} x the anchor's "
                      f"loops per second; {per_cpu(rtf, cpu)}")
            if not a.quick:
                per = anchor_processes(a.window)
                print(f"lockstep anchor, one process per stage: {per:.0f} loops/s")
                r = processes(True, a.warmup, a.window, Path(tmp))
                print(f"lockstep, one process per node: real-time factor {r['rtf']:.2f} (CPU "
                      f"{r['cpu']:.0f}% over {len(r['cpu_each'])} processes) = "
                      f"{1000 * r['rtf'] / per:.2f} x the anchor's loops per second; "
                      f"{per_cpu(r['rtf'], r['cpu'])}")
    print(f"\nload average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
