"""Reading the project's YAML files (arms, plant, gains, obstacles, parameter files) with
errors naming the file: one line each, saying where and what is wrong."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: where (1-based line and column) and what."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = " ".join(x for x in (exc.problem, f"({exc.context})" if exc.context else "") if x)
        return f"{where}: {what or 'syntax error'}"
    return f": {' '.join(str(exc).split())}"


def read_yaml(path: str | Path, error: type[Exception], what: str) -> Any:
    """The parsed content of ``path``; ``error(message)`` naming the file if it cannot be
    read (``what`` says which kind of file, e.g. "arm file"), is not UTF-8 text or is not
    valid YAML."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{p}: the {what} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at "
                    f"offset {exc.start}); save it as UTF-8") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{p}: not valid YAML{_yaml_problem(exc)}") from None
