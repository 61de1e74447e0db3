"""``python -m uarm_ros.plan``: a collision-free sequence of A/P/AP motions (chapter 5).

Joint numbers are 1-based and angles in degrees here (the user edge).

``--execute`` then runs the plan closed loop on the simulated plant with the VSC
(:func:`uarm_ros.simulation.plan_execution.simulate_plan`: P segments in 10 deg steps on
fifth-order polynomials, section 5.2) and checks every sample of the true state against
the plan and the obstacle file's obstacles (not thickened by ``--margin``); ``--json``
adds an ``"executed"`` object (max deviation from the plan in deg, min clearance in m,
collisions, final error per joint in deg, events, timings) and ``--plot`` overlays the
executed path.

``--animate FILE.gif|FILE.mp4`` (with ``--execute``) writes the executed run as an
animation: the arm among the obstacles, its brakes, each step's motion and planned end
(the ghost), the time.

Exit status: 0 with a plan (and, with ``--execute``, an execution that completed without a
collision, a slip or a deviation beyond ``--tolerance``); 1 when no path exists (the reason
on stderr, one line); 2 for bad arguments or files; 3 when the execution failed its check
(the reasons on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from uarm_ros.command_line import CommandLineParser
from uarm_ros.model import Arm, ArmConfigError, JointRoles, JointRolesError
from uarm_ros.planning.errors import NoPathError, PlanningError
from uarm_ros.planning.obstacles import Obstacles, load_obstacles
from uarm_ros.planning.planner import Plan, plan_path
from uarm_ros.units import deg_to_rad, parse_degrees, rad_to_deg


class UsageError(ValueError):
    """A bad command-line argument or input file; the message is the line the user sees."""


def build_parser() -> argparse.ArgumentParser:
    p = CommandLineParser(
        prog="python -m uarm_ros.plan",
        description="Plan a collision-free path of A, P and AP motions with the fewest switches "
                    "(Bergerman 1996, chapter 5). Angles in degrees, joints numbered from 1.")
    p.add_argument("--arm", required=True, help="arm file (config/arms/*.yaml); gravity must be 0")
    p.add_argument("--active", required=True,
                   help="active joints, e.g. '1' or '1,3', or a configuration such as '2AP'")
    p.add_argument("--from", dest="start", required=True, metavar="DEG,...",
                   help="start configuration (deg)")
    p.add_argument("--to", dest="goal", required=True, metavar="DEG,...",
                   help="goal configuration (deg)")
    p.add_argument("--obstacles", metavar="FILE", help="obstacle file (config/obstacles/*.yaml)")
    p.add_argument("--resolution", type=float, metavar="DEG",
                   help="cell size of the configuration-space map (default 1 deg for 2 joints, "
                        "5 deg for more)")
    p.add_argument("--resolution-a", type=float, metavar="DEG",
                   help="spacing of the A surfaces q_p = const, on the passive joints (deg, a "
                        "whole multiple of --resolution; default --resolution; section 5.4: 5)")
    p.add_argument("--resolution-p", type=float, metavar="DEG",
                   help="spacing of the P/AP surfaces along an A surface, on the active joints "
                        "(deg, as --resolution-a; section 5.4: 20)")
    p.add_argument("--margin", type=float, default=0.0, metavar="M",
                   help="extra clearance added to the links' half-width (m, default 0)")
    p.add_argument("--max-segments", type=int, default=20, help="longest plan searched (default 20)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw Figures 5.5-5.6 of the plan")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: when stderr is a terminal and the "
                        "search is large)")
    ex = p.add_argument_group("closed-loop execution")
    ex.add_argument("--execute", action="store_true",
                    help="simulate the plan with the plant and the VSC and check the executed "
                         "path")
    ex.add_argument("--plant", metavar="ideal|uarm|FILE.yaml",
                    help="the plant: 'ideal' (default) or 'uarm' (the testbed) or a plant file")
    ex.add_argument("--sensor", choices=("true", "encoder"),
                    help="what the controller reads: the plant's state (default) or the "
                         "4096-count encoders")
    ex.add_argument("--gains", metavar="FILE",
                    help="gains file (config/gains/*.yaml; default: Table 4.4's VSC gains for "
                         "every strategy)")
    ex.add_argument("--tolerance", type=float, metavar="DEG",
                    help="largest deviation from the planned surfaces the check accepts (deg, "
                         "default 1)")
    ex.add_argument("--dt", type=float, metavar="S", help="control cycle and plant step (s, "
                                                            "default 0.001)")
    ex.add_argument("--animate", metavar="FILE.gif|FILE.mp4",
                    help="write the executed run as an animation, e.g. --animate out/plan.gif")
    from uarm_ros.visualization.cli import add_options

    add_options(ex, prefix="animate-")
    return p


_EXEC_ONLY = ("plant", "sensor", "gains", "tolerance", "dt", "animate")


def _inputs(args: argparse.Namespace
            ) -> tuple[Arm, JointRoles, Obstacles, float, float | None, float | None]:
    try:
        arm = Arm.from_yaml(args.arm)
    except ArmConfigError as exc:
        raise UsageError(str(exc)) from None
    try:
        roles = JointRoles.parse(args.active, n=arm.n)
    except JointRolesError as exc:
        raise UsageError(f"--active {args.active!r}: {exc}") from None
    if roles.n_p == 0:
        raise UsageError(f"--active {args.active!r}: every joint is active; an underactuated arm "
                         "needs at least one passive joint")
    obstacles = Obstacles()
    if args.obstacles:
        try:
            obstacles = load_obstacles(args.obstacles)
        except PlanningError as exc:
            raise UsageError(str(exc)) from None
    res = args.resolution if args.resolution is not None else (1.0 if arm.n == 2 else 5.0)
    if not (math.isfinite(res) and 0 < res <= 45):
        raise UsageError(f"--resolution {res}: expected a cell size in (0, 45] deg")
    surfaces = []
    for flag, value in (("--resolution-a", args.resolution_a), ("--resolution-p", args.resolution_p)):
        if value is not None and not (math.isfinite(value) and 0 < value <= 90
                                      and abs(value / res - round(value / res)) <= 1e-9):
            raise UsageError(f"{flag} {value:g}: expected a whole multiple of --resolution "
                             f"({res:g} deg) in (0, 90] deg")
        surfaces.append(None if value is None else float(deg_to_rad(value)))
    if not (math.isfinite(args.margin) and args.margin >= 0):
        raise UsageError(f"--margin {args.margin}: expected a clearance >= 0 m")
    if args.max_segments < 1:
        raise UsageError(f"--max-segments {args.max_segments}: expected at least 1")
    return arm, roles, obstacles, float(deg_to_rad(res)), surfaces[0], surfaces[1]


def _text(plan: Plan) -> str:
    st = plan.stats
    res_a, res_p = (float(rad_to_deg(r)) for r in plan.surface_resolutions)
    head = (f"{len(plan.segments)} motions, {plan.switches} switches, length "
            f"{float(rad_to_deg(plan.length)):.1f} deg (resolution "
            f"{float(rad_to_deg(plan.resolution)):g} deg; A surfaces every {res_a:g} deg, P "
            f"surfaces every {res_p:g} deg"
            + (f", {st.seconds:.2f} s" if st else "") + ")")
    lines = [head, f"  from {[round(float(v), 3) for v in rad_to_deg(plan.start)]} deg"]
    for k, s in enumerate(plan.segments, start=1):
        lines.append(f"  {k}. {s.strategy.value:<2} controlled {[j + 1 for j in s.controlled]} "
                     f"-> {[round(float(v), 3) for v in rad_to_deg(s.to_q)]} deg")
    return "\n".join(lines)


def _execution_inputs(args: argparse.Namespace) -> dict[str, Any]:
    """The keywords of simulate_plan from the execution flags (UsageError when bad)."""
    if not args.execute:
        given = [f"--{k}" for k in _EXEC_ONLY if getattr(args, k) is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: only with --execute")
        return {}
    from uarm_ros.control.errors import GainsError
    from uarm_ros.control.gains import load_gains
    from uarm_ros.plant import PlantConfig, PlantConfigError

    out: dict[str, Any] = {"sensor": args.sensor or "true"}
    plant = args.plant or "ideal"
    try:
        out["plant"] = PlantConfig.from_yaml(plant) if plant.endswith((".yaml", ".yml")) \
            else PlantConfig.preset(plant)
    except PlantConfigError as exc:
        raise UsageError(f"--plant {plant!r}: {exc}") from None
    if args.gains:
        try:
            out["gains"] = load_gains(args.gains)
        except GainsError as exc:
            raise UsageError(str(exc)) from None
    tol = 1.0 if args.tolerance is None else args.tolerance
    if not (math.isfinite(tol) and tol >= 0):
        raise UsageError(f"--tolerance {tol}: expected a deviation >= 0 deg")
    out["tolerance"] = float(deg_to_rad(tol))
    if args.animate:
        from uarm_ros.visualization import AnimationError
        from uarm_ros.visualization.cli import Options

        try:
            out["animation"] = Options(args, args.animate, prefix="animate-")
        except AnimationError as exc:
            raise UsageError(str(exc)) from None
    if args.dt is not None:
        if not (math.isfinite(args.dt) and 0 < args.dt <= 0.01):
            raise UsageError(f"--dt {args.dt}: expected a step in (0, 0.01] s")
        out["dt"] = args.dt
    return out


def _execution_failures(run: Any) -> list[str]:
    rep = run.report
    why = []
    if not run.completed:
        why.append(f"the execution stopped: {run.execution.error}")
    if rep.colliding.size:
        why.append(f"{rep.colliding.size} executed samples touch an obstacle")
    if rep.outside_limits.size:
        why.append(f"{rep.outside_limits.size} executed samples leave the joint limits")
    if run.slips:
        why.append(f"the brake of joint(s) {list(run.slips)} slipped")
    if rep.deviates:
        why.append(f"the executed path deviates {float(rad_to_deg(rep.max_deviation)):.3f} deg "
                   f"from the plan (tolerance {float(rad_to_deg(rep.tolerance)):g} deg)")
    return why


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        arm, roles, obstacles, res, res_a, res_p = _inputs(args)
        exec_kw = _execution_inputs(args)
        try:
            q0 = parse_degrees(args.start, arm.n, what="--from")
            qg = parse_degrees(args.goal, arm.n, what="--to")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        try:
            plan = plan_path(arm, roles, q0, qg, obstacles, resolution=res, resolution_a=res_a,
                             resolution_p=res_p,
                             max_segments=args.max_segments, margin=args.margin,
                             progress=args.progress)
        except NoPathError as exc:
            print(f"plan: no path: {exc.reason}", file=sys.stderr)
            return 1
        except PlanningError as exc:       # gravity, singular gains, ...
            raise UsageError(str(exc)) from None
    except UsageError as exc:
        print(f"plan: error: {exc}", file=sys.stderr)
        return 2
    run = None
    animation = None
    if args.execute:
        from uarm_ros.planning.planner import _Progress
        from uarm_ros.simulation.plan_execution import simulate_plan

        show = args.progress if args.progress is not None else sys.stderr.isatty()
        bar = _Progress(bool(show))
        animation = exec_kw.pop("animation", None)
        try:
            run = simulate_plan(arm, roles, plan, obstacles=obstacles,
                                progress=lambda k, total: bar.update(
                                    k / total, f"executing step {k}/{total}", force=k == total),
                                **exec_kw)
        except ValueError as exc:          # gains that do not fit the motions, ...
            print(f"plan: error: {exc}", file=sys.stderr)
            return 2
        finally:
            bar.close()
    if args.json:
        out = plan.to_json()
        if run is not None:
            out["executed"] = run.to_json_dict()
        print(json.dumps(out))
    else:
        print(_text(plan))
        if run is not None:
            print(run.describe())
    if args.plot:
        from uarm_ros.planning.plot import plot_plan

        try:
            plot_plan(plan, args.plot, executed=None if run is None else run.execution.q)
        except OSError as exc:
            print(f"plan: error: --plot {args.plot}: {exc.strerror}", file=sys.stderr)
            return 2
    if run is not None and animation is not None:
        from uarm_ros.visualization import AnimationError
        from uarm_ros.visualization.sources import plan_frames

        try:
            animation.write(plan_frames(run, **animation.frame_kw()))
        except (AnimationError, OSError) as exc:
            print(f"plan: error: --animate {args.animate}: {exc}", file=sys.stderr)
            return 2
    if run is not None:
        why = _execution_failures(run)
        if why:
            print("plan: the execution failed its check: " + "; ".join(why), file=sys.stderr)
            return 3
    return 0
