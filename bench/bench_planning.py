"""Timings and reproduced numbers of the planning core (chapter 5).

Run: MPLBACKEND=Agg .venv/bin/python bench/bench_planning.py [--plot-dir DIR]
Prints the best of a few repeats (the VM shares its cores): the C-space bitmap of
Figure 5.4, section 5.3's plan (2 links, 1 deg), a 3-link plan, the map of Figure 5.1,
and Example 5.1's numbers. With --plot-dir it also draws Figure 5.1 and Figures 5.5-5.6.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning import (
    cspace_obstacles,
    fastest_speed,
    load_obstacles,
    max_sensitivity,
    plan_path,
    sensitivity_map,
)


def best(fn, repeat: int = 3) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plot-dir", type=Path)
    args = ap.parse_args()
    d = math.radians
    arm2, arm3 = Arm.from_yaml("config/arms/uarm2.yaml"), Arm.from_yaml("config/arms/uarm3.yaml")
    r2, r3 = JointRoles.parse([1], n=2), JointRoles.parse([1], n=3)
    bins = load_obstacles("config/obstacles/bins.yaml")
    shelf = load_obstacles("config/obstacles/uarm3_shelf.yaml")

    t, cmap = best(lambda: cspace_obstacles(arm2, bins, d(1)))
    print(f"bitmap 2 links, 1 deg, {cmap.shape}: {t * 1e3:.0f} ms")
    full = np.radians([[-180, 180], [-180, 180]])
    t, cmap = best(lambda: cspace_obstacles(arm2, bins, d(1), span=full))
    print(f"bitmap 2 links, 1 deg, {cmap.shape}: {t * 1e3:.0f} ms")
    t, plan = best(lambda: plan_path(arm2, r2, np.radians([0, 0]), np.radians([90, 0]), bins))
    print(f"plan 2 links, 1 deg, bins [0,0] -> [90,0]: {t * 1e3:.0f} ms, "
          f"{'-'.join(plan.strategies)}, {plan.switches} switches, "
          f"via {np.round(np.degrees(plan.via_points[1:-1]), 2).tolist()} deg")
    for res in (6, 5, 4):
        t, p3 = best(lambda res=res: plan_path(arm3, r3, np.radians([0, 0, 0]),
                                               np.radians([90, 30, -30]), shelf,
                                               resolution=d(res), progress=False), repeat=1)
        print(f"plan 3 links, {res} deg, shelf [0,0,0] -> [90,30,-30]: {t:.2f} s, "
              f"{'-'.join(p3.strategies)}, {p3.stats.states_reached} states")
    P = r2.motion((1,))
    grid = np.radians(np.linspace(2, 90, 23))
    t, smap = best(lambda: sensitivity_map(arm2, P, [0, 0], grid, grid), repeat=1)
    print(f"Figure 5.1 map, 23 x 23 ideal P motions: {t:.2f} s")
    for disp, speed in ((20, 20), (10, 10), (10, 30)):
        s = max_sensitivity(arm2, P, [0, 0], d(disp), d(speed))
        print(f"Example 5.1: {disp} deg at {speed} deg/s (average) -> max |S| = {s:.3g} N m")
    for disp in (5, 10, 20, 40):
        v = fastest_speed(arm2, P, [0, 0], d(disp), 1e-3)
        print(f"fastest average speed keeping |S| <= 1e-3 for {disp} deg: {math.degrees(v):.1f} deg/s")
    if args.plot_dir:
        from uarm_ros.planning.plot import plot_plan, plot_sensitivity_map

        args.plot_dir.mkdir(parents=True, exist_ok=True)
        plot_sensitivity_map(smap, args.plot_dir / "figure_5_1.png")
        plot_plan(plan, args.plot_dir / "figure_5_6.png")
        print(f"figures in {args.plot_dir}")


if __name__ == "__main__":
    main()
