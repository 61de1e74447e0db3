"""Cost of the model's rigid-body terms through our API next to the bare Pinocchio calls.

Run: .venv/bin/python bench/bench_model.py   (figures quoted in README.md)
Prints microseconds per call (best of several repeats: the VM's tails are host noise)
and the wrapper's overhead, absolute and as a ratio.
"""

from __future__ import annotations

import timeit

import numpy as np
import pinocchio as pin

from uarm_ros.model import Arm


def best_us(stmt, number: int = 20000, repeat: int = 7) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    model, data = arm.pin_model, arm.pin_model.createData()
    q, qd = np.array([0.3, -0.5, 0.8]), np.array([1.0, -2.0, 0.5])
    rows = [
        ("inertia(q)", best_us(lambda: arm.inertia(q)), best_us(lambda: pin.crba(model, data, q))),
        ("bias(q, qd)", best_us(lambda: arm.bias(q, qd)),
         best_us(lambda: pin.nonLinearEffects(model, data, q, qd))),
        ("coriolis(q, qd)", best_us(lambda: arm.coriolis(q, qd)),
         best_us(lambda: pin.computeCoriolisMatrix(model, data, q, qd))),
        ("gravity_torque(q)", best_us(lambda: arm.gravity_torque(q)),
         best_us(lambda: pin.computeGeneralizedGravity(model, data, q))),
    ]
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (10000, 3))
    many = min(timeit.repeat(lambda: arm.inertia_many(Q), number=5, repeat=5)) / 5 / len(Q) * 1e6
    print("3-link UARM, microseconds per call (best of 7)")
    print(f"{'call':<20}{'uarm_ros':>10}{'bare pin':>10}{'overhead':>10}{'ratio':>8}")
    for name, ours, bare in rows:
        print(f"{name:<20}{ours:>10.2f}{bare:>10.2f}{ours - bare:>10.2f}{ours / bare:>8.2f}")
    print(f"{'inertia_many (per q)':<20}{many:>10.2f}")


if __name__ == "__main__":
    main()
