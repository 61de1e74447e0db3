"""The simulated 9 s of Example 4.3 at 1 ms steps, controller included, and the cost of one
control cycle: the controller (model terms, strategy, VSC), the PTP runner around it, the plant.

Run: .venv/bin/python bench/bench_simulate.py   (figures for README.md)
Wall times are the best of several repeats (the shared VM's tails are host noise).
"""

from __future__ import annotations

import platform
import timeit

import mujoco
import numpy as np

from uarm_ros.control import load_gains
from uarm_ros.control.brake_limit import BrakeLimit
from uarm_ros.control.goals import PointToPoint, RestCriterion
from uarm_ros.control.joint_control import JointController
from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant import Plant, PlantConfig
from uarm_ros.simulation import simulate_ptp


def best_us(stmt, number: int = 5000, repeat: int = 7) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    roles = JointRoles.parse("3APP")
    gains = load_gains("config/gains/table4_11.yaml")
    goal = np.deg2rad([90.0, 90.0, 90.0])
    print(f"Example 4.3 ([0,0,0] -> [90,90,90] deg, {{2,3,1}}, Table 4.11 gains), uarm3 3APP, "
          f"RK4 at 1 ms; mujoco {mujoco.__version__}, python {platform.python_version()}")
    print(f"{'run':44s} {'sim s':>6s} {'steps':>6s} {'wall s':>7s} {'RTF':>5s} {'us/step':>8s}")
    for label, kw in (("ideal plant, true state", {}),
                      ("ideal plant, true state, trace recorded", {"record": True}),
                      ("ideal plant, encoders", {"sensor": "encoder"}),
                      ("uarm plant, encoders (0.1 deg lock)", {"plant": "uarm",
                                                              "sensor": "encoder"}),
                      ("... without the brake limit", {"plant": "uarm", "sensor": "encoder",
                                                       "brake_limit": False})):
        kw.setdefault("record", False)
        if kw.get("plant") == "uarm":
            kw["plant"] = PlantConfig.uarm().replace(bearing_friction=0.0)
            kw["criterion"] = RestCriterion(lock_tol=np.deg2rad(0.1))
            kw["sequence"] = "auto"
        else:
            kw["sequence"] = "2,3,1"
        walls = []
        for _ in range(5):
            r = simulate_ptp(arm, roles, np.zeros(3), goal, gains, **kw)
            walls.append(r.wall_time)
        wall = min(walls)
        steps = round(r.t_end / r.dt)
        print(f"{label:44s} {r.t_end:6.3f} {steps:6d} {wall:7.3f} {r.t_end / wall:5.1f} "
              f"{wall / steps * 1e6:8.1f}")

    # ---------------------------------------------------------------- one cycle, by part
    q, qd = np.deg2rad([-40.0, 60.0, 0.0]), np.array([-0.5, 1.0, 0.0])
    ptp = PointToPoint(arm, roles, goal, gains, sequence="2,3,1")
    ptp.update(0.0, np.zeros(3), np.zeros(3))           # P motion of joint 2 running
    ctl = ptp.ctl
    assert ctl is not None
    plan = ctl._state.plan
    law = ctl.law
    assert ptp.reference is not None
    ref = ptp.reference.sample(0.0)
    qc, qdc = q[[1]], qd[[1]]
    M, b = arm.inertia(q), arm.bias(q, qd)
    t = [0.0]

    def runner_cycle() -> None:
        t[0] += 1e-3
        ptp.update(t[0], q, qd)

    braked = JointController(arm, ctl.motion, gains.law(ctl.motion, phase=1), None,
                             brake_limit=BrakeLimit(5.65))
    limit = BrakeLimit(5.65)
    tau_a = np.array([1.0])
    plant = Plant(arm, roles, PlantConfig.ideal())
    plant.reset(np.zeros(3), 0.0, [False, True])
    tau, brakes = np.array([0.01]), np.array([False, True])
    parts = [
        ("model terms: inertia M(q) + bias b(q, qd)", best_us(lambda: (arm.inertia(q),
                                                                      arm.bias(q, qd)))),
        ("strategy: Table 4.1 open loop (P)", best_us(lambda: plan.open_loop(M, b, q))),
        ("VSC (4.38)-(4.41)", best_us(lambda: law.update(0.0, qc, qdc, ref))),
        ("JointController.compute (all of the above + 4.7)",
         best_us(lambda: ctl.compute(0.0, q, qd, ref))),
        ("... with the brake limit (joint 3 locked)",
         best_us(lambda: braked.compute(0.0, q, qd, ref))),
        ("BrakeLimit.limit alone", best_us(lambda: limit.limit(M, b, tau_a, (0,), (2,)))),
        ("PointToPoint.update (runner + compute)", best_us(runner_cycle)),
        ("Plant.step (ideal, one brake engaged)", best_us(lambda: plant.step(tau, brakes),
                                                          number=2000)),
    ]
    print("\none control cycle, microseconds (best of 7), P motion of joint 2, 3APP")
    for label, us in parts:
        print(f"  {label:52s} {us:7.1f}")
    runner_only = parts[6][1] - parts[3][1]
    print(f"  {'runner overhead (update - compute)':52s} {runner_only:7.1f}")


if __name__ == "__main__":
    main()
