"""``python -m uarm_ros.tour``: Example 4.4, a PTP tour of Cartesian points with every candidate
control sequence against the optimiser's choice (Tables 4.15/4.16).

    python -m uarm_ros.tour TOUR.yaml --arm FILE --active 1 [--gains FILE]
        [--plant ideal|uarm|FILE.yaml] [--sensor true|encoder] [--tol DEG] [--dt S]
        [--max-time S] [--json] [--plot FILE.png] [--progress/--no-progress]

Prints the table of :func:`uarm_ros.simulation.cartesian_tour.tour_table` (``--json``: the
object of :meth:`TourResult.to_json_dict`). Without ``--gains`` every strategy uses Table
4.4's VSC gains (as ``simulate``); Example 4.4's are Table 4.11's.

Exit status: 0 every run reached its set-points; 1 some runs failed or did not reach (they
are reported, and left out of the comparison); 2 bad arguments or files, or a point no
configuration reaches.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from uarm_ros.control.errors import GainsError, SequenceError
from uarm_ros.control.gains import gains_from_dict, load_gains
from uarm_ros.model import Arm, ArmConfigError, JointRoles, JointRolesError
from uarm_ros.plant import PlantConfig, PlantConfigError
from uarm_ros.simulation.cartesian_tour import (
    TourError,
    load_tour,
    ptp_simulator,
    run_tour,
    tour_table,
)
from uarm_ros.simulation.cli import DEFAULT_GAINS, ProgressBar
from uarm_ros.simulation.run import SimulationError, criterion_for, plant_config
from uarm_ros.units import deg_to_rad

EXIT_DONE, EXIT_RUNS_FAILED, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m uarm_ros.tour",
        description="Example 4.4 of Bergerman (1996): drive the arm along a list of Cartesian "
                    "points, each PTP motion with every candidate control sequence, and compare "
                    "the energy (4.45) with the optimal sequence of section 4.6.")
    p.add_argument("tour", help="tour file (config/tours/*.yaml): points [x, y] in metres")
    p.add_argument("--arm", required=True, help="arm file (config/arms/*.yaml)")
    p.add_argument("--active", required=True,
                   help="active joints, e.g. '1', or a configuration such as '3APP'")
    p.add_argument("--gains", metavar="FILE",
                   help="gains file (default: Table 4.4 for every strategy; Example 4.4 uses "
                        "config/gains/table4_11.yaml)")
    p.add_argument("--plant", default="ideal", metavar="ideal|uarm|FILE.yaml",
                   help="the plant: 'ideal' (the text's simulator, default), 'uarm' or a file")
    p.add_argument("--sensor", choices=("true", "encoder"), default="true",
                   help="what the controller reads (default: the plant's state)")
    p.add_argument("--tol", type=float, default=None, metavar="DEG",
                   help="a joint has reached its set-point within this error (deg; default the "
                        "plant's and sensor's, as simulate: 0.02 on the ideal plant)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S",
                   help="control cycle and plant step (s, default 0.001: the energies scale "
                        "with 1/dt)")
    p.add_argument("--max-time", type=float, default=60.0, metavar="S",
                   help="give up a run after this simulated time (s, default 60)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the tour and the energies")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: on a terminal)")
    return p


class _Usage(ValueError):
    """A bad argument or file; the message is the line the user sees."""


def _inputs(args: argparse.Namespace) -> dict[str, Any]:
    try:
        arm = Arm.from_yaml(args.arm)
        roles = JointRoles.parse(args.active, n=arm.n)
        tour = load_tour(args.tour)
        gains = load_gains(args.gains) if args.gains else gains_from_dict(DEFAULT_GAINS, "default")
        plant = args.plant if args.plant in ("ideal", "uarm") else PlantConfig.from_yaml(args.plant)
    except (ArmConfigError, JointRolesError, TourError, GainsError, PlantConfigError) as exc:
        raise _Usage(str(exc)) from None
    for value, flag in ((args.tol, "--tol"), (args.dt, "--dt"), (args.max_time, "--max-time")):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise _Usage(f"{flag} {value}: expected a finite number > 0")
    if tour.start is not None and tour.start.shape != (arm.n,):
        raise _Usage(f"{args.tour}: start_deg has {tour.start.size} angles; the arm has {arm.n}")
    return {"arm": arm, "roles": roles, "tour": tour, "gains": gains, "plant": plant}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        inp = _inputs(args)
    except _Usage as exc:
        print(f"tour: {exc}", file=sys.stderr)
        return EXIT_USAGE
    arm, roles, tour = inp["arm"], inp["roles"], inp["tour"]
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    bar = ProgressBar(sys.stderr, after=0.0) if show else None
    criterion = criterion_for(plant_config(inp["plant"], args.dt), args.sensor)
    if args.tol is not None:
        tol = float(deg_to_rad(args.tol))
        criterion = criterion.replace(lock_tol=tol, tol=max(tol, criterion.band))
    simulate = ptp_simulator(arm, roles, inp["gains"], plant=inp["plant"], sensor=args.sensor,
                             criterion=criterion, dt=args.dt, max_time=args.max_time)
    plant_name = inp["plant"] if isinstance(inp["plant"], str) else inp["plant"].name
    try:
        result = run_tour(arm, roles, tour, simulate, dt=args.dt, plant=plant_name,
                          progress=None if bar is None else
                          lambda k, total, what: bar.show(k / total, f"run {k}/{total}: {what}"))
    except (TourError, SimulationError, SequenceError, GainsError, ValueError) as exc:
        print(f"tour: {exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if bar is not None:
            bar.close()
    print(json.dumps(result.to_json_dict(), indent=2) if args.json else tour_table(result))
    if args.plot:
        from uarm_ros.simulation.tour_plot import plot_tour

        try:
            plot_tour(result, args.plot)
        except OSError as exc:
            print(f"tour: --plot {args.plot}: {exc.strerror}", file=sys.stderr)
            return EXIT_USAGE
        print(f"plot: {args.plot}", file=sys.stderr)
    failed = [(m.index, r.label) for m in result.motions for r in m.runs if not r.ok]
    if failed:
        print(f"tour: {len(failed)} run(s) did not reach every set-point: "
              + ", ".join(f"motion {k + 1} to {k + 2} {label}" for k, label in failed),
              file=sys.stderr)
        return EXIT_RUNS_FAILED
    return EXIT_DONE
