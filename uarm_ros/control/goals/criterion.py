"""The one rest criterion: when a joint is locked, when the arm is at rest, when and how a
goal is judged (its settle window), with one set of defaults.

:class:`RestCriterion` (measured values, SI units)

- ``lock_tol`` (rad) and ``lock_velocity`` (rad/s): a passive joint is locked (and an active
  joint has "reached") at the first cycle its measured error is within ``lock_tol`` and its
  measured speed within ``lock_velocity`` (inf: no bound, as chapter 4).
- ``tol`` (rad, >= ``lock_tol``; None: ``lock_tol``): the band every joint must be in when
  the goal is judged. ``velocity`` (rad/s) and ``hold`` (s): the arm is at rest when every
  measured joint speed has been below ``velocity`` for ``hold`` s. ``resolution`` (rad; with
  encoders one count, 0 for the exact state): a joint hunting between two adjacent counts
  reads about 11 deg/s at every count change (the differentiation) and never passes that
  test; one whose every measured angle stayed within ``resolution`` from the judgement's
  start to the rest timeout has not moved by what the encoder can tell: at rest then.
- ``settle`` (s): a point-to-point goal is judged this long after every joint reached
  (Appendix B's simulator runs 0.3 s more). ``lock_timeout`` (s): a plan step's follow goal
  locks a passive joint where it is this long after its reference ended;
  ``move_lock_timeout`` (s): the same for any other follow goal (a ``move``: its target is
  the user's). ``rest_timeout`` (s): how long a goal waits for rest once it is judged.
- ``strict`` (the point-to-point goal's judgement): True, a joint outside its band at the
  end of the settle window settles the goal outside at once (Appendix B: the tables print the
  errors at that instant); False, the joint still controlled there has until
  ``rest_timeout`` to come back into its band, and the goal settles outside only if it has
  not. On a plant with dry friction an active joint that passed its set-point at speed (it
  "reached" on the way) can stop a count past it; the breakaway integral
  (:mod:`uarm_ros.control.breakaway`) brings it back, but needs a window (0.25 s) to see it
  still and more to ramp its torque past the friction: longer than the 0.3 s window. A braked
  joint outside its band cannot come back and settles the goal outside as soon as the arm
  rests.

Defaults (:meth:`RestCriterion.for_sensor`, the only place they depend on the plant and
the sensor):

- the text's ideal simulator read exactly: ``lock_tol = tol = 0.02 deg``, the criterion the
  steady-state errors of Tables 4.5-4.14 are consistent with
  (docs/errata.md#lock-criterion), ``hold`` 20 ms;
- with 4096-count encoders: ``lock_tol`` half a count (0.044 deg: a target between two
  counts is read within half a count at the nearest one; the controller node's lock
  criterion), ``tol`` one count (an angle between two counts is read up to a count low),
  ``hold`` 0.1 s: a joint creeping at v changes count only every count / v s and the 20 Hz
  filter's reading decays below ``velocity`` about 19 ms after each count, so a 0.1 s hold
  calls no joint faster than 0.74 deg/s at rest (a 20 ms hold would call a 2 deg/s creep at
  rest); ``resolution`` one count;
- read exactly on a plant with dry friction: ``lock_tol = tol`` one count (0.088 deg): the
  VSC's boundary layer stops a passive joint against the friction within a count, not within
  0.02 deg nor reliably within half a count (section 5.3's plan on the "uarm" plant locks
  its joints only after the lock timeout at half a count, and drifts 2.7 deg off its
  surfaces instead of 0.65).
- ``strict`` only on the text's frictionless simulator read exactly: with encoders or dry
  friction a joint that stopped a count outside its band is brought back, not judged at
  once (a real-time run on the graph under load ended "settled outside" 1.1 counts out,
  with the breakaway integral about to act).
- ``velocity`` 1 deg/s everywhere: five times the VSC's sliding-mode speed Gamma * 0.02 deg
  = 0.2 deg/s at the edge of the tables' band (so it never delays their runs), above what
  an encoder reads between counts (0), and the value the controller node has always used.
- ``settle`` 0.3 s (Appendix B), ``lock_timeout`` 0.5 s, ``move_lock_timeout`` 2 s,
  ``rest_timeout`` 2 s. The two lock timeouts differ because what waiting costs differs:
  while a passive joint stays unlocked the active joints keep moving to drive it, off the
  planned surfaces of a plan's next steps (section 5.3's plan on the "uarm" plant drifted
  5.2 deg off them with 2 s instead of 2.7 deg with 0.5 s; the plan's final check and its
  re-plans take up a step's error), while a ``move`` has nothing after it to protect and
  its joint's error is the command's. On the "uarm" plant a passive joint moved through via
  points stops a count or two short against its dry friction; the breakaway integral needs
  0.25 s to see it still and some more to push it past the friction
  (``move(2, [60, 10], [1.5s, 3s])`` from zero: locked 0.71 s after its reference ended,
  braked 2.2 counts short by a 0.5 s timeout).

:class:`Settle` is the one judgement of a goal whose motion is over (module docstring of
:mod:`uarm_ros.control.goals`): succeeded when every judged joint is within ``tol`` and the
arm at rest; settled outside when a joint is outside its band when judged (a
point-to-point goal, at the end of its settle window) or still outside at the rest
timeout (a follow goal); failed "not at rest" when it is within its band but still moving at
the rest timeout.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from uarm_ros.control.goals.events import Failure, GoalState

Array = NDArray[np.float64]

DEFAULT_LOCK_TOL = math.radians(0.02)
"""0.02 deg in rad: the lock criterion the tables of chapter 4 are consistent with."""
REST_VELOCITY = math.radians(1.0)
"""1 deg/s in rad/s: the one rest velocity (module docstring)."""
ENCODER_COUNTS = 4096
"""The UARM's encoders: 1024 lines, x4 decoding (section 4.8.1)."""


@dataclass(frozen=True)
class RestCriterion:
    """When a joint is locked, when the arm is at rest, when a goal is judged (module
    docstring); the defaults are the text's ideal simulator's."""

    lock_tol: float = DEFAULT_LOCK_TOL
    lock_velocity: float = math.inf
    tol: float | None = None
    velocity: float = REST_VELOCITY
    hold: float = 0.02
    resolution: float = 0.0
    settle: float = 0.3
    lock_timeout: float = 0.5
    move_lock_timeout: float = 2.0
    rest_timeout: float = 2.0
    strict: bool = True

    def __post_init__(self) -> None:
        for name in ("lock_tol", "velocity", "lock_timeout", "move_lock_timeout",
                     "rest_timeout"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"rest criterion {name}: {v!r}; must be a finite number > 0")
        for name in ("hold", "settle", "resolution"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"rest criterion {name}: {v!r}; must be a finite number >= 0")
        if not isinstance(self.strict, bool):
            raise ValueError(f"rest criterion strict: {self.strict!r}; must be True or False")
        if not self.lock_velocity > 0:
            raise ValueError(f"rest criterion lock_velocity: {self.lock_velocity!r} rad/s; "
                             "must be > 0 (inf for no bound)")
        if self.tol is not None and not (math.isfinite(self.tol) and self.tol >= self.lock_tol):
            raise ValueError(f"rest criterion tol: {self.tol!r} rad; must be a finite number >= "
                             f"lock_tol ({self.lock_tol!r} rad): a joint locked at the edge of "
                             "its lock band would be judged outside its band")

    @property
    def band(self) -> float:
        """The band (rad) a joint must be in when the goal is judged."""
        return self.lock_tol if self.tol is None else self.tol

    def locks(self, error: float, speed: float) -> bool:
        """The lock (and reach) criterion: |q^d - q| <= lock_tol and |qd| <= lock_velocity."""
        return abs(error) <= self.lock_tol and abs(speed) <= self.lock_velocity

    def replace(self, **changes: Any) -> RestCriterion:
        return dataclasses.replace(self, **changes)

    @classmethod
    def for_sensor(cls, sensor: Literal["true", "encoder"] = "true", *,
                   counts_per_rev: int = ENCODER_COUNTS,
                   dry_friction: bool = False) -> RestCriterion:
        """The defaults for what the controller reads (module docstring): ``sensor`` "true"
        (the simulator's state) or "encoder" (``counts_per_rev`` counts), on a plant with
        or without dry friction."""
        if sensor not in ("true", "encoder"):
            raise ValueError(f"sensor: {sensor!r}; allowed: 'true' or 'encoder'")
        if not (isinstance(counts_per_rev, int) and counts_per_rev > 0):
            raise ValueError(f"counts_per_rev: {counts_per_rev!r}; must be an integer > 0")
        count = 2.0 * math.pi / counts_per_rev
        if sensor == "encoder":
            return cls(lock_tol=count / 2, tol=count, hold=0.1, resolution=count, strict=False)
        if dry_friction:
            return cls(lock_tol=count, tol=count, strict=False)
        return cls()


class Settle:
    """The judgement of a goal whose motion is over (module docstring): from ``t_from`` on,
    :meth:`update` every cycle with the judged joints' errors, every joint's angle and speed;
    ``strict``: a joint outside its band at the first judged cycle settles the goal outside
    at once (a point-to-point goal at the end of its settle window), else only a joint still
    outside at the rest timeout does (a follow goal, whose hold drives it there)."""

    def __init__(self, criterion: RestCriterion, t_from: float, *, strict: bool) -> None:
        self.criterion = criterion
        self.t_from = t_from
        self.deadline = t_from + criterion.rest_timeout
        self.strict = strict
        self._rest_since: float | None = None
        self._lo: Array | None = None           # the angles' range since t_from
        self._hi: Array | None = None
        self.hunting = False                    # judged at rest by its angles, not its speeds
        self.outside: list[int] = []          # positions (in the judged errors) outside
        self.came_back: list[int] = []        # outside when first judged, within at the verdict
        self._first_outside: list[int] | None = None
        self.first_judged: float | None = None

    def watch(self, t: float, qd: Array) -> None:
        """Track rest by the speeds (every cycle, also before the judgement begins)."""
        if float(np.max(np.abs(qd))) <= self.criterion.velocity:
            if self._rest_since is None:
                self._rest_since = t
        else:
            self._rest_since = None

    def _still(self, q: Array) -> bool:
        """Every angle within ``resolution`` since the judgement began."""
        if self._lo is None or self._hi is None:
            self._lo, self._hi = q.copy(), q.copy()
        else:
            np.minimum(self._lo, q, out=self._lo)
            np.maximum(self._hi, q, out=self._hi)
        return float(np.max(self._hi - self._lo)) <= self.criterion.resolution + 1e-12

    def update(self, t: float, errors: Sequence[float], q: Array, qd: Array,
               fixed: Sequence[int] = ()) -> tuple[GoalState, Failure | None] | None:
        """The verdict at this cycle, or None to go on (and before ``t_from``). ``errors``:
        q^d - q of the judged joints; ``q``, ``qd``: every joint's measured angle and speed;
        ``fixed``: positions among the judged joints that cannot move any more (braked):
        outside their band, they settle the goal outside as soon as it rests."""
        self.watch(t, qd)
        if t < self.t_from - 1e-12:
            return None
        still = self._still(q)
        band = self.criterion.band
        self.outside = [i for i, e in enumerate(errors) if abs(e) > band]
        if self._first_outside is None:
            self._first_outside, self.first_judged = list(self.outside), t
        self.came_back = [i for i in self._first_outside if i not in self.outside]
        late = t >= self.deadline - 1e-12
        if self.outside and (self.strict or late):
            return GoalState.SETTLED_OUTSIDE, None
        rested = self._rest_since is not None and \
            t - self._rest_since >= self.criterion.hold - 1e-12
        if rested and not self.outside:
            return GoalState.SUCCEEDED, None
        if rested and all(i in fixed for i in self.outside):
            return GoalState.SETTLED_OUTSIDE, None
        if late:
            if still and self.criterion.resolution > 0:
                self.hunting = True
                return GoalState.SUCCEEDED, None
            return GoalState.FAILED, Failure.NOT_AT_REST
        return None

    @property
    def rest_since(self) -> float | None:
        """Since when every speed has been below the rest velocity (None: not now)."""
        return self._rest_since


def hunting_note(settle: Settle | None, qd: Array) -> str:
    """What a success at rest by its angles (not its speeds) adds to its message."""
    if settle is None or not settle.hunting:
        return ""
    return (f" within one encoder count (its speed estimate hunted between two counts, "
            f"largest {math.degrees(float(np.max(np.abs(qd)))):.3f} deg/s)")
