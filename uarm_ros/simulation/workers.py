"""Pure runs in worker processes that a crash cannot hang: :func:`run_in_processes`.

Why not :class:`multiprocessing.pool.Pool`: a pool's worker that dies (a segfault in a native
library, the OOM killer, ``kill -9``) takes its task with it, and ``imap`` waits for that
result for ever (a CI run on a fresh clone hung so for 10 minutes, after a worker *forked* from
a test process that held DDS and MuJoCo threads crashed while collecting garbage). Here:

- workers are *spawned* (a fresh interpreter, not a fork of a process with threads);
- the parent waits on each worker's pipe *and* its process sentinel, so a death is seen at
  once; the task it was running becomes ``on_death(task, reason)`` (a result that says so,
  nothing lost, nothing waited for) and a fresh worker takes the next task;
- Ctrl-C (or any exception in the parent) terminates every worker at once; the workers start
  with SIGINT ignored, so a terminal's Ctrl-C reaches only the parent, which prints one line.

The results come back in the tasks' order whatever the number of workers.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_CONTEXT = "spawn"


def _serve(fn: Callable[[Any], Any], conn: Connection) -> None:
    """A worker: (index, task) in, (index, True, result) or (index, False, exception) out,
    until None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        msg = conn.recv()
        if msg is None:
            return
        index, task = msg
        try:
            out: tuple[int, bool, Any] = (index, True, fn(task))
        except Exception as exc:        # raised again in the parent, as a Pool would
            out = (index, False, exc)
        try:
            conn.send(out)
        except Exception as exc:        # an unpicklable result or exception
            conn.send((index, False, RuntimeError(f"{type(exc).__name__}: {exc}")))


def death_reason(exitcode: int | None) -> str:
    """What a worker's exit code says: 'killed by SIGSEGV', 'exited with code 3'."""
    if exitcode is None:
        return "ended without an exit code"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with code {exitcode}"


class _Worker:
    def __init__(self, ctx: Any, fn: Callable[[Any], Any]) -> None:
        self.conn, child = ctx.Pipe()
        self.process: BaseProcess = ctx.Process(target=_serve, args=(fn, child), daemon=True)
        _start_ignoring_sigint(self.process)
        child.close()
        self.index: int | None = None

    def give(self, index: int, task: Any) -> None:
        self.index = index
        self.conn.send((index, task))

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except OSError:
            pass

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _start_ignoring_sigint(process: BaseProcess) -> None:
    """Start ``process`` with SIGINT ignored from its first instruction (an ignored signal is
    inherited through exec, and Python then installs no KeyboardInterrupt handler)."""
    if threading.current_thread() is not threading.main_thread():
        process.start()                 # signal.signal works in the main thread only
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        process.start()
    finally:
        signal.signal(signal.SIGINT, old)


def run_in_processes(fn: Callable[[T], R], tasks: Sequence[T], jobs: int,
                     on_death: Callable[[T, str], R],
                     progress: Callable[[int, int], None] | None = None) -> list[R]:
    """``[fn(t) for t in tasks]`` in ``jobs`` spawned processes (``fn`` and the tasks must be
    picklable, ``fn`` importable by name). A worker that dies turns its task into
    ``on_death(task, reason)``; an exception ``fn`` raises is raised here, after every worker
    is stopped. ``progress(done, total)`` after every task, in the order they finish."""
    if jobs < 1:
        raise ValueError(f"jobs: {jobs}; must be >= 1")
    total = len(tasks)
    results: list[Any] = [None] * total
    if total == 0:
        return []
    ctx = multiprocessing.get_context(_CONTEXT)
    workers: list[_Worker] = []
    given = 0                           # tasks handed out so far, in order
    done = 0

    def feed(w: _Worker) -> None:
        nonlocal given
        if given == total:
            w.index = None
            w.stop()
            return
        w.give(given, tasks[given])
        given += 1

    try:
        for _ in range(min(jobs, total)):
            w = _Worker(ctx, fn)
            workers.append(w)
            feed(w)
        while done < total:
            busy = [w for w in workers if w.index is not None]
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for w in busy:
                if w.conn in ready:
                    try:
                        index, ok, value = w.conn.recv()
                    except (EOFError, OSError):
                        ok = None               # died while (or instead of) answering
                    else:
                        if not ok:
                            raise value
                        results[index] = value
                elif w.process.sentinel in ready:
                    ok = None
                else:
                    continue
                if ok is None:
                    w.process.join()
                    assert w.index is not None
                    results[w.index] = on_death(tasks[w.index],
                                                death_reason(w.process.exitcode))
                    w.conn.close()
                    workers.remove(w)
                    if given < total:
                        w = _Worker(ctx, fn)
                        workers.append(w)
                        feed(w)
                else:
                    feed(w)
                done += 1
                if progress is not None:
                    progress(done, total)
        for w in workers:               # each was told to stop when the tasks ran out
            w.process.join(timeout=10)
    finally:
        for w in workers:
            w.kill()
    return results
