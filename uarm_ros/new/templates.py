'''The templates of :mod:`uarm_ros.new` (``$name``, ``$Class``, ``$dist``, ``$group``,
``$kind``, ``$select`` are filled in).'''

from __future__ import annotations

from string import Template


def fill(text: str, subs: dict[str, str]) -> str:
    return Template(text).substitute(subs)


PYPROJECT = '''\
[build-system]
requires = ["setuptools>=64"]
build-backend = "setuptools.build_meta"

[project]
name = "$dist"
version = "0.1.0"
description = "$Class: a $kind for uarm_ros's control-object library (section 4.8.2)"
requires-python = ">=3.11"
dependencies = ["numpy"]          # and uarm_ros, installed from its repository

# The two lines that put the object in uarm_ros's library (found by name at run time):
[project.entry-points."$group"]
$name = "$name.object:$Class"

[tool.setuptools]
packages = ["$name"]
'''

README = '''\
# $name

A $kind for uarm_ros, written by `python -m uarm_ros.new $kind $name`.

1. Fill in `$name/object.py` (the class `$Class`: its methods are documented there; declare
   every parameter in `PARAMS` with its unit and range).
2. Install it beside uarm_ros: `pip install -e .` (the entry point in `pyproject.toml` makes
   the library find it by name; restart the graph to see it).
3. Test it: `python -m pytest tests` (it runs in uarm_ros's simulation loop).
4. Select it: `$select`.
'''

INIT = '''\
"""$Class: a $kind for uarm_ros's library (see object.py)."""

from $name.object import $Class

__all__ = ["$Class"]
'''

LAW = '''\
"""$Class: a control law of uarm_ros's library (section 4.8.2), written by
``python -m uarm_ros.new control-law $name``. Fill in :meth:`$Class.update`.

The controller calls the law once per control cycle with the controlled coordinates'
measured state and reference, and applies (4.7): tau_a = Mbar u + bbar, then the chain's
elements (the torque limiter). Joints in rad, rad/s, rad/s^2 (Cartesian coordinates in m).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uarm_ros.control.library import Param
from uarm_ros.control.trajectories import Reference

Array = NDArray[np.float64]


class $Class:
    """u = qdd_d + sat(kd (qd_d - qd) + kp (q_d - q), u_max): a PD outer loop whose
    correction is bounded by u_max (a set-point step then asks no more than u_max of the
    arm, as the VSC's P sat(s/eps) does), to start from."""

    PARAMS = (
        Param("kp", 100.0, "1/s^2", lo=0.0, hi=1e4, doc="position gain"),
        Param("kd", 20.0, "1/s", lo=0.0, hi=1e3, doc="velocity gain"),
        Param("u_max", 20.0, "rad/s^2", lo=0.0, hi=1e4, lo_open=True,
              doc="bound of the correction"),
    )
    """Declared parameters: name, default, unit, inclusive range [lo, hi]. Each takes one
    value or one per controlled coordinate and reaches __init__ as an array of n; a value out
    of range is refused with the range (``controller($name(kp=50))`` sets one)."""

    def __init__(self, n: int, kp: Array, kd: Array, u_max: Array) -> None:
        """A law for ``n`` controlled coordinates (a fresh one for every motion). Raising
        here refuses the law with your message."""
        self.n = n
        self.kp, self.kd, self.u_max = kp, kd, u_max
        self.surface: Array | None = None     # a sliding variable to report (4.39), or None

    def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array:
        """The auxiliary input u (n values, rad/s^2) at ``t`` (s) for the measured ``q_c``
        (rad) and ``qd_c`` (rad/s) and the reference ``ref.q``, ``ref.qd``, ``ref.qdd``.
        Return a new array; never modify the ones given. Raising in the first update
        refuses the law (the running one stays)."""
        correction = self.kd * (ref.qd - qd_c) + self.kp * (ref.q - q_c)
        return ref.qdd + np.clip(correction, -self.u_max, self.u_max)

    def reset(self) -> None:
        """Forget any state (an integrator, a filter): called before each motion."""
'''

LAW_TEST = '''\
"""$Class found by name through uarm_ros's library, then run in the simulation loop: a PTP
of joint 1 to 30 deg on the uarm plant (dry friction, brakes) read through the encoders."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import uarm_ros
from $name.object import $Class
from uarm_msgs_py.mode import ObjectItem
from uarm_ros.control.library import Library
from uarm_ros.model import Arm
from uarm_ros.simulation.run import simulate_ptp

CONFIG = Path(uarm_ros.__file__).resolve().parents[1] / "config"
COUNT = 2 * math.pi / 4096          # one encoder count, rad


def test_the_library_finds_it_by_name():
    assert Library().spec("control_laws", "$name").factory is $Class


def test_it_reaches_a_set_point_in_the_simulation_loop():
    arm = Arm.from_yaml(CONFIG / "arms" / "uarm3.yaml")
    goal = [math.radians(30.0), 0.0, 0.0]
    r = simulate_ptp(arm, "3APP", np.zeros(3), goal, Library().law_source(ObjectItem("$name")),
                     plant="uarm", sensor="encoder", max_time=10.0, record=False)
    assert r.done, r.message
    assert abs(r.q_final[0] - goal[0]) <= 2 * COUNT
'''

ELEMENT = '''\
"""$Class: a chain element of uarm_ros's library (section 4.8.2), applied after the law to
the active joints' torques tau_a (N m), written by
``python -m uarm_ros.new chain-element $name``. Fill in :meth:`$Class.update`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from uarm_ros.control.library import Param

Array = NDArray[np.float64]


class $Class:
    """A first-order low-pass filter of tau_a with time constant ``tau_s`` (s)."""

    PARAMS = (
        Param("tau_s", 0.002, "s", lo=0.0, hi=1.0, doc="time constant (0: no filtering)"),
    )
    """Declared parameters: name, default, unit, inclusive range [lo, hi]; one value or one
    per active joint (arrays of n_a in __init__)."""

    def __init__(self, n: int, tau_s: Array) -> None:
        """An element for ``n`` active joints; raising here refuses it with your message."""
        self.n, self.tau_s = n, tau_s
        self._y: Array | None = None
        self._t = math.nan

    def update(self, t: float, tau_a: Array) -> Array:
        """The torques (N m, n values) to pass on at ``t`` (s) for ``tau_a`` (the law's or
        the previous element's). Return a new array. Raising in the first update refuses
        the element (the running chain stays)."""
        if self._y is None or not t > self._t:
            self._y = np.array(tau_a, dtype=float)
        else:
            a = np.where(self.tau_s > 0, np.exp(-(t - self._t) / np.maximum(self.tau_s, 1e-12)), 0.0)
            self._y = a * self._y + (1.0 - a) * tau_a
        self._t = t
        return self._y.copy()

    def reset(self) -> None:
        """Forget the filter's state: called when the chain is (re)installed."""
        self._y, self._t = None, math.nan
'''

ELEMENT_TEST = '''\
"""$Class found by name through uarm_ros's library, then in the controller's chain in the
simulation loop: a PTP of joint 1 to 30 deg (Table 4.11's VSC) on the uarm plant (dry
friction, brakes) read through the encoders."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import uarm_ros
from $name.object import $Class
from uarm_msgs_py.mode import ObjectItem
from uarm_ros.control.gains import load_gains
from uarm_ros.control.library import Chain, Library
from uarm_ros.model import Arm
from uarm_ros.simulation.run import simulate_ptp

CONFIG = Path(uarm_ros.__file__).resolve().parents[1] / "config"
COUNT = 2 * math.pi / 4096          # one encoder count, rad


def test_the_library_finds_it_by_name():
    assert Library().spec("chain", "$name").factory is $Class


def test_a_ptp_reaches_its_set_point_with_it_in_the_chain():
    arm = Arm.from_yaml(CONFIG / "arms" / "uarm3.yaml")
    items = [ObjectItem("$name"), ObjectItem("torque_limiter")]
    chain = Chain(Library().elements(items, 1), items)
    goal = [math.radians(30.0), 0.0, 0.0]
    r = simulate_ptp(arm, "3APP", np.zeros(3), goal, load_gains(CONFIG / "gains" / "table4_11.yaml"),
                     plant="uarm", sensor="encoder", max_time=10.0, limiter=chain, record=False)
    assert r.done, r.message
    assert abs(r.q_final[0] - goal[0]) <= 2 * COUNT
'''

TRAJECTORY = '''\
"""$Class: a trajectory object of uarm_ros's library (section 4.8.2), written by
``python -m uarm_ros.new trajectory $name``. Fill in :meth:`$Class.sample`.

Coordinates are what the controller controls (joint angles in rad, or Cartesian positions
in m); times in s. Before its start and after its end a trajectory holds its first and
last point with zero velocity and acceleration.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.control.library import Param
from uarm_ros.control.trajectories import Reference

Array = NDArray[np.float64]


class $Class:
    """A cosine blend from the first point to the last, after a ``dwell`` at the first."""

    PARAMS = (
        Param("dwell", 0.0, "s", lo=0.0, hi=60.0, per_coordinate=False,
              doc="time held at the first point before moving"),
    )
    """Declared parameters: name, default, unit, inclusive range [lo, hi] (here one number)."""

    def __init__(self, times: ArrayLike, points: ArrayLike, dwell: float) -> None:
        """Through ``points`` (one row of coordinates per time) at ``times`` (s, increasing).
        Raising here refuses the trajectory with your message."""
        t = np.asarray(times, dtype=float)
        p = np.asarray(points, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise ValueError(f"times: {t.tolist()}; give at least 2, strictly increasing")
        if p.ndim != 2 or p.shape[0] != t.size:
            raise ValueError(f"points: shape {p.shape}; expected ({t.size}, dim)")
        self.dim = p.shape[1]
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self.q0, self.q1 = p[0], p[-1]
        self.move_start = min(self.t_start + dwell, self.t_end)

    def sample(self, t: float) -> Reference:
        """Desired position, velocity and acceleration at ``t`` (s); arrays of ``dim``."""
        span = self.t_end - self.move_start
        if t <= self.move_start or span <= 0:
            z = np.zeros(self.dim)
            return Reference(self.q0.copy() if t <= self.move_start else self.q1.copy(), z, z.copy())
        if t >= self.t_end:
            return Reference(self.q1.copy(), np.zeros(self.dim), np.zeros(self.dim))
        w = math.pi / span
        s = w * (t - self.move_start)
        d = self.q1 - self.q0
        return Reference(self.q0 + d * (1 - math.cos(s)) / 2, d * w * math.sin(s) / 2,
                         d * w * w * math.cos(s) / 2)
'''

TRAJECTORY_TEST = '''\
"""$Class found by name through uarm_ros's library, then followed in the simulation loop:
the 2-link UARM's tip moved 5 cm along x under Cartesian control (section 4.7, Example 4.5's
set-up and VSC gains) on the ideal plant."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import uarm_ros
from $name.object import $Class
from uarm_msgs_py.mode import ObjectItem
from uarm_ros.control import VariableStructureController
from uarm_ros.control.library import Library
from uarm_ros.model import Arm
from uarm_ros.simulation.run import simulate_cartesian

CONFIG = Path(uarm_ros.__file__).resolve().parents[1] / "config"


def test_the_library_finds_it_by_name():
    assert Library().spec("trajectories", "$name").factory is $Class


def test_its_reference_is_followed_in_the_simulation_loop():
    arm = Arm.from_yaml(CONFIG / "arms" / "uarm2.yaml")
    q0 = np.radians([90.0, 90.0])
    x0 = float(arm.tip(q0)[0])
    traj = Library().trajectory(ObjectItem("$name"), [0.0, 1.0], [[x0], [x0 + 0.05]])
    r = simulate_cartesian(arm, "2AP", q0, traj, VariableStructureController(10.0, 20.0, 0.2),
                           duration=1.5)
    assert r.completed, r.error_message
    assert r.max_error() < 1e-3                       # m, along the whole move
    assert abs(r.x[-1, 0] - (x0 + 0.05)) < 1e-3
    assert math.isfinite(r.energy)
'''
