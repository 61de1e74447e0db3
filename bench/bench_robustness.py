"""Throughput of the robustness study (python -m uarm_ros.robustness): Example 4.1 with the
VSC and the PID on the same rows of du (all four factors in [0.5, 2], seed 1996), in one
process and in worker processes, runs per second and the ratio (the workers' start-up
included: it is what a user waits for).

Run: .venv/bin/python bench/bench_robustness.py [--samples N] [--jobs J]   (figures for README.md)
The machine is shared: the load average (``os.getloadavg``) is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import time

from uarm_ros.simulation.robustness import Variation, example, parse_laws, run_study


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--samples", type=int, default=12, help="rows of du per law (default 12)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="worker processes of the parallel run (default: the cores)")
    args = p.parse_args()
    ex = example("4.1")
    laws = parse_laws("vsc,pid", ex)
    var = Variation.parse("all=0.5:2")
    runs = args.samples * len(laws)
    print(f"Example 4.1, laws vsc,pid, {args.samples} rows of du ({var.describe()}), seed 1996: "
          f"{runs} runs; {os.cpu_count()} cores; load average before: {load()}")
    rates = {}
    studies = {}
    for jobs in sorted({1, args.jobs}):
        t, cpu = time.perf_counter(), time.process_time()
        studies[jobs] = run_study(ex, laws, var, args.samples, 1996, jobs=jobs)
        wall, cpu = time.perf_counter() - t, time.process_time() - cpu
        rates[jobs] = runs / wall
        own = f", {runs / cpu:5.2f} runs per CPU second" if jobs == 1 else ""
        print(f"--jobs {jobs}: {wall:6.2f} s wall, {rates[jobs]:5.2f} runs/s{own}")
    if args.jobs != 1:
        same = studies[1].samples == studies[args.jobs].samples
        print(f"ratio --jobs {args.jobs} / --jobs 1: {rates[args.jobs] / rates[1]:.2f} "
              f"(results identical: {same})")
    print(f"load average after: {load()}")


if __name__ == "__main__":
    main()
