"""``make demo``: the main job. For now (before the ROS graph exists): the coupling and
dexterity report of the default UARM, with its plots written to a folder it names."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uarm_ros.analysis.report import design_report
from uarm_ros.model import Arm


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uarm_ros.demo", description=__doc__)
    parser.add_argument("--arm", default="config/arms/uarm3.yaml")
    parser.add_argument("--out", default="out/demo", help="folder for the plots")
    parser.add_argument("--grid", type=int, default=120)
    args = parser.parse_args(argv)
    arm = Arm.from_yaml(args.arm)
    report = design_report(arm, n_a=1, grid=args.grid, out_dir=Path(args.out),
                           progress=lambda msg: print(f"  .. {msg}", file=sys.stderr, flush=True))
    print(report.render())
    return 0


if __name__ == "__main__":
    sys.exit(main())
