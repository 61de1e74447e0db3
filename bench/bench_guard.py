"""What the guard (uarm_ros/control/guard.py) adds before a ptp starts on the 3-link UARM.

Run: .venv/bin/python bench/bench_guard.py
Prints the best of a few repeats (the VM shares its cores, so quote `uptime` with the
figures) of guarded_ptp with the "uarm" plant's friction, motor (15 N m) and brakes (5.65 N m:
the assumptions of the graph and of `simulate`) for: motions whose optimal sequence
is accepted (one rollout), Example 4.3's {2,3,1} asked for (refused: both sequences are
predicted), a motion that falls back to the planner, and the same refused without a plan
(both sequences predicted, the via point proposed); for the accepted ones also without the
brake check, as a ratio. As a baseline measured in the same run:
one control cycle of the PTP runner (JointController + VSC), so the rollout's cost reads as
"cycles of the real controller". Last, the graph's path: the same guard as a GuardRequest in
the planning worker process, submitted and polled every 10 ms as the sequencer does (the
first job starts the worker).
"""

from __future__ import annotations

import os
import time

import numpy as np

from uarm_ros.control import load_gains
from uarm_ros.control.goals import PointToPoint, RestCriterion
from uarm_ros.control.guard import GuardRequest, MotionRefused, guarded_ptp
from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning.worker import PlannerProcess
from uarm_ros.simulation.guarded import (
    guarded_limits,
    plant_brake_torque,
    plant_friction,
    plant_torque_limit,
)


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    d = np.radians
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    roles = JointRoles.parse("3APP")
    gains = load_gains("config/gains/table4_11.yaml")
    crit = RestCriterion.for_sensor("encoder")
    friction = plant_friction(arm, roles, "uarm")
    plant = {"torque_limit": plant_torque_limit("uarm"), "brake_torque": plant_brake_torque("uarm")}
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

    runner = PointToPoint(arm, roles, d([0, 30, 0]), gains, q0=np.zeros(3), criterion=crit)
    q, qd = np.zeros(3), np.zeros(3)
    runner.update(0.0, q, qd)
    n = 2000
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        runner.update(k * 1e-3, q, qd)
    cycle = (time.perf_counter() - t0) / n
    print(f"baseline: one PTP runner cycle {cycle * 1e6:.1f} us")

    def guard(q0, goal, **kw):
        kw = plant | kw

        def run():
            try:
                return guarded_ptp(arm, roles, d(q0), d(goal), gains, criterion=crit,
                                   friction=friction, **kw)
            except MotionRefused as exc:
                return exc
        return run

    cases = [
        ("ptp(0, 30, 0) from 0 (issue 9), accepted", guard([0, 0, 0], [0, 30, 0])),
        ("ptp(0, 45, -30) from 0 (issue 9), accepted", guard([0, 0, 0], [0, 45, -30])),
        ("ptp(90, 90, 90) from 0 (Ex. 4.3), accepted", guard([0, 0, 0], [90, 90, 90])),
        ("Ex. 4.3 with sequence {2,3,1}: refused", guard([0, 0, 0], [90, 90, 90],
                                                         sequence="2,3,1")),
        ("[57, 8.8, 86.6] -> [-53.2, 9.7, -2.9]: plan", guard([57, 8.8, 86.6],
                                                              [-53.2, 9.7, -2.9])),
        ("  the same without a plan: refused, via", guard([57, 8.8, 86.6], [-53.2, 9.7, -2.9],
                                                          plan=False)),
    ]
    for name, fn in cases:
        out = fn()
        what = out.kind if not isinstance(out, MotionRefused) else "refused"
        t = best(fn, repeat=1 if what == "plan" else 3)
        print(f"{name:48s} {t * 1e3:7.0f} ms  ({t / cycle:7.0f} cycles; {what})")
    for goal in ([0, 30, 0], [0, 45, -30], [90, 90, 90]):
        with_ = best(guard([0, 0, 0], goal))
        without = best(guard([0, 0, 0], goal, brake_torque=None))
        print(f"{'brake check, ptp(' + ', '.join(map(str, goal)) + ') from 0':48s} "
              f"{with_ * 1e3:7.0f} ms against {without * 1e3:.0f} ms without it "
              f"(x {with_ / without:.2f})")

    # the graph's path: the same guard as a GuardRequest in the sequencer's planning worker
    # process (nice 10, one BLAS thread), submitted and polled every 10 ms as the node does
    limits = guarded_limits(arm, roles, "uarm")
    worker = PlannerProcess()

    def in_worker(q0, goal):
        t = time.perf_counter()
        job = worker.submit(GuardRequest("ptp", limits, roles, d(q0), gains, d(goal),
                                         criterion=crit, friction=friction,
                                         torque_limit=(15.0,),
                                         brake_torque=plant["brake_torque"]))
        while not job.done():
            time.sleep(0.01)
        job.result()
        return time.perf_counter() - t

    try:
        first = in_worker([0, 0, 0], [0, 30, 0])
        print(f"{'worker: first job (starts the worker), 0,30,0':48s} {first * 1e3:7.0f} ms")
        for goal in ([0, 30, 0], [0, 45, -30], [90, 90, 90]):
            t = min(in_worker([0, 0, 0], goal) for _ in range(3))
            print(f"{'worker: ptp(' + ', '.join(map(str, goal)) + ') from 0':48s} "
                  f"{t * 1e3:7.0f} ms")
    finally:
        worker.close()


if __name__ == "__main__":
    main()
