"""Sensing: the encoder module (counts <-> radians, velocity estimate), section 4.8."""

from uarm_ros.sensing.encoder import (
    COUNTS_PER_REV,
    Encoder,
    EncoderConfig,
    EncoderError,
    VelocityEstimator,
    counts_to_rad,
    rad_to_counts,
)

__all__ = [
    "COUNTS_PER_REV", "Encoder", "EncoderConfig", "EncoderError", "VelocityEstimator",
    "counts_to_rad", "rad_to_counts",
]
