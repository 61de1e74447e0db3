"""Cost of the simulated plant: Plant.step per call, bare mj_step, real-time factor.

    .venv/bin/python bench/bench_plant.py [--repeat 5]

For each preset (ideal, uarm) on the 3-link UARM (config/arms/uarm3.yaml, "3APP"), with
joint 3's brake engaged and joint 1 driven by a 1 Hz torque, it prints:
- ``Plant.step``: one call = one control cycle (command checks, saturation, power cut,
  brakes, RK4 step, slip and limit checks, the PlantState record), in us;
- ``Plant.steps``: the same per step when a command is held for 10 steps;
- bare ``mujoco.mj_step`` on the same model, drive and brakes, called from a Python loop
  that only sets ``ctrl``, in us (what the wrapper adds is the difference);
- the real-time factor of 9 s simulated at 1 ms (Example 4.3's length) with one
  ``Plant.step`` per millisecond: simulated time / wall time.
The best of ``--repeat`` runs is reported (other processes share the CPU).
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import mujoco
import numpy as np

from uarm_ros.model import Arm
from uarm_ros.plant import Plant, PlantConfig

ARM = "config/arms/uarm3.yaml"
SIM_TIME = 9.0


def run_steps(plant: Plant, n: int) -> float:
    """Wall time of n Plant.step calls (1 Hz drive, brake 3 engaged)."""
    plant.reset([0.2, 0.4, -0.3], brakes=[False, True])
    brakes = [False, True]
    w = 2 * math.pi * plant.dt
    t0 = time.perf_counter()
    for k in range(n):
        plant.step([0.5 * math.sin(w * k)], brakes)
    return time.perf_counter() - t0


def run_held(plant: Plant, n: int, hold: int = 10) -> float:
    plant.reset([0.2, 0.4, -0.3], brakes=[False, True])
    brakes = [False, True]
    w = 2 * math.pi * plant.dt
    t0 = time.perf_counter()
    for k in range(0, n, hold):
        plant.steps(hold, [0.5 * math.sin(w * k)], brakes)
    return time.perf_counter() - t0


def run_bare(plant: Plant, n: int) -> float:
    """The same drive straight into MuJoCo (the plant's model, brake 3's friction set)."""
    plant.reset([0.2, 0.4, -0.3], brakes=[False, True])
    m, d = plant.mj_model, plant.mj_data
    ctrl, step = d.ctrl, mujoco.mj_step
    w = 2 * math.pi * plant.dt
    gain = 0.5 / plant.config.gear_ratio
    t0 = time.perf_counter()
    for k in range(n):
        ctrl[0] = gain * math.sin(w * k)
        step(m, d)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    arm = Arm.from_yaml(ARM)
    print(f"plant benchmark: {arm.name}, 3APP, RK4 at 1 ms; mujoco {mujoco.__version__},"
          f" python {platform.python_version()}, best of {args.repeat}")
    print(f"{'preset':<7} {'Plant.step us':>14} {'Plant.steps us':>15} {'mj_step us':>11}"
          f" {'RTF 9 s':>8} {'9 s wall s':>10}")
    for cfg in (PlantConfig.ideal(), PlantConfig.uarm()):
        plant = Plant(arm, "3APP", cfg)
        n = round(SIM_TIME / plant.dt)
        step = min(run_steps(plant, n) for _ in range(args.repeat))
        held = min(run_held(plant, n) for _ in range(args.repeat))
        bare = min(run_bare(plant, n) for _ in range(args.repeat))
        print(f"{cfg.name:<7} {step / n * 1e6:>14.1f} {held / n * 1e6:>15.1f}"
              f" {bare / n * 1e6:>11.1f} {SIM_TIME / step:>8.0f} {step:>10.3f}")
    # the same model without any constraint row (ideal preset, every brake released)
    plant = Plant(arm, "3APP", PlantConfig.ideal())
    plant.reset(np.zeros(3), [1.0, -1.0, 0.5])
    m, d = plant.mj_model, plant.mj_data
    n = round(SIM_TIME / plant.dt)
    best = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, n)
        best = min(best, time.perf_counter() - t0)
    print(f"(mj_step, no constraint row: ideal preset, brakes released, C loop: "
          f"{best / n * 1e6:.1f} us)")


if __name__ == "__main__":
    main()
