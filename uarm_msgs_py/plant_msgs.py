"""The simulated plant's reset requests (``/uarm/plant/reset``) and their answers
(``/uarm/plant/status``): one JSON object per message. Pure Python.

Simulation only: the plant node puts the simulated arm at a configuration, at rest, every
brake engaged (the recovery after a power cut, or a new start without restarting the
graph). The real arm cannot be moved by software; its driver does not subscribe to the
reset topic, and the sequencer refuses ``reset(...)`` when no simulated plant listens.

Request and answer::

    {"id": int, "q": [rad, ...]}                         # one angle per joint
    {"id": int, "state": "succeeded" | "failed", "message": str, "t": s}

Ids are the sender's (the sequencer's goal counter).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from uarm_msgs_py.errors import MessageError, json_object

RESET_STATES = ("succeeded", "failed")


def _id(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise MessageError(f"{what}: {value!r}; must be an integer >= 0")
    return value


@dataclass(frozen=True)
class ResetRequest:
    """Put the simulated arm at ``q`` (rad, one per joint), at rest, brakes engaged."""

    id: int
    q: tuple[float, ...]

    def __post_init__(self) -> None:
        _id(self.id, "plant reset id")
        if not self.q or any(isinstance(v, bool) or not isinstance(v, int | float)
                             or not math.isfinite(v) for v in self.q):
            raise MessageError(f"plant reset q: {list(self.q)!r}; expected a non-empty list "
                               "of finite angles (rad)")

    def to_json(self) -> str:
        return json.dumps({"id": self.id, "q": [float(v) for v in self.q]})


def parse_reset_request(text: str) -> ResetRequest:
    d = json_object(text, "plant reset")
    unknown = sorted(set(d) - {"id", "q"})
    if unknown or "id" not in d or "q" not in d:
        raise MessageError(f"plant reset: keys {sorted(d)}; expected exactly 'id' and 'q'")
    q = d["q"]
    if not isinstance(q, list):
        raise MessageError(f"plant reset q: {q!r}; expected a list of angles (rad)")
    return ResetRequest(d["id"], tuple(q))


@dataclass(frozen=True)
class ResetStatus:
    """The plant's answer to reset request ``id``."""

    id: int
    state: str
    message: str = ""
    t: float = 0.0

    def __post_init__(self) -> None:
        _id(self.id, "plant status id")
        if self.state not in RESET_STATES:
            raise MessageError(f"plant status state: {self.state!r}; allowed: "
                               f"{', '.join(RESET_STATES)}")

    def to_json(self) -> str:
        return json.dumps({"id": self.id, "state": self.state, "message": self.message,
                           "t": self.t}, ensure_ascii=False)


def parse_reset_status(text: str) -> ResetStatus:
    d = json_object(text, "plant status")
    if "id" not in d or "state" not in d:
        raise MessageError(f"plant status: keys {sorted(d)}; 'id' and 'state' are required")
    t = d.get("t", 0.0)
    if isinstance(t, bool) or not isinstance(t, int | float):
        raise MessageError(f"plant status t: {t!r}; expected a number (s)")
    return ResetStatus(d["id"], str(d["state"]), str(d.get("message", "")), float(t))
