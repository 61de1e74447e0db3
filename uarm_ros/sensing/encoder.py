"""Joint encoders: counts <-> radians, and the velocity estimate of section 4.8.1.

The UARM's HEDS 5540 encoders give 1024 counts per revolution, x4 decoded to
4096 (section 4.8.1). Angles are read as integer counts; "the angular velocities
are obtained via numerical differentiation and low-pass filtering" (4.8.1),
which is what :class:`VelocityEstimator` does. This module is the one place
where counts become radians and back (:func:`counts_to_rad`, :func:`rad_to_counts`).

Counts are taken as absolute from q = 0 (the arm homed at power-on); they are
not wrapped, so a joint turning past +-pi keeps counting, as an incremental
encoder does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
Counts = NDArray[np.int64]

COUNTS_PER_REV = 4096
"""HEDS 5540, 1024 counts/rev with x4 decoding (section 4.8.1)."""


class EncoderError(ValueError):
    """An encoder or estimator was given something it cannot use; the message says what."""


def _check_cpr(counts_per_rev: int) -> None:
    if isinstance(counts_per_rev, bool) or int(counts_per_rev) != counts_per_rev \
            or counts_per_rev <= 0:
        raise EncoderError(f"counts_per_rev: {counts_per_rev!r}; must be a positive integer")


def rad_to_counts(q: ArrayLike, counts_per_rev: int = COUNTS_PER_REV) -> Counts:
    """Angles (rad) to the nearest integer count: round(q * cpr / 2 pi)."""
    _check_cpr(counts_per_rev)
    return np.rint(np.asarray(q, dtype=float) * (counts_per_rev / (2.0 * math.pi))).astype(np.int64)


def counts_to_rad(counts: ArrayLike, counts_per_rev: int = COUNTS_PER_REV) -> Array:
    """Integer counts to angles (rad): counts * 2 pi / cpr (within half a count of the truth)."""
    _check_cpr(counts_per_rev)
    return np.asarray(counts, dtype=float) * (2.0 * math.pi / counts_per_rev)


@dataclass(frozen=True)
class EncoderConfig:
    """Encoder decoding and velocity filter parameters.

    ``cutoff_hz`` is the -3 dB frequency of the first-order low-pass filter on the
    differentiated angle. The dissertation does not give it; 20 Hz is our choice:
    at 1 kHz one count per sample is 1.53 rad/s of raw differentiated velocity,
    which a 20 Hz filter (tau = 8 ms) turns into steps of 0.18 rad/s (8.5x less), at a
    phase lag of atan(2 pi f tau) (2.9 deg at 1 Hz).
    """

    counts_per_rev: int = COUNTS_PER_REV
    cutoff_hz: float = 20.0

    def __post_init__(self) -> None:
        _check_cpr(self.counts_per_rev)
        if not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise EncoderError(f"cutoff_hz: {self.cutoff_hz!r}; must be a finite number > 0 (Hz)")

    @property
    def resolution(self) -> float:
        """One count in radians."""
        return 2.0 * math.pi / self.counts_per_rev


class VelocityEstimator:
    """qd from sampled angles: backward difference, then a first-order low-pass filter.

    At each sample k (time t_k), with dt = t_k - t_{k-1} and tau = 1 / (2 pi f_c)::

        v_k  = (q_k - q_{k-1}) / dt                     (numerical differentiation)
        qd_k = qd_{k-1} + (1 - exp(-dt / tau)) (v_k - qd_{k-1})   (low-pass, exact for a
                                                         held input, any dt)

    For a sinusoid of frequency w well below the sample rate the estimate has the
    gain w / sqrt(1 + (w tau)^2) and lags the true velocity by atan(w tau): the half-step
    lag of the backward difference is cancelled, to first order in w dt, by the filter's
    use of the current sample (exactly: atan(w (tau - dt/2)) + w dt / 2 + O((w dt)^2)).
    Quantised input (resolution r) adds at most (1 - exp(-dt/tau)) r / dt of error.
    The first sample gives qd = 0 (no history).
    Sample times must increase strictly.
    """

    def __init__(self, n: int, cutoff_hz: float = EncoderConfig.cutoff_hz) -> None:
        if n < 1:
            raise EncoderError(f"n: {n}; an estimator needs at least one joint")
        EncoderConfig(cutoff_hz=cutoff_hz)  # validates
        self.n = n
        self.cutoff_hz = float(cutoff_hz)
        self._tau = 1.0 / (2.0 * math.pi * self.cutoff_hz)
        self._q_prev = np.zeros(n)
        self._qd = np.zeros(n)
        self._t_prev: float | None = None
        self._dt_cached = -1.0
        self._alpha = 0.0

    def reset(self) -> None:
        """Forget the history: the next sample gives qd = 0."""
        self._t_prev = None
        self._qd = np.zeros(self.n)

    @property
    def qd(self) -> Array:
        """The latest estimate (rad/s)."""
        return self._qd.copy()

    def update(self, q: ArrayLike, t: float) -> Array:
        """Take the angles ``q`` (rad) sampled at time ``t`` (s); return qd (rad/s)."""
        q_ = np.asarray(q, dtype=float)
        if q_.shape != (self.n,):
            raise EncoderError(f"q: expected {self.n} angles, got shape {q_.shape}")
        if self._t_prev is None:
            self._t_prev = float(t)
            self._q_prev = q_.copy()
            self._qd = np.zeros(self.n)
            return self._qd.copy()
        dt = float(t) - self._t_prev
        if not dt > 0:
            raise EncoderError(
                f"t: {t} s is not after the previous sample at {self._t_prev} s;"
                " sample times must increase strictly"
            )
        if dt != self._dt_cached:  # a fixed rate computes exp() once
            self._dt_cached = dt
            self._alpha = -math.expm1(-dt / self._tau)
        v = (q_ - self._q_prev) / dt
        self._qd = self._qd + self._alpha * (v - self._qd)
        self._q_prev = q_.copy()
        self._t_prev = float(t)
        return self._qd.copy()


class Encoder:
    """The encoder module of Figure 4.21: counts in, (q, qd) out."""

    def __init__(self, n: int, config: EncoderConfig | None = None) -> None:
        self.config = config if config is not None else EncoderConfig()
        self.n = n
        self._estimator = VelocityEstimator(n, self.config.cutoff_hz)

    def reset(self) -> None:
        self._estimator.reset()

    def update(self, counts: ArrayLike, t: float) -> tuple[Array, Array]:
        """Counts (integers, one per joint) read at time ``t`` -> (q rad, qd rad/s)."""
        c = np.asarray(counts)
        if c.shape != (self.n,):
            raise EncoderError(f"counts: expected {self.n} values, got shape {c.shape}")
        if not np.issubdtype(c.dtype, np.integer):
            raise EncoderError(f"counts: expected integer counts, got dtype {c.dtype}")
        q = counts_to_rad(c, self.config.counts_per_rev)
        return q, self._estimator.update(q, t)
