"""The worker processes of the robustness study (uarm_ros.simulation.workers): a worker that
dies turns its task into the death's result and the rest still run, in the tasks' order; an
exception in a task is raised in the parent; nothing waits for ever."""

from __future__ import annotations

import os
import signal

import pytest

from uarm_ros.simulation.workers import death_reason, run_in_processes


def square_or_crash(x: int) -> tuple[int, int]:
    """x*x, except that x == 3 segfaults its process and x == 5 kills it with SIGKILL."""
    if x == 3:
        os.kill(os.getpid(), signal.SIGSEGV)
    if x == 5:
        os.kill(os.getpid(), signal.SIGKILL)
    return x, x * x


def raise_on_two(x: int) -> int:
    if x == 2:
        raise ArithmeticError(f"two is not allowed (task {x})")
    return x


def pid_of(_: int) -> int:
    return os.getpid()


def test_a_dead_worker_becomes_its_tasks_result_and_the_rest_run():
    seen: list[tuple[int, int]] = []
    out = run_in_processes(square_or_crash, list(range(8)), 2,
                           lambda t, why: (t, why), lambda k, n: seen.append((k, n)))
    assert out[3] == (3, "killed by SIGSEGV") and out[5] == (5, "killed by SIGKILL")
    assert [out[k] for k in (0, 1, 2, 4, 6, 7)] == [(k, k * k) for k in (0, 1, 2, 4, 6, 7)]
    assert seen == [(k, 8) for k in range(1, 9)]


def test_an_exception_in_a_task_is_raised_in_the_parent():
    with pytest.raises(ArithmeticError, match=r"two is not allowed \(task 2\)"):
        run_in_processes(raise_on_two, [0, 1, 2, 3], 2, lambda t, why: -1)


def test_the_workers_are_fresh_processes_and_jobs_bounds_them():
    pids = run_in_processes(pid_of, list(range(6)), 2, lambda t, why: -1)
    assert os.getpid() not in pids and len(set(pids)) == 2
    assert run_in_processes(pid_of, [], 2, lambda t, why: -1) == []
    with pytest.raises(ValueError, match="jobs: 0; must be >= 1"):
        run_in_processes(pid_of, [1], 0, lambda t, why: -1)


@pytest.mark.parametrize(("code", "text"), [(-11, "killed by SIGSEGV"), (-9, "killed by SIGKILL"),
                                            (3, "exited with code 3"), (-200, "killed by signal 200"),
                                            (None, "ended without an exit code")])
def test_death_reasons(code, text):
    assert death_reason(code) == text
