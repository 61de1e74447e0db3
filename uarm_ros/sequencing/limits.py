"""The stated limits of a command text, and the checks that run before any parsing work.

A command is refused, with the limit named and where it was exceeded, when it has

- more than :data:`MAX_CHARS` characters (checked first, in constant time);
- a control or invisible formatting character anywhere, comments included (tab, line feed
  and carriage return are the only ones allowed): a NUL would truncate the text in rclpy, an
  escape sequence or a bidirectional override would show a reader something else than what
  runs;
- calls and lists nested deeper than :data:`MAX_DEPTH`, or more than :data:`MAX_ITEMS`
  arguments in one call, items in one list or commands separated by ``;`` (checked by the
  parser as it reads, so it stops at the first level or item too many);
- more than :data:`MAX_VIA_POINTS` points in one ``move`` through via points;
- a number beyond :data:`MAX_MAGNITUDE` as written, or a duration outside
  [:data:`MIN_DURATION_S`, :data:`MAX_DURATION_S`] (checked by validation);
- a ``tour(...)`` of more than :data:`MAX_TOUR_POINTS` points (checked by validation, which
  reads the tour file).

With these limits the parser's and the validator's work is bounded: the longest accepted
command compiles in a few milliseconds, and a refusal of any text costs less than that
(the README quotes the measured figures). Pure Python.
"""

from __future__ import annotations

import re
import unicodedata

from uarm_ros.sequencing.errors import CommandError

MAX_CHARS = 4096
"""Characters in one command text (a 250-move script fits)."""
MAX_DEPTH = 32
"""Calls and lists nested inside each other."""
MAX_ITEMS = 256
"""Arguments of one call, items of one list, commands of one text separated by ``;``."""
MAX_MAGNITUDE = 1e6
"""Largest absolute value of a number as written (durations have their own range)."""
MIN_DURATION_S = 1e-3
"""Shortest duration (one plant step at 1 kHz)."""
MAX_DURATION_S = 3600.0
"""Longest duration (an hour)."""
MAX_VIA_POINTS = 64
"""Points of one ``move`` through via points (its target included)."""
MAX_DEFINITION_FILE_CHARS = 65_536
"""Characters in one file of command definitions (each definition's body is a command and
keeps :data:`MAX_CHARS`, and a command expanded from definitions keeps every limit above)."""
MAX_TOUR_POINTS = MAX_ITEMS
"""Points of a tour file that ``tour(...)`` runs (one ptp_xy each, as many as a list holds)."""
MAX_QUEUED = 10_000
"""Commands waiting in the sequencer's queue (one more is rejected: the queue is full)."""
EXCERPT_CHARS = 40
"""Most characters of the user's text an error message quotes."""

_FORBIDDEN = re.compile(
    "[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u00ad\u061c\u180e\u200b-\u200f\u202a-\u202e"
    "\u2028\u2029\u2060-\u2064\u2066-\u206f\ufeff\ufff9-\ufffb]")
"""Control characters (Unicode category Cc but tab, LF, CR) and invisible formatting ones
(zero-width, bidirectional overrides and isolates, the byte order mark) and the Unicode
line and paragraph separators."""


def excerpt(text: str, limit: int = EXCERPT_CHARS) -> str:
    """``text`` as an error message quotes it: at most ``limit`` characters, the rest
    elided with the count of what was left out."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def position(text: str, index: int) -> tuple[int, int]:
    """The 1-based line and column of character ``index`` of ``text``."""
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def describe_character(char: str) -> str:
    """``U+202E (RIGHT-TO-LEFT OVERRIDE)``: how an error names one character."""
    name = unicodedata.name(char, "")
    return f"U+{ord(char):04X}" + (f" ({name})" if name else "")


def check_text(text: str, limit: int = MAX_CHARS, what: str = "the command") -> None:
    """The checks of a whole text before it is parsed: its length (at most ``limit``), then
    its characters. :class:`CommandError` naming the limit (and the position of a
    forbidden character)."""
    if len(text) > limit:
        raise CommandError(f"{what} has {len(text)} characters; the limit is {limit} "
                           f"(it starts {excerpt(text)!r})", 1, 1)
    bad = _FORBIDDEN.search(text)
    if bad is not None:
        line, column = position(text, bad.start())
        raise CommandError(f"character {describe_character(bad.group())} is not allowed: a "
                           "command is plain text, and tab, line feed and carriage return "
                           "are the only control characters it may hold", line, column)
