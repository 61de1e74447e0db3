"""``make demo``: the UARM graph runs Example 4.3 as a user would run it.

``python -m uarm_ros.demo [--command TEXT] [--bags DIR] [--timeout S] [--config FILE]``

1. brings up the whole graph (plant = the simulated UARM, encoder, actuator, trajectory,
   controller, sequencer) in one process, in lockstep: simulated time, deterministic (the
   same bag every run) and faster than real time (1 kHz plant, servo nodes at the
   configuration's rate), so the demo needs no real-time guarantees of the machine;
2. records ``/uarm/*`` into a new bag ``bags/uarm_<date>_<time>`` (mcap);
3. publishes the command text ``ptp(90, 90, 90)`` on ``/uarm/sequencer/command`` (Example
   4.3: the 3-link UARM from [0, 0, 0] to [90, 90, 90] deg, Table 4.11's gains, the optimal
   sequence {3, 2, 1}) and prints the sequencer's statuses as they come;
4. stops the graph (brakes engaged, bag closed), draws Appendix B's four axes from the bag
   (``bag plot``) into ``<bag>/plot.png`` and its movie (``bag animate``, at twice real
   time) into ``<bag>/run.gif``, and prints a table of the times to set-point (the
   controller's) and the final errors per joint (true and measured, from the bag).

The status line that names the sequence {3, 2, 1} is followed by a note: the text names
{2, 3, 1} for Example 4.3, and both the cost (4.42) and the energy (4.45) pick {3, 2, 1}
(the README's "Example 4.3's optimal sequence" has the figures).

Exit status 0 when the command succeeded and every true final error is within one encoder
count; 1 otherwise (2: a configuration error). ``--timeout`` bounds the wall time (default
50 s). ``--report`` prints the design report of the default UARM instead (what ``make
demo`` did before the graph existed: coupling of every actuator placement, optimal locking
angles, plots in ``out/demo``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uarm_ros.command_line import CommandLineParser

COMMAND = "ptp(90, 90, 90)"
SEQUENCE_NOTE = ("  note: the text names {2,3,1} for Example 4.3; both its cost (4.42) and the energy "
                 "(4.45) pick {3,2,1} (README: \"Example 4.3's optimal sequence\")")
ANIMATION_SPEED = 2.0
COUNT_DEG = 360.0 / 4096
WALL_TIMEOUT_S = 50.0


def _parser() -> argparse.ArgumentParser:
    p = CommandLineParser(prog="python -m uarm_ros.demo",
                          description="Run Example 4.3 through the UARM graph (lockstep), "
                                      "record a bag, plot it, print the results.")
    p.add_argument("--command", default=COMMAND, help=f"command text (default {COMMAND!r})")
    p.add_argument("--bags", default="bags", help="folder of the new bag (default bags/)")
    p.add_argument("--config", help="ROS 2 parameter file (default config/uarm.yaml)")
    p.add_argument("--timeout", type=float, default=WALL_TIMEOUT_S, metavar="S",
                   help=f"wall-time bound (default {WALL_TIMEOUT_S:g} s)")
    p.add_argument("--report", action="store_true",
                   help="print the design report of the default UARM instead")
    p.add_argument("--arm", default="config/arms/uarm3.yaml", help="--report: the arm file")
    p.add_argument("--out", default="out/demo", help="--report: folder for its plots")
    p.add_argument("--grid", type=int, default=120, help="--report: grid of the maps")
    return p


def design_report_main(args: argparse.Namespace) -> int:
    from uarm_ros.analysis.report import design_report
    from uarm_ros.model import Arm

    arm = Arm.from_yaml(args.arm)
    report = design_report(arm, n_a=1, grid=args.grid, out_dir=Path(args.out),
                           progress=lambda msg: print(f"  .. {msg}", file=sys.stderr, flush=True))
    print(report.render())
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.report:
        return design_report_main(args)
    if not args.timeout > 0:
        print(f"demo: --timeout {args.timeout}: must be > 0 s", file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("MPLBACKEND", "Agg")
    bag = Path(args.bags) / time.strftime("uarm_%Y%m%d_%H%M%S")
    while bag.exists():                      # two demos within a second
        bag = bag.with_name(bag.name + "_1")
    bag.parent.mkdir(parents=True, exist_ok=True)
    wall0 = time.monotonic()
    outcome = run_graph(args.command, bag, args.config, args.timeout)
    if outcome is None:
        return 2
    end, result = outcome
    from uarm_ros.recording.plot import plot_bag

    plot = plot_bag(bag, bag / "plot.png")
    movie = animate_bag(bag, bag / "run.gif")
    finals = final_angles(bag)
    print(f"\nbag:  {bag}  (python -m uarm_ros.bag info {bag})")
    print(f"plot: {plot.path}" + (f"  (missing: {'; '.join(plot.notes)})" if plot.notes else ""))
    print(f"animation: {movie}")
    ok = end is not None and end.state.value == "succeeded"
    print(f"\n{args.command}: {end.state.value if end else 'no end'}"
          f"{': ' + end.message if end and end.message and not ok else ''}")
    ok = print_table(args.command, result, finals) and ok
    print(f"\nwall time {time.monotonic() - wall0:.1f} s")
    return 0 if ok else 1


def run_graph(command: str, bag: Path, config: str | None, timeout: float
              ) -> tuple[Any, Any] | None:
    """Bring up the graph, record, send the command, wait for its end; (end event, the
    controller's final status of its last goal). None on a configuration error."""
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from uarm_msgs_py.controller_msgs import parse_controller_status
    from uarm_msgs_py.names import CONTROLLER_STATUS, SEQUENCER_COMMAND, SEQUENCER_STATUS
    from uarm_msgs_py.qos import COMMAND_QOS, STATUS_QOS
    from uarm_msgs_py.status import parse_status
    from uarm_ros.nodes.bringup import Graph
    from uarm_ros.nodes.param_file import ConfigError
    from uarm_ros.nodes.params import ParamError
    from uarm_ros.recording.send import format_event

    deadline = time.monotonic() + timeout
    context = rclpy.Context()
    rclpy.init(context=context)
    graph = None
    try:
        try:
            graph = Graph(config=config, lockstep=True, context=context, record=str(bag))
        except (ConfigError, ParamError) as exc:
            print(f"demo: {exc}", file=sys.stderr)
            return None
        print(f"graph: {', '.join(graph.nodes)} in lockstep, one process; recording to {bag}")
        user = Node("uarm_demo", context=context)
        graph.executor.add_node(user)
        events: list[Any] = []
        results: list[Any] = []
        noted: list[str] = []

        def on_status(msg: String) -> None:
            event = parse_status(msg.data)
            events.append(event)
            print(f"  t={graph.plant_node.sim_time:6.3f} s  {format_event(event)}", flush=True)
            note = sequence_note(command, event.message, noted)
            if note:
                noted.append(note)
                print(note, flush=True)

        user.create_subscription(String, SEQUENCER_STATUS, on_status, STATUS_QOS)
        user.create_subscription(String, CONTROLLER_STATUS, lambda m: results.append(
            parse_controller_status(m.data)), STATUS_QOS)  # type: ignore[attr-defined]
        pub = user.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
        left = max(deadline - time.monotonic(), 0.1)
        if not graph.spin_until(lambda: pub.get_subscription_count() > 0, timeout=left):
            print("demo: the sequencer does not subscribe to its commands", file=sys.stderr)
            return None, None
        print(f"sending {command!r}")
        pub.publish(String(data=command))

        def ended() -> bool:
            return any(e.terminal for e in events)

        graph.spin_until(ended, timeout=max(deadline - time.monotonic(), 0.1))
        end = next((e for e in events if e.terminal), None)
        if end is None:
            print(f"demo: no end within {timeout:g} s of wall time; aborting", file=sys.stderr)
            pub.publish(String(data="abort()"))
            graph.spin_until(lambda: len([e for e in events if e.terminal]) >= 2, timeout=5.0)
        done = [r for r in results if r.terminal and r.kind != "mode"]
        user.destroy_node()
        return end, (done[-1] if done else None)
    finally:
        if graph is not None:
            graph.close()
        rclpy.try_shutdown(context=context)


def sequence_note(command: str, message: str, noted: Sequence[str] = ()) -> str | None:
    """The note after the first status of Example 4.3 that names the sequence {3, 2, 1}
    (issue: the text names {2, 3, 1} and the demo must say why it runs another)."""
    if noted or command != COMMAND or "sequence [3, 2, 1]" not in (message or ""):
        return None
    return SEQUENCE_NOTE


def animate_bag(bag: Path, out: Path) -> str:
    """``bag animate`` of the demo's bag at :data:`ANIMATION_SPEED`; the file and what it
    holds, or why there is none."""
    from uarm_ros.recording.animate import bag_frames
    from uarm_ros.recording.bagfile import BagError
    from uarm_ros.visualization import AnimationError, render
    from uarm_ros.visualization.cli import describe

    try:
        return describe(render(bag_frames(bag, speed=ANIMATION_SPEED), out)).removeprefix(
            "animation: ")
    except (AnimationError, BagError) as exc:
        return f"none ({exc})"


def final_angles(bag: Path) -> dict[str, Any]:
    """The last true and measured joint angles (rad) in the bag."""
    from uarm_msgs_py.names import JOINT_STATES, TRUE_STATE
    from uarm_ros.recording.bagfile import read_messages

    last: dict[str, Any] = {}
    for m in read_messages(bag, [JOINT_STATES, TRUE_STATE]):
        last[m.topic] = [float(v) for v in m.msg.position]
    return {"true": last.get(TRUE_STATE), "measured": last.get(JOINT_STATES)}


def _goal_deg(command: str) -> list[float] | None:
    text = command.split("/*")[0].strip()
    if not (text.startswith("ptp(") and text.endswith(")")):
        return None
    try:
        return [float(v) for v in text[4:-1].split(",")]
    except ValueError:
        return None


def print_table(command: str, result: Any, finals: dict[str, Any]) -> bool:
    """The table of times to set-point and final errors; True when every true error is
    within one encoder count."""
    goal = _goal_deg(command)
    true, measured = finals.get("true"), finals.get("measured")
    if goal is None or true is None or len(goal) != len(true):
        print("(no ptp set-point or no true state in the bag: no table)")
        return result is not None and result.state == "succeeded"
    reach = result.reach_times if result is not None else {}
    print(f"\n{'joint':>5}  {'set-point':>10}  {'time to set-point':>17}  "
          f"{'final error (true)':>18}  {'final error (encoder)':>21}")
    ok = True
    for j, qd in enumerate(goal, start=1):
        e_true = qd - math.degrees(true[j - 1])
        e_meas = qd - math.degrees(measured[j - 1]) if measured else math.nan
        t = reach.get(j)
        ok = ok and abs(e_true) <= COUNT_DEG
        print(f"{j:>5}  {qd:>8.1f} deg  {'-' if t is None else f'{t:.3f} s':>17}  "
              f"{e_true:>+14.4f} deg  {e_meas:>+17.4f} deg")
    print(f"(errors q^d - q; one encoder count = {COUNT_DEG:.4f} deg; times from the "
          "controller's start of the goal)")
    return ok


if __name__ == "__main__":
    sys.exit(main())
