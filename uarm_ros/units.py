"""The one place where user-facing degrees become radians and back."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray


def deg_to_rad(values: float | Iterable[float]) -> NDArray[np.float64]:
    """Degrees (user edge) to radians (inside), always as a float array."""
    return np.deg2rad(np.asarray(values, dtype=float))


def rad_to_deg(values: float | Iterable[float]) -> NDArray[np.float64]:
    """Radians (inside) to degrees (user edge), always as a float array."""
    return np.rad2deg(np.asarray(values, dtype=float))


def parse_degrees(text: str, n: int | None = None, what: str = "angles") -> NDArray[np.float64]:
    """Parse ``"90,90,-45"`` (degrees) into radians; ``n`` checks the count."""
    try:
        values = [float(part) for part in text.split(",") if part.strip() != ""]
    except ValueError as exc:
        raise ValueError(f"{what}: {text!r} is not a comma-separated list of degrees") from exc
    if n is not None and len(values) != n:
        raise ValueError(f"{what}: expected {n} values in degrees, got {len(values)} in {text!r}")
    return deg_to_rad(values)


def parse_joint_list(text: str | Sequence[int], n: int, what: str = "joints") -> tuple[int, ...]:
    """Parse 1-based joint numbers (``"1,3"``) into sorted 0-based indices."""
    if isinstance(text, str):
        try:
            numbers = [int(part) for part in text.split(",") if part.strip() != ""]
        except ValueError as exc:
            raise ValueError(f"{what}: {text!r} is not a comma-separated list of joint numbers") from exc
    else:
        numbers = [int(j) for j in text]
    for j in numbers:
        if not 1 <= j <= n:
            raise ValueError(f"{what}: joint {j} does not exist; joints are numbered 1..{n}")
    if len(set(numbers)) != len(numbers):
        raise ValueError(f"{what}: joint listed twice in {list(numbers)}")
    return tuple(sorted(j - 1 for j in numbers))
