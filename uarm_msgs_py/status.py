"""The sequencer's status events on ``/uarm/sequencer/status``: one JSON object per event.

Schema (fixed by issue 4)::

    {"id": int,                 # the command's number, assigned by the sequencer on receipt
     "command": str,            # the command text exactly as received (a text over the
                                # length limit: its first and last 80 characters)
     "state": "accepted" | "running" | "succeeded" | "failed" | "rejected" | "aborted",
     "message": str,            # why (rejected: where and why; failed: the reason); may be ""
     "task": str}               # optional: the sub-task the event is about

Events without ``task`` are about the whole command; a command's life is
``accepted -> running -> succeeded | failed | aborted``, or ``rejected`` alone. Events with
``task`` report sub-tasks of a compound command (``running``, ``succeeded``, ``failed``,
``aborted``) and progress of a running motion (``running`` with a new message); they never
end the command. A client waits for the first event without ``task`` whose state is in
:data:`TERMINAL_STATES`.

Client ids (exactly-once delivery): a client may end its command text with the comment
``/* send:<client id> */`` (:func:`tag_command`; 1-64 of ``A-Z a-z 0-9 _ . : -``), unique per
command. The sequencer runs a command once per client id: a message whose client id it has
seen (of its last 1000) is a duplicate, which is not run again; the latest whole-command
event of the first one is published again instead. So a client republishes a command of
which it has seen no status yet (it may have been lost in discovery) without the risk of
running it twice, and recognises its events by the tag (:func:`is_tagged`).

Pure Python: the core (sequencing) builds events with it, no ROS needed.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from uarm_msgs_py.errors import MessageError


class State(StrEnum):
    """The states a status event reports."""

    ACCEPTED = "accepted"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    REJECTED = "rejected"
    ABORTED = "aborted"


TERMINAL_STATES = frozenset({State.SUCCEEDED, State.FAILED, State.REJECTED, State.ABORTED})
"""The states that end a command (in an event without ``task``)."""

_KEYS = ("id", "command", "state", "message", "task")
_REQUIRED = ("id", "command", "state", "message")
_ALLOWED = ", ".join(s.value for s in State)


@dataclass(frozen=True)
class StatusEvent:
    """One status event; ``task`` is None for events about the whole command."""

    id: int
    command: str
    state: State
    message: str = ""
    task: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.id, bool) or not isinstance(self.id, int) or self.id < 0:
            raise MessageError(f"status id: {self.id!r}; must be an integer >= 0")
        if not isinstance(self.command, str):
            raise MessageError(f"status command: {self.command!r}; must be a string")
        object.__setattr__(self, "state", as_state(self.state))
        if not isinstance(self.message, str):
            raise MessageError(f"status message: {self.message!r}; must be a string")
        if self.task is not None and not isinstance(self.task, str):
            raise MessageError(f"status task: {self.task!r}; must be a string or absent")

    @property
    def terminal(self) -> bool:
        """True when this event ends its command."""
        return self.task is None and self.state in TERMINAL_STATES

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "command": self.command,
                               "state": self.state.value, "message": self.message}
        if self.task is not None:
            out["task"] = self.task
        return out

    def to_json(self) -> str:
        """The event as the one-line JSON text of a status message."""
        return json.dumps(self.to_dict(), ensure_ascii=False, separators=(", ", ": "))


def as_state(value: State | str) -> State:
    """A :class:`State` from its value (``"running"``); MessageError names the allowed ones."""
    try:
        return State(value)
    except ValueError:
        raise MessageError(f"status state: {value!r}; allowed: {_ALLOWED}") from None


def build_status(id: int, command: str, state: State | str, message: str = "",
                 task: str | None = None) -> str:
    """The JSON text of one status event (validated)."""
    return StatusEvent(id, command, as_state(state), message, task).to_json()


def parse_status(text: str) -> StatusEvent:
    """Validate a status JSON text and return its event.

    Raises :class:`MessageError` naming the field that is wrong and what is allowed.
    """
    try:
        data = json.loads(text)
    except (TypeError, json.JSONDecodeError) as exc:
        raise MessageError(f"status: not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise MessageError(f"status: expected a JSON object with keys {list(_KEYS)}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise MessageError(f"status: unknown key(s) {unknown}; allowed: {list(_KEYS)}")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise MessageError(f"status: missing key(s) {missing}; required: {list(_REQUIRED)}")
    state = data["state"]
    if not isinstance(state, str):
        raise MessageError(f"status state: {state!r}; allowed: {_ALLOWED}")
    return StatusEvent(data["id"], data["command"], as_state(state), data["message"],
                       data.get("task"))


_CLIENT_ID = re.compile(r"/\*\s*send:([A-Za-z0-9_.:-]{1,64})\s*\*/\s*\Z")
_CLIENT_TAIL = 100
"""The client id's comment is looked for in the last characters of a text only."""
ECHO_CHARS = 80
"""A status echoes a text over the length limit by its first and last characters."""


def tag_command(text: str, client: str) -> str:
    """The text as a client publishes it: the command and a comment carrying its client id."""
    return f"{text} /* send:{client} */"


def is_tagged(event: StatusEvent, client: str) -> bool:
    """The event is about the command published with client id ``client``."""
    return event.command.endswith(f"/* send:{client} */")


def client_id(text: str) -> str | None:
    """The client id a command text ends with (:func:`tag_command`), or None."""
    m = _CLIENT_ID.search(text[-_CLIENT_TAIL:])
    return None if m is None else m.group(1)


def echo(text: str, limit: int) -> str:
    """The command text a status carries: the text itself, or for one over ``limit``
    characters its first and last :data:`ECHO_CHARS` (the client id's tag is at the end)."""
    if len(text) <= limit:
        return text
    return f"{text[:ECHO_CHARS]} ...[{len(text)} characters]... {text[-ECHO_CHARS:]}"
