"""Per-cycle cost of the control core: JointController.compute (model terms, strategy,
VSC, limiter) on the 3-link UARM, its parts, and the other control objects.

Run: .venv/bin/python bench/bench_control.py   (figures quoted in README.md)
Prints microseconds per call, best of several repeats (the VM's tails are host noise),
and the largest kappa of Table 4.1's inverses over the UARM's +-120 deg workspace (the
figure behind strategies.DEFAULT_MAX_CONDITION).
"""

from __future__ import annotations

import itertools
import timeit

import numpy as np

from uarm_ros.control import (
    CartesianController,
    CartesianMotion,
    CubicSplineTrajectory,
    JointController,
    QuinticTrajectory,
    SetPoint,
    TorqueLimiter,
    VariableStructureController,
    optimal_sequence,
)
from uarm_ros.model import Arm, JointRoles


def best_us(stmt, number: int = 20000, repeat: int = 7) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    q, qd = np.deg2rad([20.0, 40.0, -30.0]), np.array([0.5, -1.0, 0.3])
    rows = []
    for spec, controlled, label in (("3APP", (1,), "P  (3APP, joint 2; Ex. 4.3)"),
                                    ("3APP", (2,), "P  (3APP, joint 3)"),
                                    ("3APP", (0,), "A  (3APP, joint 1)"),
                                    ("3APA", (0, 1), "AP (3APA, joints 1,2; Ex. 4.2)"),
                                    ("3APA", (0, 2), "A  (3APA, joints 1,3)")):
        roles = JointRoles.parse(spec)
        motion = roles.motion(controlled=controlled)
        n_a = roles.n_a
        ref = SetPoint(np.full(n_a, 1.0)).sample(0.0)
        ctl = JointController(arm, motion, VariableStructureController(10, 20, 0.2, n=n_a))
        lim = JointController(arm, motion, VariableStructureController(10, 20, 0.2, n=n_a),
                              TorqueLimiter(100.0))
        plan = ctl._state.plan
        M, b = arm.inertia(q), arm.bias(q, qd)
        law = ctl.law
        qc, qdc = q[list(controlled)], qd[list(controlled)]
        rows.append((label, best_us(lambda c=ctl, r=ref: c.compute(0.0, q, qd, r)),
                     best_us(lambda c=lim, r=ref: c.compute(0.0, q, qd, r)),
                     best_us(lambda p=plan, M=M, b=b: p.open_loop(M, b, q)),
                     best_us(lambda w=law, a=qc, v=qdc, r=ref: w.update(0.0, a, v, r))))
    print("JointController.compute on the 3-link UARM with the VSC, microseconds per call "
          "(best of 7)")
    print(f"{'motion':<32}{'compute':>9}{'+limiter':>10}{'Table 4.1':>11}{'VSC':>7}")
    for label, c, c_lim, ol, law in rows:
        print(f"{label:<32}{c:>9.1f}{c_lim:>10.1f}{ol:>11.1f}{law:>7.1f}")
    print(f"{'model terms: inertia + bias':<32}"
          f"{best_us(lambda: (arm.inertia(q), arm.bias(q, qd))):>9.1f}")

    arm2 = Arm.from_yaml("config/arms/uarm2.yaml")
    cart = CartesianController(arm2, CartesianMotion.make(JointRoles.parse("2AP"), "x"),
                               VariableStructureController(10, 20, 0.2))
    q2, qd2 = np.deg2rad([90.0, 90.0]), np.array([0.3, -0.2])
    cref = SetPoint([0.2]).sample(0.0)
    print(f"{'Cartesian (4.46)-(4.48), uarm2':<32}"
          f"{best_us(lambda: cart.compute(0.0, q2, qd2, cref)):>9.1f}")
    spline = CubicSplineTrajectory([0, 1, 2, 3], [[0, 0], [1, 2], [0.5, 1], [2, 0]])
    quintic = QuinticTrajectory([0, 0], [1, 2], 0.0, 3.0)
    print(f"{'trajectory sample: spline':<32}{best_us(lambda: spline.sample(1.3)):>9.1f}")
    print(f"{'trajectory sample: quintic':<32}{best_us(lambda: quintic.sample(1.3)):>9.1f}")

    seq = min(timeit.repeat(lambda: optimal_sequence(arm, JointRoles.parse("3APP"), np.zeros(3),
                                                     np.deg2rad([90, 90, 90])),
                            number=5, repeat=3)) / 5 * 1e3
    print(f"optimal_sequence, Example 4.3: {seq:.2f} ms")

    # largest kappa over the +-120 deg workspace, 5 deg grid
    grid = np.deg2rad(np.arange(-120, 121, 5))
    worst = {}
    for spec, controlled in (("3APP", (1,)), ("3APP", (2,)), ("3APA", (0, 1)), ("2AP", (1,))):
        a = arm if spec.startswith("3") else arm2
        roles = JointRoles.parse(spec)
        ctl = JointController(a, roles.motion(controlled=controlled),
                              VariableStructureController(10, 20, 0.2, n=roles.n_a))
        plan = ctl._state.plan
        k = 0.0
        for rest in itertools.product(grid, repeat=a.n - 1):
            qq = np.array((0.0,) + rest)
            k = max(k, plan.open_loop(a.inertia(qq), np.zeros(a.n), qq).condition)
        worst[f"{spec} controlled {[i + 1 for i in controlled]}"] = k
    print("largest kappa of Table 4.1's inverses within +-120 deg (5 deg grid):")
    for name, k in worst.items():
        print(f"  {name:<28}{k:>10.1f}")


if __name__ == "__main__":
    main()
