"""Cost of the coupling statistics (Table 3.2) and of the controllability check.

Run: .venv/bin/python bench/bench_analysis.py   (figures quoted in README.md)
Prints milliseconds per 361 x 361 grid of Table 3.2 (3 links, n_a = 2: 130 321
configurations, q1 not gridded), split into the inertia batch (Arm.inertia_many,
one pin.crba per configuration) and the stacked numpy algebra, with configurations
per second; then microseconds per call of the single-configuration functions.
Best of several repeats: the VM's tails are host noise.
"""

from __future__ import annotations

import timeit
from pathlib import Path

import numpy as np

from uarm_ros.analysis.controllability import check_controllable
from uarm_ros.analysis.coupling import coupling_index, coupling_stats, rho_alpha, rho_tau
from uarm_ros.model import Arm, JointRoles

ARMS = Path(__file__).resolve().parents[1] / "config" / "arms"


def best(stmt, number: int, repeat: int) -> float:
    """Seconds per call, best of ``repeat``."""
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def main() -> None:
    arm = Arm.from_yaml(str(ARMS / "table3_1.yaml"))
    grid = 361
    configs = grid ** (arm.n - 1)
    g = np.linspace(-np.pi, np.pi, grid, endpoint=False)
    Q = np.zeros((configs, 3))
    Q[:, 1], Q[:, 2] = (x.ravel() for x in np.meshgrid(g, g, indexing="ij"))
    M = arm.inertia_many(Q)

    print(f"Table 3.2 statistics, 3-link arm (Table 3.1), grid {grid} x {grid} = {configs} configs")
    print(f"{'step':<44}{'ms/grid':>10}{'Mconfig/s':>11}")
    rows = [
        ("inertia_many (pin.crba loop)", best(lambda: arm.inertia_many(Q), 1, 5)),
        ("rho_alpha algebra on the stack", best(lambda: coupling_index(M, (0, 1), (2,)), 3, 5)),
        ("rho_tau algebra on the stack",
         best(lambda: coupling_index(M, (0, 1), (2,), "torque"), 3, 5)),
    ]
    for kind in ("acceleration", "torque"):
        for rule in ("trapezoid", "dissertation"):
            rows.append((f"coupling_stats {kind}, {rule}",
                         best(lambda k=kind, r=rule: coupling_stats(arm, (0, 1), (2,), k, grid,
                                                                     rule=r), 1, 5)))
    for name, t in rows:
        print(f"{name:<44}{t * 1e3:>10.1f}{configs / t / 1e6:>11.2f}")

    uarm = Arm.from_yaml(str(ARMS / "uarm3.yaml"))
    q = np.array([0.3, -0.5, 0.8])
    roles = JointRoles.parse("3APP")
    p_motion = roles.motion(controlled=(1,))
    ap = JointRoles.parse("3AAP").motion(controlled=(0, 2))
    print("\nsingle configuration, microseconds per call (3-link UARM)")
    for name, f in (
        ("rho_alpha(arm, q, (0,), (1,))", lambda: rho_alpha(uarm, q, (0,), (1,))),
        ("rho_tau(arm, q, (0,), (1,))", lambda: rho_tau(uarm, q, (0,), (1,))),
        ("check_controllable P (3APP, joint 2)", lambda: check_controllable(uarm, q, p_motion)),
        ("check_controllable AP (3AAP, joints 1,3)", lambda: check_controllable(uarm, q, ap)),
        ("  of which arm.inertia(q)", lambda: uarm.inertia(q)),
    ):
        print(f"{name:<44}{best(f, 2000, 5) * 1e6:>10.1f}")


if __name__ == "__main__":
    main()
