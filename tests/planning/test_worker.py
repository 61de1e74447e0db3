"""Planning in a worker process (uarm_ros.planning.worker): the plan equals the one made in
process, its progress comes back, the planner's refusals keep their reason, and the memory
bound, the time limit and a cancel stop it with a reason naming the limit, the worker
replaced for the next job. No ROS. Waits poll the job with a timeout (never a fixed sleep)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning import NoPathError, PlanningError, load_obstacles, plan_path
from uarm_ros.planning.worker import PlanJob, PlannerProcess, PlanningLimitError, PlanRequest

ROOT = Path(__file__).resolve().parents[2]
UARM2 = Arm.from_yaml(ROOT / "config/arms/uarm2.yaml")
ROLES = JointRoles.parse("2AP", n=2)
BINS = load_obstacles(ROOT / "config/obstacles/bins.yaml")
ENCLOSED = load_obstacles(ROOT / "config/obstacles/enclosed_goal.yaml")
WAIT_S = 120.0                # a loaded machine starts the worker's interpreter in ~2-6 s


def wait(job: PlanJob, timeout: float = WAIT_S) -> list[str]:
    """Poll until the job ends; the progress messages seen."""
    seen = []
    deadline = time.monotonic() + timeout
    while not job.done():
        assert time.monotonic() < deadline, "the plan job did not end"
        p = job.progress()
        if p:
            seen.append(p)
        time.sleep(0.02)
    return seen


@pytest.fixture(scope="module")
def planner():
    p = PlannerProcess(memory_mb=2048, timeout_s=WAIT_S)
    yield p
    p.close()


def test_the_bins_plan_made_in_the_worker_is_the_one_made_here(planner):
    """Section 5.3's scenario at 2 deg: the same segments, to the last bit."""
    q0, goal = np.zeros(2), np.radians([90.0, 0.0])
    job = planner.submit(PlanRequest(UARM2, ROLES, BINS, q0, goal,
                                     resolution=math.radians(2.0)))
    progress = wait(job)
    plan, steps = job.result()
    here = plan_path(UARM2, ROLES, q0, goal, BINS, resolution=math.radians(2.0), progress=False)
    assert plan.strategies == here.strategies == ["P", "A", "P"]
    for a, b in zip(plan.segments, here.segments, strict=True):
        np.testing.assert_array_equal(a.path, b.path)
    assert plan.cspace is None and len(steps) > 3
    assert progress and all(p.endswith(("obstacle map", "states")) for p in progress), progress
    assert planner.pid is not None


def test_a_refusal_keeps_its_kind_and_reason(planner):
    job = planner.submit(PlanRequest(UARM2, ROLES, ENCLOSED, np.zeros(2),
                                     np.radians([90.0, 0.0]), resolution=math.radians(2.0)))
    wait(job)
    with pytest.raises(NoPathError, match=r"goal \[90, 0\] deg is enclosed by obstacles"):
        job.result()


def test_the_time_limit_stops_the_plan_and_the_worker_comes_back(planner):
    pid = planner.pid
    planner.timeout_s = 0.05
    try:
        job = planner.submit(PlanRequest(UARM2, ROLES, BINS, np.zeros(2),
                                         np.radians([90.0, 0.0]), resolution=math.radians(0.5)))
        wait(job)
    finally:
        planner.timeout_s = WAIT_S
    with pytest.raises(PlanningLimitError, match=r"planning took longer than its limit of "
                                                 r"0.05 s \(plan_timeout_s\) and was stopped"):
        job.result()
    assert planner.pid is None                        # killed; the next job starts another
    job = planner.submit(PlanRequest(UARM2, ROLES, BINS, np.zeros(2), np.radians([0.0, 20.0]),
                                     resolution=math.radians(2.0)))
    wait(job)
    assert job.result()[0].goal.tolist() == pytest.approx([0.0, math.radians(20.0)])
    assert planner.pid not in (None, pid)


def test_cancel_stops_the_worker(planner):
    job = planner.submit(PlanRequest(UARM2, ROLES, BINS, np.zeros(2), np.radians([90.0, 0.0]),
                                     resolution=math.radians(0.5)))
    assert job.cancel()
    assert job.done() and planner.pid is None
    with pytest.raises(PlanningLimitError, match="cancelled"):
        job.result()
    assert not job.cancel()                           # ended already


def test_the_memory_bound_stops_a_plan_that_needs_more():
    """A 0.25 deg map of the 2-link arm: about 1440 x 1440 cells and its search arrays,
    far beyond 64 MB beyond the worker's footprint."""
    small = PlannerProcess(memory_mb=64, timeout_s=WAIT_S)
    try:
        job = small.submit(PlanRequest(UARM2, ROLES, BINS, np.zeros(2), np.radians([90.0, 0.0]),
                                       resolution=math.radians(0.25)))
        wait(job)
        with pytest.raises(PlanningLimitError) as info:
            job.result()
    finally:
        small.close()
    message = str(info.value)
    assert ("more memory than its bound of 64 MB (plan_memory_mb)" in message
            or "died" in message and "64 MB" in message), message


def test_limits_must_be_positive():
    with pytest.raises(ValueError, match="both must be > 0"):
        PlannerProcess(memory_mb=0)
    assert issubclass(PlanningLimitError, PlanningError)
