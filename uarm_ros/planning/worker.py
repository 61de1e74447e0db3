"""Planning in a worker process, with a memory bound and a time limit: what a node runs when
it plans (``plan(...)`` of the sequencer), so that a plan of seconds and gigabytes never
holds the interpreter, the memory or the executor of the graph's process.

:class:`PlannerProcess` keeps one worker process (started at the first job as
``python -m uarm_ros.planning.worker`` at nice 10 from its first instruction: a fresh
interpreter, nothing inherited from the graph's threads or its main module; one BLAS
thread), which runs :class:`PlanRequest` jobs one at a time:
:func:`~uarm_ros.planning.plan_path` then :func:`~uarm_ros.planning.execution_steps`. The
worker exits when its caller closes the connection or dies.

- Memory: the worker's address space is limited (``RLIMIT_AS``) to what it uses once its
  modules are imported plus ``memory_mb``; a plan that needs more fails with a
  :class:`PlanningLimitError` naming the bound (the worker is then replaced).
- Time: a job running longer than ``timeout_s`` (wall clock) is stopped -- the worker is
  killed and replaced -- and fails with a :class:`PlanningLimitError` naming the limit.
- Progress: the planner's progress (fraction and phase, at most 10 per second) is kept in
  the job; :meth:`PlanJob.progress` returns the latest one not yet taken.
- A worker that dies (a signal, an interpreter crash) fails its job with the exit status.

The job has the part of :class:`concurrent.futures.Future` a poller needs (``done``,
``result``, ``cancel``), polled from the caller's own thread: nothing blocks it. Pure
Python (a subprocess, multiprocessing's connection over a socket pair), no ROS.
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning.errors import PlanningError
from uarm_ros.planning.execution import ExecutionStep, execution_steps
from uarm_ros.planning.obstacles import Obstacles
from uarm_ros.planning.planner import Plan, plan_path

Array = NDArray[np.float64]
PlanResult = tuple[Plan, tuple[ExecutionStep, ...]]
NICE = 10
"""The worker's scheduling niceness: the graph's real-time nodes go first."""
THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""The worker computes on one core (the graph's nodes need the others)."""
_LAUNCH = ("import os, runpy\n"
           f"try:\n    os.nice({NICE})\nexcept OSError:\n    pass\n"
           "runpy.run_module('uarm_ros.planning.worker', run_name='__main__')")
"""The worker's command: lower its priority before its imports (seconds of CPU) begin."""


class WorkerRequest(Protocol):
    """A job the worker runs: :class:`PlanRequest`, or the guard's
    (:class:`uarm_ros.control.guard.GuardRequest`); ``run`` in the worker's process, its
    result pickled back (an exception it raises comes back by name and message)."""

    def run(self, progress: Any = None) -> Any: ...


class PlanningLimitError(PlanningError):
    """A plan was stopped at its memory bound or time limit, or its worker died."""


@dataclass(frozen=True)
class PlanRequest:
    """What to plan (rad, m, s) and how to cut it into execution steps."""

    arm: Arm
    roles: JointRoles
    obstacles: Obstacles
    start: Array
    goal: Array
    resolution: float = math.radians(1.0)
    margin: float = 0.0
    step: float = math.radians(10.0)
    threshold: float = 1e-3
    a_speed: float = math.radians(20.0)

    def run(self, progress: Any = None) -> PlanResult:
        """Plan and cut into steps here (the worker calls it); the plan without its
        configuration-space bitmap (which the caller does not need, and which can weigh
        gigabytes)."""
        plan = plan_path(self.arm, self.roles, self.start, self.goal, self.obstacles,
                         resolution=self.resolution, margin=self.margin,
                         progress=progress if progress is not None else False)
        steps = execution_steps(plan, step=self.step, threshold=self.threshold,
                                a_speed=self.a_speed)
        return dataclasses.replace(plan, cspace=None), steps


# ---------------------------------------------------------------- the worker's side
def _address_space() -> int:
    """This process's virtual memory size in bytes (Linux; 0 where unknown)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def _limit_memory(budget: int) -> None:
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return
    used = _address_space()
    if used:
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        limit = used + budget
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _serve(conn: Connection, budget: int) -> None:
    """The worker (started by :data:`_LAUNCH`, at nice 10): jobs from ``conn`` until it
    closes; messages back on it."""
    _limit_memory(budget)
    parent = os.getppid()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        job, request = msg

        def progress(fraction: float, text: str, job: int = job) -> None:
            if os.getppid() != parent:          # the caller died: nobody wants the plan
                os._exit(1)
            conn.send(("progress", job, (float(fraction), str(text))))

        try:
            conn.send(("done", job, request.run(progress)))
        except MemoryError:
            conn.send(("memory", job, None))
            return                          # the heap may be in pieces: a new worker next
        except Exception as exc:  # NoPathError and every refusal: the reason, to the caller
            conn.send(("error", job, (type(exc).__name__, str(exc))))


# ---------------------------------------------------------------- the caller's side
class PlanJob:
    """One plan in the worker (see the module docstring)."""

    def __init__(self, owner: PlannerProcess, job: int) -> None:
        self._owner, self.id = owner, job
        self.started = time.monotonic()
        self._result: Any = None
        self._error: Exception | None = None
        self._progress: tuple[float, str] | None = None
        self._taken: tuple[float, str] | None = None
        self._cancelled = False

    def _resolve(self, result: Any = None, error: Exception | None = None) -> None:
        if self._result is None and self._error is None:
            self._result, self._error = result, error

    def done(self) -> bool:
        """Whether the job ended (it polls the worker; never blocks)."""
        if self._result is None and self._error is None:
            self._owner.poll()
        return self._result is not None or self._error is not None

    def result(self) -> Any:
        """The plan and its steps (a PlanRequest's; a GuardRequest's: what the guard
        decided); raises the planner's error, or PlanningLimitError."""
        if not self.done():
            raise RuntimeError(f"plan job {self.id} has not ended; poll done() first")
        if self._error is not None:
            raise self._error
        assert self._result is not None
        return self._result

    def cancel(self) -> bool:
        """Stop the job (its worker is killed and replaced); True if it was running."""
        if self.done():
            return False
        self._cancelled = True
        self._owner.stop(f"plan job {self.id} cancelled")
        return True

    def progress(self) -> str | None:
        """The latest progress (``"43% obstacle map"``) not yet taken, or None."""
        p = self._progress
        if p is None or p == self._taken:
            return None
        self._taken = p
        return f"{100 * p[0]:.0f}% {p[1]}".rstrip()


class PlannerProcess:
    """The worker process and its jobs (see the module docstring). ``memory_mb``: the bound
    beyond the worker's own footprint; ``timeout_s``: the longest a job may run."""

    def __init__(self, memory_mb: float = 4096.0, timeout_s: float = 120.0) -> None:
        if not (memory_mb > 0 and timeout_s > 0):
            raise ValueError(f"memory_mb {memory_mb}, timeout_s {timeout_s}: both must be > 0")
        self.memory_mb, self.timeout_s = float(memory_mb), float(timeout_s)
        self._proc: subprocess.Popen[bytes] | None = None
        self._conn: Connection | None = None
        self._jobs: dict[int, PlanJob] = {}
        self._next = 1

    @property
    def pid(self) -> int | None:
        """The worker's process id (None: not running)."""
        return None if self._proc is None else self._proc.pid

    def submit(self, request: WorkerRequest) -> PlanJob:
        """Start ``request`` (a plan or a guard; the worker is started if it is not running)."""
        if self._proc is None or self._proc.poll() is not None:
            self._start()
        assert self._conn is not None
        job = PlanJob(self, self._next)
        self._next += 1
        self._jobs[job.id] = job
        self._conn.send((job.id, request))
        return job

    def _start(self) -> None:
        self._discard()
        ours, theirs = socket.socketpair()
        env = dict(os.environ, **THREADS)
        with theirs:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", _LAUNCH, str(theirs.fileno()),
                 str(int(self.memory_mb * 2**20))],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, env=env)
        self._conn = Connection(ours.detach())

    def poll(self) -> None:
        """Take what the worker sent; stop a job past its time limit; notice a dead worker."""
        conn = self._conn
        if conn is None:
            return
        try:
            while conn.poll():
                kind, job_id, payload = conn.recv()
                job = self._jobs.get(job_id)
                if job is None:
                    continue
                if kind == "progress":
                    job._progress = payload
                elif kind == "done":
                    job._resolve(result=payload)
                elif kind == "error":
                    name, message = payload
                    job._resolve(error=PlanningError(message) if name == "PlanningError"
                                else _planner_error(name, message))
                elif kind == "memory":
                    job._resolve(error=PlanningLimitError(
                        f"planning needed more memory than its bound of {self.memory_mb:g} MB "
                        "(plan_memory_mb); try a coarser plan_resolution_deg"))
                if job._result is not None or job._error is not None:
                    self._jobs.pop(job_id, None)
        except (EOFError, OSError):
            pass
        now = time.monotonic()
        for job in list(self._jobs.values()):
            if now - job.started > self.timeout_s:
                self._fail_all(f"planning took longer than its limit of {self.timeout_s:g} s "
                               "(plan_timeout_s) and was stopped; try a coarser "
                               "plan_resolution_deg")
                return
        if self._jobs and self._proc is not None and self._proc.poll() is not None:
            self._fail_all(f"the planner process died (exit status {self._proc.returncode}) "
                           "before it answered; a plan needing more than its memory bound of "
                           f"{self.memory_mb:g} MB (plan_memory_mb) can end so")

    def _fail_all(self, reason: str) -> None:
        for job in self._jobs.values():
            job._resolve(error=PlanningLimitError(reason))
        self._jobs.clear()
        self._discard()

    def stop(self, reason: str) -> None:
        """Kill the worker; its jobs fail with ``reason`` (the next job starts a new one)."""
        self._fail_all(reason)

    def _discard(self) -> None:
        proc, conn, self._proc, self._conn = self._proc, self._conn, None, None
        if conn is not None:
            conn.close()
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=5)

    def close(self) -> None:
        """Stop the worker (its running job fails)."""
        self._fail_all("the planner was closed")


def _planner_error(name: str, message: str) -> PlanningError:
    """The worker's exception as the caller's: the planning errors by name, else a
    PlanningError saying what raised."""
    from uarm_ros.planning import errors

    cls = getattr(errors, name, None)
    if isinstance(cls, type) and issubclass(cls, PlanningError):
        return cls(message)
    return PlanningError(f"{name}: {message}")


if __name__ == "__main__":
    _serve(Connection(int(sys.argv[-2])), int(sys.argv[-1]))
