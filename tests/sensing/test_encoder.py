"""Encoder module (section 4.8.1): 4096 counts/rev, numerical differentiation + low-pass."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uarm_ros.sensing import (
    COUNTS_PER_REV,
    Encoder,
    EncoderConfig,
    EncoderError,
    VelocityEstimator,
    counts_to_rad,
    rad_to_counts,
)

RES = 2 * math.pi / COUNTS_PER_REV


def test_counts_of_known_angles() -> None:
    """HEDS 5540: 1024 counts x 4 decoding = 4096 per revolution (section 4.8.1)."""
    assert COUNTS_PER_REV == 4096
    q = np.array([0.0, math.pi / 2, -math.pi, 2 * math.pi, 4 * math.pi, RES, 0.49 * RES])
    np.testing.assert_array_equal(rad_to_counts(q), [0, 1024, -2048, 4096, 8192, 1, 0])
    np.testing.assert_allclose(counts_to_rad([1024, -4096]), [math.pi / 2, -2 * math.pi])
    assert rad_to_counts(q).dtype == np.int64


@given(st.floats(-50.0, 50.0))
def test_round_trip_is_within_half_a_count(q: float) -> None:
    err = abs(counts_to_rad(rad_to_counts(q)) - q)
    assert err <= RES / 2 * (1 + 1e-9)


def test_other_resolutions() -> None:
    assert rad_to_counts(math.pi, counts_per_rev=1024) == 512
    assert EncoderConfig(counts_per_rev=1024).resolution == pytest.approx(2 * math.pi / 1024)


def discrete_response(w: float, h: float, tau: float) -> complex:
    """Exact frequency response of backward difference then the exact first-order filter
    y_k = y_{k-1} + a (v_k - y_{k-1}), a = 1 - exp(-h/tau), at z = exp(j w h)."""
    a = 1 - math.exp(-h / tau)
    z = cmath.exp(1j * w * h)
    return (1 - 1 / z) / h * a / (1 - (1 - a) / z)


def run_sinusoid(amplitude: float, f: float, cutoff: float, h: float = 1e-3,
                 duration: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    enc = Encoder(1, EncoderConfig(cutoff_hz=cutoff))
    t = np.arange(round(duration / h)) * h
    qd = np.empty_like(t)
    for k, tk in enumerate(t):
        _, v = enc.update(rad_to_counts([amplitude * math.sin(2 * math.pi * f * tk)]), tk)
        qd[k] = v[0]
    return t, qd


@pytest.mark.parametrize("f", [0.5, 1.0, 3.0])
def test_velocity_of_a_quantised_sinusoid_follows_the_filter_response(f: float) -> None:
    """q = 1 rad sin(2 pi f t) read as counts at 1 kHz: after the start-up transient
    (t > 0.5 s = 60 tau) the estimate differs from the exact discrete response by at most
    a * resolution / h -- the bound of quantisation (|e| <= res/2) through difference and
    filter: |(LPF e)_k - (LPF e)_{k-1}| / h = a |e_k - (LPF e)_{k-1}| / h <= a res / h."""
    h, cutoff = 1e-3, 20.0
    tau = 1 / (2 * math.pi * cutoff)
    t, qd = run_sinusoid(1.0, f, cutoff, h)
    w = 2 * math.pi * f
    G = discrete_response(w, h, tau)
    expected = abs(G) * np.sin(w * t + cmath.phase(G))
    a = 1 - math.exp(-h / tau)
    late = t > 0.5
    assert np.abs(qd[late] - expected[late]).max() <= a * RES / h


@pytest.mark.parametrize("f", [0.5, 1.0, 3.0])
def test_gain_and_lag_match_the_continuous_approximation(f: float) -> None:
    """The docstring's rule: gain w / sqrt(1 + (w tau)^2), lag atan(w tau) (the difference's
    half-step cancelled by the filter to first order). A least-squares fit of the estimate
    (quantised input) agrees within 0.1 % and 2e-3 rad (the O((w h)^2) terms are 2e-4 at
    3 Hz)."""
    h, cutoff = 1e-3, 20.0
    tau = 1 / (2 * math.pi * cutoff)
    t, qd = run_sinusoid(1.0, f, cutoff, h, duration=4.0)
    w = 2 * math.pi * f
    late = t > 0.5
    basis = np.stack([np.sin(w * t[late]), np.cos(w * t[late])], axis=1)
    (s, c), *_ = np.linalg.lstsq(basis, qd[late], rcond=None)
    gain, phase = math.hypot(s, c), math.atan2(c, s)  # qd ~ gain sin(w t + phase)
    true_phase = math.pi / 2                          # d/dt sin = cos = sin(. + pi/2)
    assert gain == pytest.approx(w / math.sqrt(1 + (w * tau) ** 2), rel=1e-3)
    assert true_phase - phase == pytest.approx(math.atan(w * tau), abs=2e-3)


def test_first_sample_gives_zero_and_a_ramp_converges_with_uneven_steps() -> None:
    est = VelocityEstimator(2, cutoff_hz=50.0)
    rng = np.random.default_rng(3)
    t, v = 0.0, np.array([0.7, -1.3])
    out = est.update(v * t, t)
    np.testing.assert_array_equal(out, [0.0, 0.0])
    for _ in range(400):
        t += rng.uniform(0.5e-3, 2e-3)
        out = est.update(v * t, t)
    np.testing.assert_allclose(out, v, rtol=1e-9)
    np.testing.assert_allclose(est.qd, v, rtol=1e-9)
    est.reset()
    np.testing.assert_array_equal(est.update([1.0, 1.0], t + 1.0), [0.0, 0.0])


def test_encoder_returns_radians_and_velocity() -> None:
    enc = Encoder(3)
    q, qd = enc.update(np.array([0, 1024, -2048]), 0.0)
    np.testing.assert_allclose(q, [0.0, math.pi / 2, -math.pi])
    np.testing.assert_array_equal(qd, [0.0, 0.0, 0.0])
    q, qd = enc.update(np.array([1, 1024, -2048]), 1e-3)
    alpha = 1 - math.exp(-1e-3 * 2 * math.pi * 20.0)
    np.testing.assert_allclose(qd, [alpha * RES / 1e-3, 0.0, 0.0])
    enc.reset()
    _, qd = enc.update(np.array([5, 5, 5]), 2e-3)
    np.testing.assert_array_equal(qd, [0.0, 0.0, 0.0])


def test_errors_say_what_is_wrong() -> None:
    enc = Encoder(2)
    with pytest.raises(EncoderError, match="counts: expected 2 values, got shape"):
        enc.update(np.array([1, 2, 3]), 0.0)
    with pytest.raises(EncoderError, match="counts: expected integer counts, got dtype float64"):
        enc.update(np.array([1.0, 2.0]), 0.0)
    enc.update(np.array([1, 2]), 0.0)
    with pytest.raises(EncoderError, match="t: 0.0 s is not after the previous sample at 0.0 s"):
        enc.update(np.array([1, 2]), 0.0)
    with pytest.raises(EncoderError, match="q: expected 2 angles"):
        VelocityEstimator(2).update([1.0], 0.0)
    with pytest.raises(EncoderError, match="n: 0; an estimator needs at least one joint"):
        VelocityEstimator(0)
    with pytest.raises(EncoderError, match="cutoff_hz: 0.0; must be a finite number > 0"):
        EncoderConfig(cutoff_hz=0.0)
    with pytest.raises(EncoderError, match="counts_per_rev: 1.5; must be a positive integer"):
        rad_to_counts(1.0, counts_per_rev=1.5)  # type: ignore[arg-type]
    with pytest.raises(EncoderError, match="counts_per_rev: 0; must be a positive integer"):
        counts_to_rad(1, counts_per_rev=0)
