"""What goals report: their state, why they failed, their events and their result.

One vocabulary for every driver (the simulation loop, plan execution, the controller node):

- :class:`GoalState`: ``running`` until one verdict -- ``succeeded`` (every joint within its
  band *and at rest* when judged), ``settled_outside`` (it reached, then left its band: judged
  outside at the end of its settle window), ``failed`` (a :class:`Failure` says why) or
  ``rejected`` (refused before anything moved: no torque was ever applied).
- :class:`Failure`: why a goal failed, and what the arm is left in (:attr:`Failure.safe`):
  an uncontrollable situation (power cut, stale sensor, refused motion, the plant stopped)
  goes to the zero-torque safe state (every brake engaged); any other failure (stall,
  timeout, slip, not at rest, cancelled, replaced) holds the arm where it is (passive joints
  braked, active joints held by the A motion, not coasting).
- :class:`GoalEvent`: one event (a phase, a lock, a slip, a verdict), with a message a user
  reads; joints 1-based in events and messages.
- :class:`GoalResult`: the verdict with its reach times and targets; :class:`FinalErrors`
  the final errors as the controller measured them, in encoder counts, and from the
  simulator's true state where there is one.

SI units and radians; joints 0-based inside, 1-based in everything a user reads.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike


class GoalState(StrEnum):
    """Where a goal is (module docstring)."""

    IDLE = "idle"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    SETTLED_OUTSIDE = "settled_outside"
    FAILED = "failed"
    REJECTED = "rejected"

    @property
    def terminal(self) -> bool:
        return self not in (GoalState.IDLE, GoalState.RUNNING)


class Failure(StrEnum):
    """Why a goal failed or was rejected (module docstring)."""

    REFUSED = "refused"            # a motion could not be computed or controlled
    POWER_CUT = "power_cut"        # an active joint left its power range: the motor is off
    STALE = "stale"                # the measured state is too old to control on
    LATE = "late"                  # the controller itself did not run for too long
    PLANT = "plant"                # the simulated plant stopped (diverged)
    TIMEOUT = "timeout"            # not every joint reached in time (a stall)
    NOT_AT_REST = "not_at_rest"    # within its band, but still moving when the time was up
    SLIP = "slip"                  # a brake slipped (with on_slip = fail)
    TRAJECTORY = "trajectory"      # the reference it follows was refused, replaced or lost
    CANCELLED = "cancelled"        # cancelled or aborted by the user
    REPLACED = "replaced"          # another goal replaced it

    @property
    def safe(self) -> bool:
        """True: the arm goes to the zero-torque safe state; False: it is held where it is."""
        return self in (Failure.REFUSED, Failure.POWER_CUT, Failure.STALE, Failure.PLANT)


class EventKind(StrEnum):
    START = "start"                    # a goal started; its message says what it does
    PHASE_START = "phase_start"        # a motion (phase, step) begins
    PHASE_END = "phase_end"            # its passive joints are all locked
    LOCK = "lock"                      # a passive joint reached its target: brake engaged
    LOCK_TIMEOUT = "lock_timeout"      # ... did not in time: locked where it is
    REACHED = "reached"                # an active joint reached its set-point (A phase)
    DONE = "done"                      # every joint has reached; the settle window begins
    SLIP = "slip"                      # an engaged brake's joint moved
    REFUSED = "refused"                # a motion could not be computed or controlled
    ABORTED = "aborted"                # stopped from outside (fault, cancel, replace)
    STALE = "stale"                    # the measured state is too old: holding on the brakes
    FRESH = "fresh"                    # fresh measurements again: holding where it is
    SUCCEEDED = "succeeded"            # the verdicts, one per goal
    SETTLED_OUTSIDE = "settled_outside"
    FAILED = "failed"
    REJECTED = "rejected"


@dataclass(frozen=True)
class GoalEvent:
    """One event: ``t`` (s, the driver's clock), ``phase`` (0-based index of the goal's
    phase or step), ``joint`` (1-based or None), ``value`` (LOCK/REACHED: the error q^d - q
    in rad; SLIP: the displacement in rad; else nan) and a message a user can read."""

    kind: EventKind
    t: float
    phase: int
    joint: int | None
    value: float
    message: str

    def __str__(self) -> str:
        return f"t={self.t:.4f} s phase {self.phase + 1}: {self.message}"


class GoalRejected(ValueError):
    """A goal refused before anything moved (its initialise raised): no torque was applied."""


@dataclass(frozen=True)
class FinalErrors:
    """q^d - q per joint (1-based keys) when a goal ended: ``measured`` (rad) as the
    controller read it, ``counts`` the same in encoder counts (None without an encoder
    resolution), ``true`` (rad) from the simulator's true state (None: not available, as on
    the real arm)."""

    measured: dict[int, float]
    counts: dict[int, float] | None
    true: dict[int, float] | None

    @classmethod
    def of(cls, targets: Mapping[int, float], q_measured: ArrayLike,
           q_true: ArrayLike | None = None, counts_per_rev: int | None = None,
           q_encoder: ArrayLike | None = None) -> FinalErrors:
        """From the 0-based ``targets`` {joint: rad} and the measured angles; ``counts``
        from the encoder's reading ``q_encoder`` (default: the measured angles, which are
        the encoder's on the arm) at ``counts_per_rev``; ``true`` from ``q_true``."""
        qm = np.asarray(q_measured, dtype=float)
        meas = {j + 1: float(v - qm[j]) for j, v in sorted(targets.items())}
        counts = None
        if counts_per_rev:
            qe = qm if q_encoder is None else np.asarray(q_encoder, dtype=float)
            per = counts_per_rev / (2.0 * math.pi)
            counts = {j + 1: round(float(v - qe[j]) * per, 3) for j, v in sorted(targets.items())}
        true = None
        if q_true is not None:
            qt = np.asarray(q_true, dtype=float)
            true = {j + 1: float(v - qt[j]) for j, v in sorted(targets.items())}
        return cls(meas, counts, true)

    def describe(self) -> str:
        """``{1: +0.0010, 2: +0.0198} deg measured ({1: +0.01, 2: +0.23} counts), true
        {...} deg`` (or ``true state not available``)."""
        text = f"{errors_deg(self.measured)} measured"
        if self.counts is not None:
            text += " (" + "{" + ", ".join(f"{j}: {c:+.2f}" for j, c in self.counts.items()) \
                + "} counts)"
        text += f", true {errors_deg(self.true)}" if self.true is not None else \
            ", true state not available"
        return text


@dataclass(frozen=True)
class GoalResult:
    """How a goal ended: ``state`` (terminal), ``failure`` (FAILED/REJECTED: why), the
    verdict's ``message``, ``t_start``/``t_end`` (s), ``reach_times`` (1-based joint -> s
    after the goal's start at which it reached its set-point), ``targets`` (0-based joint ->
    rad: what its final errors are measured against), ``slipped`` (1-based joints whose
    brake slipped) and ``q_end`` (the measured configuration at the end: where it stopped)."""

    state: GoalState
    failure: Failure | None
    message: str
    t_start: float
    t_end: float
    reach_times: dict[int, float] = field(default_factory=dict)
    targets: dict[int, float] = field(default_factory=dict)
    slipped: tuple[int, ...] = ()
    q_end: tuple[float, ...] = ()

    @property
    def succeeded(self) -> bool:
        return self.state is GoalState.SUCCEEDED


def errors_deg(errors: Mapping[int, float] | None) -> str:
    """``{1: +0.0010, 2: -0.0200} deg`` from 1-based joint -> rad."""
    if errors is None:
        return "not available"
    return "{" + ", ".join(f"{j}: {math.degrees(e):+.4f}" for j, e in sorted(errors.items())) \
        + "} deg"


def angles_deg(q: ArrayLike) -> str:
    """``[90.000, -12.500] deg`` from rad."""
    return "[" + ", ".join(f"{math.degrees(v):.3f}" for v in np.atleast_1d(
        np.asarray(q, dtype=float))) + "] deg"
