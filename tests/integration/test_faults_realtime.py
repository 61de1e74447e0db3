"""Issue 13's reproductions that are about time, on the graph in real time in one process:

- a 1 MB command stopped ``/uarm/joint_states`` for 23 s: now it is refused at once, and
  the joint states' largest gap while it is sent and answered is within a few times the
  largest gap of the same graph before it (measured in the same run);
- ``plan(0, 30, 0)`` on the 3-link arm at 1 deg took 10.9 s and 2.4 GB in a thread of the
  graph's process, with joint-state gaps of 118 ms: now it runs in the worker process, its
  progress in the status, the graph's process neither growing nor pausing.
Ratios to a baseline of the same run, never absolute times (a loaded 2-core machine)."""

from __future__ import annotations

import resource
import time

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tests.integration.session import write_config
from uarm_msgs_py.names import JOINT_STATES, SEQUENCER_COMMAND, SEQUENCER_STATUS
from uarm_msgs_py.qos import COMMAND_QOS, STATE_LOG_QOS, STATUS_QOS
from uarm_msgs_py.status import State, is_tagged, parse_status, tag_command
from uarm_ros.nodes.bringup import Graph

NODES = ["plant", "encoder", "actuator", "trajectory", "controller", "sequencer"]


class Watch:
    """Arrival times of the joint states, statuses of tagged commands."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        self.node = Node("realtime_watch", context=graph.context)
        self.arrivals: list[float] = []
        self.events = []
        self.node.create_subscription(JointState, JOINT_STATES,
                                      lambda m: self.arrivals.append(time.monotonic()),
                                      STATE_LOG_QOS)
        self.node.create_subscription(String, SEQUENCER_STATUS,
                                      lambda m: self.events.append(parse_status(m.data)),
                                      STATUS_QOS)
        self.pub = self.node.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
        graph.executor.add_node(self.node)
        assert graph.spin_until(lambda: self.pub.get_subscription_count() > 0
                                and len(self.arrivals) > 100, timeout=60)

    def gaps(self, since: float, until: float) -> list[float]:
        """The intervals between joint states received in [since, until], sorted."""
        t = [a for a in self.arrivals if since <= a <= until]
        return sorted(b - a for a, b in zip(t, t[1:], strict=False))

    def gap(self, since: float, until: float) -> float:
        return self.gaps(since, until)[-1]

    def p99(self, since: float, until: float) -> float:
        g = self.gaps(since, until)
        return g[int(0.99 * (len(g) - 1))]

    def send(self, text: str, client: str) -> None:
        self.pub.publish(String(data=tag_command(text, client)))

    def of(self, client: str):
        return [e for e in self.events if is_tagged(e, client)]

    def end(self, client: str):
        return next((e for e in self.of(client) if e.terminal), None)


def test_a_megabyte_command_is_refused_without_stopping_the_joint_states(ctx, tmp_path):
    with Graph(NODES, config=str(write_config(tmp_path / "g.yaml")), context=ctx) as g:
        w = Watch(g)
        t0 = time.monotonic()
        g.spin_for(3.0)
        baseline = w.gap(t0, time.monotonic())
        t1 = time.monotonic()
        w.send("lock(" + "2," * 524288 + "2)", "mb")
        assert g.spin_until(lambda: w.end("mb") is not None, timeout=60)
        g.spin_for(1.0)
        during = w.gap(t1, time.monotonic())
        end = w.end("mb")
        assert end.state is State.REJECTED and "the limit is 4096" in end.message
        w.send("ptp(5, 0, 0)", "after")
        assert g.spin_until(lambda: w.end("after") is not None, timeout=120)
        assert w.end("after").state is State.SUCCEEDED, w.end("after").message
        w.node.destroy_node()
    print(f"\njoint-state gaps: largest {1e3 * baseline:.1f} ms before, {1e3 * during:.1f} ms "
          "while 1 MB was sent and refused")
    assert during < max(4 * baseline, 0.1), (baseline, during)


def test_planning_runs_in_the_worker_process_and_the_graph_goes_on(ctx, tmp_path):
    """plan(0, 30, 0), the 3-link UARM, 1 deg, no obstacles (the issue's case). Observed
    here: 6-21 s of planning depending on the load, its progress reported; the graph's own
    peak RSS grew by 0-2 MB; the joint states' 99th-percentile interval 3-7 ms against 2-3
    ms idle (the worker takes a core of two), their largest gap 8-48 ms alone and once 120
    ms in a loaded full run, as large as the idle graph's own hiccups (76 ms seen). Asserted:
    the p99 within 3 times the idle one or 10 ms (5 periods), no gap of a second. The plan is
    aborted once made: its execution is not the point; a ptp runs after it."""
    cfg = write_config(tmp_path / "g.yaml", sequencer={"plan_timeout_s": 600.0})
    with Graph(NODES, config=str(cfg), context=ctx) as g:
        w = Watch(g)
        t0 = time.monotonic()
        g.spin_for(3.0)
        baseline, baseline_p99 = w.gap(t0, time.monotonic()), w.p99(t0, time.monotonic())
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss      # KiB
        t1 = time.monotonic()
        w.send("plan(0, 30, 0)", "plan")

        def made() -> bool:
            return any(e.task and e.message.startswith("plan: ") for e in w.of("plan")) or \
                w.end("plan") is not None

        assert g.spin_until(made, timeout=900), [e.message for e in w.of("plan")]
        t2 = time.monotonic()
        during, during_p99 = w.gap(t1, t2), w.p99(t1, t2)
        grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
        progress = [e.message for e in w.of("plan") if e.message.startswith("planning: ")]
        worker = g["sequencer"]._planner
        assert worker is not None and worker.pid is not None
        w.send("abort()", "stop")
        assert g.spin_until(lambda: w.end("plan") is not None, timeout=60)
        w.send("ptp(5, 0, 0)", "after")              # and the graph runs a ptp after it
        assert g.spin_until(lambda: w.end("after") is not None, timeout=120)
        assert w.end("after").state is State.SUCCEEDED, w.end("after").message
        w.node.destroy_node()
    print(f"\nplanning: {t2 - t1:.1f} s in the worker process; progress messages "
          f"{len(progress)}; the graph's peak RSS grew {grown_mb:.0f} MB; joint-state "
          f"intervals p99 / largest: {1e3 * baseline_p99:.1f} / {1e3 * baseline:.1f} ms idle, "
          f"{1e3 * during_p99:.1f} / {1e3 * during:.1f} ms while planning")
    assert progress, "no progress in the status"
    assert grown_mb < 200
    assert during_p99 < max(3 * baseline_p99, 0.010), (baseline_p99, during_p99)
    assert during < 1.0, during
