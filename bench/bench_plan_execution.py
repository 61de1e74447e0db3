"""Closed-loop execution of section 5.3's plan (chapter 5) on the simulated plant: timings and
how close the executed path stays to the planned surfaces.

Run: MPLBACKEND=Agg .venv/bin/python bench/bench_plan_execution.py
Prints, for the bins plan (uarm2, [0, 0] -> [90, 0] deg, 1 cm of margin) and the 3-link shelf
plan: the wall time of planning, of cutting the plan into steps and of the simulation (best
of two; the VM shares its cores), the simulated time and real-time factor, the max deviation
from the planned surfaces, the final error per joint and the min clearance, on the ideal and
uarm plants with the exact state and the encoders; then the ideal closed loop
(planning.ideal_runner) for comparison, and the deviation against the step size.
"""

from __future__ import annotations

import math
import time

import numpy as np

from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning import (
    check_path,
    execute,
    execution_steps,
    ideal_runner,
    load_obstacles,
    plan_path,
)
from uarm_ros.simulation import simulate_plan


def _line(label: str, run) -> str:
    t = run.timings
    err = ", ".join(f"{v:+.3f}" for v in np.degrees(run.report.final_error))
    return (f"  {label:<16} steps {t.steps:5.2f} s, simulate {t.simulate:5.2f} s for "
            f"{t.simulated:5.1f} s ({t.real_time_factor:4.1f}x)  max dev "
            f"{math.degrees(run.report.max_deviation):6.3f} deg  final [{err}] deg  clearance "
            f"{run.report.min_clearance * 1e3:5.1f} mm  events "
            f"{sum(1 for e in run.events if not e.routine)}")


def bench(name: str, arm: Arm, roles: JointRoles, q0, qg, obstacles, resolution: float) -> None:
    t = time.perf_counter()
    plan = plan_path(arm, roles, np.radians(q0), np.radians(qg), obstacles,
                     resolution=math.radians(resolution), margin=0.01)
    print(f"{name}: {' '.join(plan.strategies)} planned in {time.perf_counter() - t:.2f} s")
    for plant, sensor in (("ideal", "true"), ("ideal", "encoder"), ("uarm", "true"),
                          ("uarm", "encoder")):
        runs = [simulate_plan(arm, roles, plan, plant, sensor, obstacles=obstacles)
                for _ in range(2)]
        print(_line(f"{plant}/{sensor}", min(runs, key=lambda r: r.timings.simulate)))
    steps = execution_steps(plan)
    ex = execute(steps, ideal_runner(arm), plan.start)
    rep = check_path(plan, ex.q)
    print(f"  {'ideal_runner':<16} max dev {math.degrees(rep.max_deviation):6.3f} deg (perfect "
          "tracking, exact dynamics)")
    for step in (20.0, 10.0, 5.0, 2.5):
        st = execution_steps(plan, step=math.radians(step), threshold=1.0,
                             max_speed=math.radians(20.0), min_duration=0.01)
        e = execute(st, ideal_runner(arm), plan.start)
        dev = math.degrees(check_path(plan, e.q).max_deviation)
        print(f"    steps of {step:4.1f} deg: ideal closed loop max dev {dev:6.3f} deg")


def main() -> None:
    bins = load_obstacles("config/obstacles/bins.yaml")
    bench("section 5.3 (uarm2, bins)", Arm.from_yaml("config/arms/uarm2.yaml"),
          JointRoles.parse([1], n=2), [0, 0], [90, 0], bins, 1.0)
    shelf = load_obstacles("config/obstacles/uarm3_shelf.yaml")
    bench("3 links (uarm3, shelf)", Arm.from_yaml("config/arms/uarm3.yaml"),
          JointRoles.parse([1], n=3), [0, 0, 0], [90, 30, -30], shelf, 5.0)


if __name__ == "__main__":
    main()
