"""``python -m uarm_ros.robustness``: the robustness study of section 4.5, a seeded Monte Carlo
over du (B.1) for a set of control laws on one example (:mod:`.robustness`).

    python -m uarm_ros.robustness [--example 4.1 | --arm FILE --active 1 --from DEG,... --to DEG,...
        [--gains FILE] [--sequence auto|2,1]] [--gravity G] [--laws vsc,pid[=FILE]] [--vary m=0.5:2,I=0.5:2]
        [--samples N] [--seed S] [--jobs J] [--max-time S] [--settle S] [--plant ideal|uarm]
        [--json] [--plot FILE.png] [--progress]

Prints per law the fraction of runs that converged, the worst and median times the last joint
reached its set-point and the worst and median final errors (a table, or ``--json``: the
summaries and every run). Exit status 0 when it ran (whatever converged), 2 for bad
arguments (an unknown law or parameter, a bad range, a bad file), with one line on stderr,
130 when interrupted (Ctrl-C: the queued runs are dropped, one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from uarm_ros.command_line import CommandLineParser
from uarm_ros.control.errors import GainsError, SequenceError
from uarm_ros.control.gains import gains_from_dict, load_gains
from uarm_ros.control.optimal_sequence import parse_sequence
from uarm_ros.model import Arm, ArmConfigError, JointRoles, JointRolesError
from uarm_ros.simulation.cli import DEFAULT_GAINS, ProgressBar
from uarm_ros.simulation.robustness import (
    LAW_NAMES,
    PARAMETERS,
    Example,
    RobustnessError,
    Variation,
    default_jobs,
    example,
    parse_laws,
    plot_study,
    run_study,
)
from uarm_ros.units import parse_degrees

EXIT_OK, EXIT_USAGE, EXIT_INTERRUPTED = 0, 2, 130


def build_parser() -> argparse.ArgumentParser:
    p = CommandLineParser(
        prog="python -m uarm_ros.robustness",
        description="Section 4.5's robustness study: a seeded Monte Carlo over the parameter "
                    "uncertainty du of (B.1) (the controller's model is the arm with m, l, lc, "
                    "I scaled; the plant runs the nominal arm) for several control laws on one "
                    "point-to-point example. Angles in degrees, joints numbered from 1.")
    p.add_argument("--example", help="a named example: 4.1 (uarm2, P-A, [0,0] -> [90,90] deg, "
                                     "Table 4.4 gains; the default without --arm)")
    p.add_argument("--arm", help="arm file (config/arms/*.yaml), instead of --example")
    p.add_argument("--active", help="with --arm: active joints, e.g. '1' or a configuration "
                                    "such as '3APP'")
    p.add_argument("--from", dest="start", metavar="DEG,...", help="with --arm: q(t0) (deg)")
    p.add_argument("--to", dest="goal", metavar="DEG,...", help="with --arm: q^d (deg)")
    p.add_argument("--gains", metavar="FILE", help="with --arm: the VSC gains file (default: "
                                                   "Table 4.4 for every strategy)")
    p.add_argument("--gravity", type=float, metavar="G",
                   help="gravitational acceleration along -y (m/s^2), overriding the arm's "
                        "(also with --example: 9.8 puts Example 4.1 on a vertical plane)")
    p.add_argument("--sequence", default="auto", help="with --arm: 'auto' or the joints in "
                                                      "control order, e.g. '2,3,1'")
    p.add_argument("--laws", default="vsc,pid", metavar="NAME[=FILE],...",
                   help=f"control laws ({', '.join(LAW_NAMES)}), each with the example's gains "
                        "(vsc) or the default PID (kp 100, kd 20, ki 0), or NAME=FILE for a "
                        "gains file of that law (default vsc,pid)")
    p.add_argument("--vary", default="all=0.5:2", metavar="NAME=LOW:HIGH,...",
                   help=f"factors of du to draw uniformly ({', '.join(PARAMETERS)}; all=... for "
                        "the four); default all=0.5:2")
    p.add_argument("--samples", type=int, default=24, metavar="N", help="runs per law (default 24)")
    p.add_argument("--seed", type=int, default=1996, metavar="S", help="seed (default 1996)")
    p.add_argument("--jobs", type=int, metavar="J",
                   help=f"worker processes (default: the machine's cores, here {default_jobs()})")
    p.add_argument("--max-time", type=float, metavar="S",
                   help="a run fails when not judged by then (s; default 10 for --example, 60 "
                        "otherwise)")
    p.add_argument("--settle", type=float, metavar="S",
                   help="a run is judged this long after every joint reached (s, default 0.3, "
                        "Appendix B)")
    p.add_argument("--plant", choices=("ideal", "uarm"), default="ideal",
                   help="the plant preset (default ideal: the text's simulator)")
    p.add_argument("--json", action="store_true", help="print the summaries and every run as JSON")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the reach-time and final-error distributions per law")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: on a terminal)")
    return p


def _example(args: argparse.Namespace) -> Example:
    """The example: ``--arm`` with ``--active --from --to`` (and ``--gains``), or a named
    ``--example`` whose start, set-point, gains and sequence ``--from``, ``--to``,
    ``--gains``, ``--sequence`` may replace."""
    if args.arm is None:
        if args.active is not None:
            raise RobustnessError("--active: only with --arm (an example has its own roles)")
        ex = example(args.example or "4.1")
        arm, roles = ex.arm, ex.roles
        label = ex.name
    else:
        if args.example is not None:
            raise RobustnessError("--example and --arm: give one of them")
        missing = [f for f, v in (("--active", args.active), ("--from", args.start),
                                  ("--to", args.goal)) if v is None]
        if missing:
            raise RobustnessError(f"--arm needs {', '.join(missing)}")
        label = f"{args.arm} {args.active}"
    try:
        if args.arm is not None:
            arm = Arm.from_yaml(args.arm)
            roles = JointRoles.parse(args.active, n=arm.n)
        q0 = parse_degrees(args.start, arm.n, "--from") if args.start is not None else None
        q_goal = parse_degrees(args.goal, arm.n, "--to") if args.goal is not None else None
        gains = load_gains(args.gains) if args.gains else None
        if args.sequence != "auto":
            parse_sequence(roles, args.sequence)
    except (ArmConfigError, JointRolesError, GainsError, SequenceError) as exc:
        raise RobustnessError(str(exc)) from None
    except (OSError, ValueError) as exc:
        raise RobustnessError(f"{exc}") from None
    if roles.n_p == 0:
        raise RobustnessError(f"--active {args.active!r}: every joint is active; an "
                              "underactuated arm needs at least one passive joint")
    if args.arm is not None:
        assert q0 is not None and q_goal is not None
        ex = Example(f"{label} {args.start} -> {args.goal} deg", arm, roles,
                     tuple(q0.tolist()), tuple(q_goal.tolist()),
                     gains if gains is not None else gains_from_dict(DEFAULT_GAINS, "default"),
                     args.sequence, max_time=60.0)
    else:
        from dataclasses import replace

        given = [f"{w} {v}" for w, v in (("from", args.start), ("to", args.goal),
                                         ("gains", args.gains)) if v is not None]
        if args.sequence != "auto":
            given.append(f"sequence {args.sequence}")
        ex = replace(ex, name=label + (f" ({', '.join(given)})" if given else ""),
                     q0=tuple(q0.tolist()) if q0 is not None else ex.q0,
                     q_goal=tuple(q_goal.tolist()) if q_goal is not None else ex.q_goal,
                     gains=gains if gains is not None else ex.gains, sequence=args.sequence)
    changes: dict[str, Any] = {}
    if args.gravity is not None:
        if not math.isfinite(args.gravity):
            raise RobustnessError(f"--gravity {args.gravity}: expected a finite number (m/s^2)")
        changes["arm"] = ex.arm.replace(gravity=float(args.gravity))
        changes["name"] = f"{ex.name}, gravity {args.gravity:g} m/s^2"
    if args.max_time is not None:
        if not (math.isfinite(args.max_time) and args.max_time > 0):
            raise RobustnessError(f"--max-time {args.max_time}: expected a finite number > 0")
        changes["max_time"] = float(args.max_time)
    if args.settle is not None:
        if not (math.isfinite(args.settle) and args.settle >= 0):
            raise RobustnessError(f"--settle {args.settle}: expected a finite number >= 0")
        changes["settle"] = float(args.settle)
    if args.plant != ex.plant:
        changes["plant"] = args.plant
    if changes:
        from dataclasses import replace

        ex = replace(ex, **changes)
    return ex


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        ex = _example(args)
        laws = parse_laws(args.laws, ex)
        variation = Variation.parse(args.vary)
        if args.samples < 1:
            raise RobustnessError(f"--samples {args.samples}: expected an integer >= 1")
        if args.jobs is not None and args.jobs < 1:
            raise RobustnessError(f"--jobs {args.jobs}: expected an integer >= 1")
    except RobustnessError as exc:
        print(f"robustness: {exc}", file=sys.stderr)
        return EXIT_USAGE
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    bar = ProgressBar(sys.stderr, after=0.0) if show else None

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.show(done / total, f"{done}/{total} runs")

    done = [0]

    def counted(k: int, total: int) -> None:
        done[0] = k
        progress(k, total)

    try:
        study = run_study(ex, laws, variation, args.samples, args.seed, jobs=args.jobs,
                          progress=counted)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        print(f"robustness: interrupted after {done[0]} of {args.samples * len(laws)} runs; "
              "nothing printed", file=sys.stderr)
        return EXIT_INTERRUPTED
    if bar is not None:
        bar.close()
    if args.json:
        print(json.dumps(study.to_json_dict(), indent=2))
    else:
        print(study.table())
    if args.plot:
        plot_study(study, args.plot)
        print(f"plot: {args.plot}", file=sys.stderr)
    return EXIT_OK
