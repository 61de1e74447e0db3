"""Reading the project's YAML files (arms, plant, gains, obstacles) with errors naming the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml(path: str | Path, error: type[Exception], what: str) -> Any:
    """The parsed content of ``path``; ``error(message)`` naming the file if it cannot be
    read (``what`` says which kind of file, e.g. "arm file") or is not valid YAML."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror})") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{p}: not valid YAML: {exc}") from exc
