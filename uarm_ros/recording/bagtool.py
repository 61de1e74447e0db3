"""``bag``: look into recorded runs (there is no ``ros2`` CLI here).

``python -m uarm_ros.bag info DIR [--json]``
``python -m uarm_ros.bag export DIR [--csv] [--out DIR]``        (one CSV per topic)
``python -m uarm_ros.bag export DIR --wide [--rate HZ] [--out FILE]`` (one resampled CSV)
``python -m uarm_ros.bag plot DIR --out FILE.png [--arm FILE]``
``python -m uarm_ros.bag animate DIR --out FILE.gif|FILE.mp4 [--speed X] [--fps N] [--arm FILE]``
``python -m uarm_ros.bag play DIR [--rate X] [--topics T ...] [--clock [HZ]]``
``python -m uarm_ros.bag reindex DIR``   (rebuild what a killed recorder left)
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from uarm_ros.command_line import CommandLineParser
from uarm_ros.recording.bagfile import BagError


def _parser() -> argparse.ArgumentParser:
    p = CommandLineParser(prog="python -m uarm_ros.bag",
                          description="Inspect, export, plot, animate and play rosbag2 bags.",
                          epilog="Examples: python -m uarm_ros.bag info bags/run1; "
                                 "python -m uarm_ros.bag animate bags/run1 --out run1.gif")
    sub = p.add_subparsers(dest="action", required=True)
    info = sub.add_parser("info", help="what ros2 bag info prints")
    info.add_argument("dir")
    info.add_argument("--json", action="store_true", help="print the fields as JSON")
    export = sub.add_parser("export", help="CSV: one file per topic, or one wide file "
                                           "resampled on a common time base")
    export.add_argument("dir")
    fmt = export.add_mutually_exclusive_group()
    fmt.add_argument("--csv", dest="wide", action="store_false",
                     help="one CSV file per topic, every message a row (the default)")
    fmt.add_argument("--wide", dest="wide", action="store_true",
                     help="one CSV, a row every 1/RATE s from the first message, a column per "
                          "numeric field of every topic holding its latest sample")
    export.add_argument("--rate", type=float, default=None, metavar="HZ",
                        help="--wide: the rows' rate (default 100 Hz)")
    export.add_argument("--out", default=None,
                        help="output directory (default: DIR_csv), or with --wide the file "
                             "(default: DIR.csv)")
    plot = sub.add_parser("plot", help="Appendix B's four axes: motion, angles, coupling, torques")
    plot.add_argument("dir")
    plot.add_argument("--out", required=True, help="the PNG file to write")
    plot.add_argument("--arm", default=None,
                      help="arm YAML for the stick figures (default: the bag's robot_description)")
    plot.add_argument("--snapshots", type=int, default=12, help="stick figures drawn (default 12)")
    from uarm_ros.visualization.cli import add_options

    anim = sub.add_parser(
        "animate", help="the arm moving as recorded (Appendix B's movie): GIF or MP4",
        description="Draw the arm moving as recorded, with its obstacles, the phase (strategy, "
                    "controlled and locked joints), the set-point as a ghost and the time. "
                    "Example: python -m uarm_ros.bag animate bags/run1 --out run1.gif "
                    "--speed 2")
    anim.add_argument("dir")
    anim.add_argument("--out", required=True,
                      help="FILE.gif (Pillow) or FILE.mp4 (needs ffmpeg on PATH or the "
                           "imageio-ffmpeg package)")
    anim.add_argument("--arm", default=None,
                      help="arm YAML (default: the bag's robot_description)")
    anim.add_argument("--roles", default=None,
                      help="joint roles such as 3APP (default: inferred from the run's modes "
                           "and brakes)")
    anim.add_argument("--obstacles", default=None, metavar="FILE",
                      help="obstacle file to draw (config/obstacles/*.yaml)")
    add_options(anim)
    from uarm_ros.recording.play import add_play_parser

    add_play_parser(sub)
    reindex = sub.add_parser("reindex", help="rebuild metadata.yaml and salvage the split a "
                                             "killed recorder was writing")
    reindex.add_argument("dir")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.action == "info":
            from uarm_ros.recording.info import bag_info, format_info

            info = bag_info(args.dir)
            print(json.dumps(info.to_dict(), indent=2) if args.json else format_info(info))
        elif args.action == "export":
            from uarm_ros.recording.export import DEFAULT_RATE_HZ, export_csv, export_wide

            if args.rate is not None and not args.wide:
                print("bag: --rate is an option of --wide (one resampled CSV)", file=sys.stderr)
                return 2
            if args.wide:
                print(export_wide(args.dir, args.out,
                                  DEFAULT_RATE_HZ if args.rate is None else args.rate))
            else:
                for path in export_csv(args.dir, args.out):
                    print(path)
        elif args.action == "animate":
            return _animate(args)
        elif args.action == "play":
            from uarm_ros.recording.play import play_main

            return play_main(args)
        elif args.action == "reindex":
            from uarm_ros.recording.reindex import reindex

            rebuilt = reindex(args.dir)
            for note in rebuilt.notes:
                print(f"note: {note}", file=sys.stderr)
            print(f"{rebuilt.path}: {len(rebuilt.files)} file(s), {rebuilt.messages} message(s)")
        else:
            from uarm_ros.model import Arm, ArmConfigError
            from uarm_ros.recording.plot import plot_bag

            if args.snapshots < 2:
                print(f"bag: --snapshots {args.snapshots}: must be >= 2", file=sys.stderr)
                return 2
            try:
                arm = Arm.from_yaml(args.arm) if args.arm else None
            except ArmConfigError as exc:
                print(f"bag: --arm: {exc}", file=sys.stderr)
                return 2
            result = plot_bag(args.dir, args.out, arm, args.snapshots)
            print(result.path)
            for note in result.notes:
                print(f"note: {note}", file=sys.stderr)
    except BagError as exc:
        print(f"bag: {exc}", file=sys.stderr)
        return 2
    return 0


def _animate(args: argparse.Namespace) -> int:
    from uarm_ros.model import Arm, ArmConfigError, JointRoles, JointRolesError
    from uarm_ros.planning import ObstacleConfigError, load_obstacles
    from uarm_ros.recording.animate import bag_frames
    from uarm_ros.visualization import AnimationError
    from uarm_ros.visualization.cli import Options

    try:
        opts = Options(args, args.out)
        arm = Arm.from_yaml(args.arm) if args.arm else None
        roles = JointRoles.parse(args.roles) if args.roles else None
        obstacles = tuple(ob.polygon for ob in load_obstacles(args.obstacles).items) \
            if args.obstacles else ()
        frames = bag_frames(args.dir, arm=arm, roles=roles, obstacles=obstacles,
                            **opts.frame_kw())
        opts.write(frames)
    except (AnimationError, ArmConfigError, JointRolesError, ObstacleConfigError) as exc:
        print(f"bag: {exc}", file=sys.stderr)
        return 2
    print(args.out)
    return 0
