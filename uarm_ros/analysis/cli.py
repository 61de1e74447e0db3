"""``python -m uarm_ros.analysis``: coupling and dexterity of an arm file, as a table or JSON.

Joint numbers are 1-based and angles in degrees here (the user edge); errors exit with
status 2 and a one-line reason on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from uarm_ros.command_line import CommandLineParser
from uarm_ros.model import Arm, ArmConfigError, JointRolesError
from uarm_ros.units import parse_degrees, parse_joint_list, rad_to_deg


class UsageError(ValueError):
    """A bad command-line argument; the message is the one line the user sees."""


def _parse_points(text: str) -> np.ndarray:
    try:
        pts = [[float(v) for v in p.split(",")] for p in text.split(";") if p.strip()]
    except ValueError:
        raise UsageError(f"--points {text!r}: expected 'x,y;x,y;...' in metres") from None
    if not pts or any(len(p) != 2 for p in pts):
        raise UsageError(f"--points {text!r}: expected 'x,y;x,y;...' in metres")
    return np.array(pts)


def _load_arm(path: str) -> Arm:
    try:
        return Arm.from_yaml(path)
    except ArmConfigError as exc:
        raise UsageError(str(exc)) from None


def _joints(text: str, n: int, flag: str) -> tuple[int, ...]:
    try:
        return parse_joint_list(text, n, what=flag)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _one_based(idx: Sequence[int]) -> list[int]:
    return [int(i) + 1 for i in idx]


# ---------------------------------------------------------------- coupling
def run_coupling(args: argparse.Namespace) -> dict[str, Any]:
    from uarm_ros.analysis import coupling

    arm = _load_arm(args.arm)
    active = _joints(args.active, arm.n, "--active")
    locked = _joints(args.locked, arm.n, "--locked") if args.locked else ()
    both = sorted(set(active) & set(locked))
    if both:
        raise UsageError(
            f"joint(s) {_one_based(both)} both active (--active) and locked (--locked): "
            "only passive joints have brakes"
        )
    if len(active) == arm.n:
        raise UsageError(f"--active {args.active}: every joint is active; an underactuated arm "
                         "needs at least one passive joint")
    unlocked = tuple(i for i in range(arm.n) if i not in active and i not in locked)
    if not unlocked:
        raise UsageError("every passive joint is locked: there is no unlocked passive joint to couple")
    if len(unlocked) > len(active):
        raise UsageError(
            f"{len(unlocked)} unlocked passive joints {_one_based(unlocked)} but {len(active)} active: "
            "the index needs n_u <= n_a (section 3.1); lock some with --locked"
        )
    kind = args.kind
    if args.at is not None:
        try:
            q = parse_degrees(args.at, arm.n, what="--at")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        value = coupling.index_at(arm, q, active, unlocked, kind=kind)
        return {"value": float(value), "kind": kind, "active": _one_based(active),
                "unlocked": _one_based(unlocked), "at_deg": rad_to_deg(q).tolist()}
    stats = coupling.coupling_stats(arm, active, unlocked, kind=kind, grid=args.grid, rule=args.rule)
    if args.plot:
        from uarm_ros.analysis import figures_coupling

        figures_coupling.plot_stats(stats, args.plot)
    return {"max": float(stats.max), "min": float(stats.min), "avg": float(stats.avg),
            "std": float(stats.std), "global": float(stats.global_index), "grid": int(stats.grid),
            "rule": args.rule, "kind": kind, "active": _one_based(active), "unlocked": _one_based(unlocked)}


# --------------------------------------------------------------- dexterity
def run_dexterity(args: argparse.Namespace) -> dict[str, Any]:
    from uarm_ros.analysis import dexterity

    arm = _load_arm(args.arm)
    passive = _joints(args.passive, arm.n, "--passive")
    if len(passive) == arm.n:
        raise UsageError(f"--passive {args.passive}: every joint is passive; at least one must be active")
    points = None
    if args.measure == "reachability":
        if not args.points:
            raise UsageError("--measure reachability needs --points 'x,y;x,y;...'")
        points = _parse_points(args.points)
    elif args.points:
        raise UsageError(f"--points is for --measure reachability, not {args.measure}")
    try:
        result = dexterity.optimal_lock(arm, passive, args.measure, points=points)
    except (dexterity.DexterityError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    out: dict[str, Any] = {
        "optimal_lock_deg": rad_to_deg(result.optimal_lock).tolist(),
        "loss_at_optimum": float(result.loss_at_optimum),
        "measure": args.measure, "passive": _one_based(passive),
    }
    if args.measure == "reachability" and result.reachable is not None:
        # ranges of one passive joint's locking angle; with several passive joints the
        # reachable set is a region of the n_p-dimensional lock space, not a list of ranges
        out["reachable_deg"] = [rad_to_deg(r).tolist() for r in result.reachable]
    if args.plot:
        from uarm_ros.analysis import figures_dexterity

        figures_dexterity.plot_result(arm, result, args.plot)
    return out


# ----------------------------------------------------------------- figures
def run_figures(args: argparse.Namespace) -> dict[str, Any]:
    """The dissertation's figures of chapters 2 and 3, on the arms the text uses."""
    from pathlib import Path

    from uarm_ros.analysis import figures_coupling, figures_dexterity

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    arm = _load_arm(args.arm)   # Table 3.1 / Example 2.1: 0.3 m links
    drawn: dict[str, tuple[Callable[..., Any], tuple[Any, ...]]] = {
        "2.2": (figures_dexterity.figure_2_2, (arm,)),
        "2.4": (figures_dexterity.figure_2_4, (arm,)),
        "2.5": (figures_dexterity.figure_2_5, (arm,)),
        "2.8": (figures_dexterity.figure_2_8, (arm,)),
        "3.3": (figures_coupling.figure_3_3, (arm,)),
        "3.4": (figures_coupling.figure_3_4, ()),
    }
    paths = {}
    for number, (draw, extra) in drawn.items():
        path = out / f"figure_{number.replace('.', '_')}.png"
        draw(*extra, path)
        paths[number] = str(path)
        print(f"  figure {number} -> {path}", file=sys.stderr, flush=True)
    return {"figures": paths}


# -------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = CommandLineParser(prog="python -m uarm_ros.analysis", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    c = sub.add_parser("coupling", help="acceleration/torque coupling index (3.27), (3.37)")
    c.add_argument("--arm", required=True, help="arm YAML file (config/arms/*.yaml)")
    c.add_argument("--active", required=True, help="active joints, 1-based, e.g. 1,2")
    c.add_argument("--locked", default="", help="locked passive joints, 1-based; the other passive "
                   "joints are unlocked")
    c.add_argument("--kind", choices=("acceleration", "torque"), default="acceleration")
    c.add_argument("--grid", type=int, default=360,
                   help="grid points per joint (default 360: 1 deg steps over [-180, 180) for a "
                   "free joint; see --rule)")
    c.add_argument("--rule", choices=("trapezoid", "dissertation"), default="trapezoid",
                   help="trapezoid (default): a converged integral over the joint space; "
                   "dissertation: the grid average that reproduces Tables 3.2 (--grid 37) and "
                   "3.3 (--grid 361)")
    c.add_argument("--at", help="one configuration in degrees, e.g. 0,90,45: prints {'value'}")
    c.add_argument("--json", action="store_true", help="print JSON instead of a table")
    c.add_argument("--plot", metavar="FILE.png", help="draw the index over the joint space")
    c.set_defaults(run=run_coupling)

    d = sub.add_parser("dexterity", help="optimal locking angles of the passive joints (ch. 2)")
    d.add_argument("--arm", required=True, help="arm YAML file")
    d.add_argument("--passive", required=True, help="passive (locked) joints, 1-based, e.g. 2")
    d.add_argument("--measure", choices=("workspace", "reachability", "manipulability"),
                   required=True)
    d.add_argument("--points", help="Cartesian points for reachability, 'x,y;x,y' in metres")
    d.add_argument("--json", action="store_true", help="print JSON instead of a table")
    d.add_argument("--plot", metavar="FILE.png", help="draw the loss against the locking angle")
    d.set_defaults(run=run_dexterity)

    f = sub.add_parser("figures", help="draw Figures 2.2, 2.4, 2.5, 2.8, 3.3 and 3.4 into a folder")
    f.add_argument("--arm", default="config/arms/table3_1.yaml",
                   help="the 3-link arm of Example 2.1 / Table 3.1 (default)")
    f.add_argument("--out", default="out/figures", help="folder for the PNG files")
    f.add_argument("--json", action="store_true")
    f.set_defaults(run=run_figures)
    return parser


def _table(result: dict[str, Any]) -> str:
    width = max(len(k) for k in result)
    lines = []
    for key, value in result.items():
        if isinstance(value, dict):
            lines += [f"{key} {k}: {v}" for k, v in value.items()]
            continue
        if isinstance(value, float):
            value = f"{value:.6g}"
        lines.append(f"{key:<{width}}  {value}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "grid", 2) < 2:
        print(f"error: --grid {args.grid}: need at least 2 points per joint", file=sys.stderr)
        return 2
    try:
        result = args.run(args)
    except (UsageError, JointRolesError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result) if args.json else _table(result))
    if getattr(args, "plot", None):
        print(f"plot written to {args.plot}", file=sys.stderr)
    return 0
