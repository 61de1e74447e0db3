"""Control objects as a user's package would write them, for the library's tests (found
through the entry points the tests hand to the library)."""

from __future__ import annotations

from importlib import metadata

import numpy as np

from uarm_ros.control.library import GROUPS, Param


class ZeroLaw:
    """u = qdd_d + kd (qd_d - qd) + kp (q_d - q): a PD law (kp 1/s^2, kd 1/s)."""

    PARAMS = (Param("kp", 4.0, "1/s^2", lo=0.0, hi=1e4, doc="position gain"),
              Param("kd", 0.0, "1/s", lo=0.0, hi=1e3, doc="velocity gain"))

    def __init__(self, n: int, kp: np.ndarray, kd: np.ndarray) -> None:
        self.n, self.kp, self.kd, self.surface, self.updates = n, kp, kd, None, 0

    def update(self, t, q_c, qd_c, ref):
        self.updates += 1
        return ref.qdd + self.kd * (ref.qd - qd_c) + self.kp * (ref.q - q_c)

    def reset(self) -> None:
        self.updates = 0


class BuildFails(ZeroLaw):
    """Raises when built."""

    def __init__(self, n: int, kp: np.ndarray, kd: np.ndarray) -> None:
        raise RuntimeError("no hardware for this law")


class UpdateFails(ZeroLaw):
    """Raises in its first update."""

    def update(self, t, q_c, qd_c, ref):
        raise ZeroDivisionError("division by zero in the law")


class Scale:
    """tau_a times factor (a chain element)."""

    PARAMS = (Param("factor", 0.5, "", lo=0.0, hi=1.0, per_coordinate=False),)

    def __init__(self, n: int, factor: float) -> None:
        self.factor = factor

    def update(self, t, tau_a):
        return tau_a * self.factor

    def reset(self) -> None:
        pass


class ElementFails(Scale):
    """Raises in its first update."""

    def update(self, t, tau_a):
        raise ValueError("filter state corrupt")


class NotALaw:
    """Built, but has no update."""

    PARAMS = ()

    def __init__(self, n: int) -> None:
        self.n = n


class Offset:
    """The first point plus ``offset`` (rad) until the end, then the last point."""

    PARAMS = (Param("offset", 0.1, "rad", lo=-1.0, hi=1.0, per_coordinate=False),)

    def __init__(self, times, points, offset: float) -> None:
        from uarm_ros.control.trajectories import Reference
        p = np.asarray(points, dtype=float)
        self.dim, self.t_start, self.t_end = p.shape[1], float(times[0]), float(times[-1])
        z = np.zeros(self.dim)
        self._move = Reference(p[0] + offset, z, z)
        self._end = Reference(p[-1], z, z)

    def sample(self, t):
        return self._move if t < self.t_end else self._end


_POINTS = {
    "control_laws": {"zero": "ZeroLaw", "build_fails": "BuildFails", "update_fails": "UpdateFails",
                     "not_a_law": "NotALaw", "missing": "NoSuchClass"},
    "chain": {"scale": "Scale", "element_fails": "ElementFails"},
    "trajectories": {"offset": "Offset"},
}


def entry_points(group: str) -> list[metadata.EntryPoint]:
    """The entry points a package of these classes would declare."""
    kind = next(k for k, g in GROUPS.items() if g == group)
    return [metadata.EntryPoint(name, f"tests.control.plugins:{cls}", group)
            for name, cls in _POINTS.get(kind, {}).items()]
