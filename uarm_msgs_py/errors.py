"""Errors of the interface package."""

from __future__ import annotations

import json
from typing import Any


class MessageError(ValueError):
    """A message or JSON payload does not follow the graph's interface; the message says
    which field is wrong and what is allowed."""


def json_object(text: str, what: str) -> dict[str, Any]:
    """The JSON object in ``text`` (a String message's data); MessageError naming ``what``."""
    try:
        data = json.loads(text)
    except (TypeError, json.JSONDecodeError) as exc:
        raise MessageError(f"{what}: not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise MessageError(f"{what}: expected a JSON object")
    return data
