"""The executor: a queue of commands run one at a time as task trees, at a fixed tick.

Section 4.8.2: "a separate thread which executes these commands and checks their status at
a fixed cycle rate". The node calls :meth:`Executor.submit` for every command text it
receives and :meth:`Executor.tick` from a timer; the executor calls the
:class:`~uarm_ros.sequencing.robot.Robot` and reports every event through ``on_status``
as a :class:`~uarm_msgs_py.status.StatusEvent` (the JSON schema of ``/uarm/sequencer/status``).

Events of one command (``task`` absent)::

    submit: rejected (parse or validation error, "line L, column C: ...", a limit of
            :mod:`.limits`, a full queue)                                      -- the end
            accepted (queued; message "queued behind k command(s)" when k > 0)
    tick:   running (when it starts) ... succeeded | failed (with the reason) | aborted

Sub-tasks of a list report ``running`` / ``succeeded`` / ``failed`` / ``aborted`` with
``task`` = ``"line:column text"``; a motion's progress messages come as ``running`` events
with ``task`` (the motion itself when the command is a single motion).

- Commands queue in order; the next starts in the same tick the previous one ends.
- A failed command does not stop the queue: the next queued command starts (each command
  is its own job; its failure is reported with the reason).
- ``abort()`` is not queued: on submit it stops the running command (its running
  motions are cancelled and report ``aborted``), aborts every queued command, then calls
  ``robot.hold()`` (every brake engaged) and succeeds.
- An unexpected exception inside a tick fails the running command with
  ``"internal error: ..."`` and holds the arm; the executor keeps serving. Nothing a
  command text holds makes :meth:`Executor.submit` raise: every text gets its answer.
- Exactly once: a text ending with a client id (:func:`uarm_msgs_py.status.tag_command`)
  already seen is a duplicate; it is not run again, the latest whole-command event of the
  first one is emitted again (the last :data:`KEEP_CLIENTS` client ids are remembered).
- At most :data:`~uarm_ros.sequencing.limits.MAX_QUEUED` commands wait; one more is rejected.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field

from uarm_msgs_py.status import State, StatusEvent, client_id, echo
from uarm_ros.sequencing.commands import Abort, Command
from uarm_ros.sequencing.definitions import Definitions
from uarm_ros.sequencing.errors import CommandError
from uarm_ros.sequencing.limits import MAX_CHARS, MAX_QUEUED, excerpt
from uarm_ros.sequencing.robot import Robot
from uarm_ros.sequencing.tasks import Behaviour, Status, build_tree
from uarm_ros.sequencing.validate import ArmSpec, compile_command

KEEP_CLIENTS = 1000
"""Client ids remembered for de-duplication (the oldest are forgotten first)."""


@dataclass
class _Job:
    id: int
    text: str
    command: Command
    tree: Behaviour | None = field(default=None)


class Executor:
    """Parses, validates, queues and runs commands against a :class:`Robot`."""

    def __init__(self, robot: Robot, arm: ArmSpec,
                 on_status: Callable[[StatusEvent], None] | None = None, *,
                 now: float = 0.0, first_id: int = 1,
                 definitions: Definitions | None = None) -> None:
        self._robot = robot
        self._arm = arm
        self.definitions = definitions
        """The user's command definitions, expanded before validation (None: none); a
        reload replaces the whole set between two commands."""
        self._on_status = on_status or (lambda event: None)
        self._now = float(now)
        self._next_id = int(first_id)
        self._queue: deque[_Job] = deque()
        self._current: _Job | None = None
        self._clients: OrderedDict[str, StatusEvent] = OrderedDict()   # id -> latest event
        self._client_of: dict[int, str] = {}      # command id -> client id, until its end

    # ------------------------------------------------------------- state
    @property
    def now(self) -> float:
        """The time of the last tick (s)."""
        return self._now

    @property
    def running(self) -> int | None:
        """The id of the running command, if any."""
        return None if self._current is None else self._current.id

    @property
    def queued(self) -> tuple[int, ...]:
        """Ids of the commands waiting, in order."""
        return tuple(job.id for job in self._queue)

    @property
    def idle(self) -> bool:
        return self._current is None and not self._queue

    # ------------------------------------------------------------ events
    def _emit(self, job_id: int, text: str, state: State, message: str = "",
              task: str | None = None) -> None:
        event = StatusEvent(job_id, echo(text, MAX_CHARS), state, message, task)
        if task is None:
            client = self._client_of.get(job_id)
            if client is not None:
                self._clients[client] = event
                if event.terminal:
                    del self._client_of[job_id]
        self._on_status(event)

    # ------------------------------------------------------------ submit
    def submit(self, text: str) -> int:
        """Take one command text; returns its id. Rejected, accepted, or (abort) done at once;
        a duplicate (its client id seen before) gets the first one's latest event again and
        its id. Never raises."""
        client = client_id(text) if isinstance(text, str) else None
        if client is not None:
            seen = self._clients.get(client)
            if seen is not None:
                self._clients.move_to_end(client)
                self._on_status(seen)
                return seen.id
        job_id = self._next_id
        self._next_id += 1
        if not isinstance(text, str):
            self._emit(job_id, repr(text), State.REJECTED,
                       f"line 1, column 1: a command is text, got {type(text).__name__}")
            return job_id
        if client is not None:
            self._client_of[job_id] = client
            self._clients[client] = StatusEvent(job_id, echo(text, MAX_CHARS), State.ACCEPTED)
            while len(self._clients) > KEEP_CLIENTS:
                self._clients.popitem(last=False)
        try:
            command = compile_command(text, self._arm, self.definitions)
        except CommandError as exc:
            self._emit(job_id, text, State.REJECTED, str(exc))
            return job_id
        except Exception as exc:  # a validator bug must not lose the command's answer
            self._emit(job_id, text, State.REJECTED, f"internal error while reading the "
                       f"command: {type(exc).__name__}: {excerpt(str(exc), 200)}")
            return job_id
        if isinstance(command, Abort):
            self._emit(job_id, text, State.ACCEPTED)
            self._emit(job_id, text, State.RUNNING)
            self._abort(job_id, text, f"aborted by command {job_id} ({excerpt(text.strip())})")
            return job_id
        if len(self._queue) >= MAX_QUEUED:
            self._emit(job_id, text, State.REJECTED, f"the queue is full: {MAX_QUEUED} commands "
                       "wait already (the limit); send it again later, or abort()")
            return job_id
        ahead = len(self._queue) + (self._current is not None)
        self._emit(job_id, text, State.ACCEPTED,
                   f"queued behind {ahead} command(s)" if ahead else "")
        self._queue.append(_Job(job_id, text, command))
        return job_id

    def abort(self, reason: str = "aborted") -> None:
        """Stop everything and hold the arm, as ``abort()`` does, without a command of its own
        (e.g. when the node shuts down)."""
        self._abort(None, None, reason)

    def _abort(self, job_id: int | None, text: str | None, reason: str) -> None:
        stopped = 0
        job, self._current = self._current, None
        if job is not None:
            if job.tree is not None and job.tree.status is Status.RUNNING:
                try:
                    job.tree.stop(Status.INVALID, reason)
                except Exception as exc:  # a robot bug: the hold below still runs
                    reason += f" (stopping it raised {type(exc).__name__}: {exc})"
            self._emit(job.id, job.text, State.ABORTED, reason)
            stopped += 1
        while self._queue:
            waiting = self._queue.popleft()
            self._emit(waiting.id, waiting.text, State.ABORTED, f"{reason} before it started")
            stopped += 1
        try:
            self._robot.hold()
        except Exception as exc:
            if job_id is not None and text is not None:
                self._emit(job_id, text, State.FAILED, f"could not hold the arm: {exc}")
            return
        if job_id is not None and text is not None:
            self._emit(job_id, text, State.SUCCEEDED,
                       f"stopped {stopped} command(s); every brake engaged")

    # -------------------------------------------------------------- tick
    def _report(self, job: _Job) -> Callable[[Behaviour, State, str], None]:
        def report(behaviour: Behaviour, state: State, message: str) -> None:
            self._emit(job.id, job.text, state, message, behaviour.label)
        return report

    def _root_report(self, job: _Job) -> Callable[[Behaviour, State, str], None]:
        def report(behaviour: Behaviour, state: State, message: str) -> None:
            if state is State.RUNNING and message:      # progress of a single motion
                self._emit(job.id, job.text, state, message, behaviour.label)
        return report

    def tick(self, now: float) -> None:
        """One cycle at time ``now`` (s, the node's clock): start the next command if none
        runs, tick the running one, report its end."""
        self._now = float(now)
        while True:
            job = self._current
            if job is None:
                if not self._queue:
                    return
                job = self._current = self._queue.popleft()
                job.tree = build_tree(job.command, self._robot, lambda: self._now,
                                      self._report(job), self._root_report(job))
                self._emit(job.id, job.text, State.RUNNING)
            assert job.tree is not None
            try:
                status = job.tree.tick()
            except Exception as exc:  # a robot or tree bug must not kill the node
                self._fail_internal(job, exc)
                continue
            if status is Status.RUNNING:
                return
            self._current = None
            state = State.SUCCEEDED if status is Status.SUCCESS else State.FAILED
            self._emit(job.id, job.text, state, job.tree.message)

    def _fail_internal(self, job: _Job, exc: Exception) -> None:
        self._current = None
        message = f"internal error: {type(exc).__name__}: {exc}"
        if job.tree is not None and job.tree.status is Status.RUNNING:
            try:
                job.tree.stop(Status.INVALID, message)
            except Exception:  # already failing; hold below
                pass
        try:
            self._robot.hold()
            message += "; the arm is held on its brakes"
        except Exception as hold_exc:
            message += f"; holding the arm failed too: {hold_exc}"
        self._emit(job.id, job.text, State.FAILED, message)
