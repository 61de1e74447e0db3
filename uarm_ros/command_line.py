"""The argument parser every ``python -m uarm_ros.*`` command line uses.

argparse reads an argument that starts with ``-`` as an option unless it is one plain
negative number (``-90``, ``-0.5``), so ``--from -90,0``, ``--points "-0.3,0.3;-0.6,0.3"``
and ``--timeout -1e-3`` fail with "expected one argument" unless written with ``=``.
:class:`CommandLineParser` reads every argument that starts with a minus sign followed by
a digit or a point (a number, a list of numbers) as a value; ``--name=value`` keeps
working. No option of the project's CLIs looks like a number, so nothing is lost.
Sub-commands (``add_subparsers``) get the same parser class.
"""

from __future__ import annotations

import argparse
import re
from typing import Any

_NUMBER = re.compile(r"-\.?\d")
"""The start of a negative number or of a list of numbers: ``-9``, ``-.5``, ``-0.3,0.3;...``."""


class _Formatter(argparse.HelpFormatter):
    """Help texts of one paragraph are wrapped; texts of several lines are kept as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text.strip():
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class CommandLineParser(argparse.ArgumentParser):
    """:class:`argparse.ArgumentParser` that takes negative numbers and lists of numbers
    as option values (``--from -90,0``), as it takes positive ones; a description or epilog
    of several lines (an example, a table) is printed as written."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def _parse_optional(self, arg_string: str) -> Any:
        if _NUMBER.match(arg_string) and not self._has_negative_number_optionals:
            return None                                  # a value, not an option
        return super()._parse_optional(arg_string)
