"""What the rover's sensors report of the drone: truth, or truth with noise and losses.

Default off (the paper read exact positions from Gazebo). Randomness comes
from the generator passed in.
"""

from __future__ import annotations

import numpy as np

from sim.config import SensingConfig

Vec3 = tuple[float, float, float]


def threat_reading(
    truth: Vec3, t: float, first_reading_s: float, config: SensingConfig, rng: np.random.Generator
) -> Vec3 | None:
    """The drone's position as sensed at ``t``, or None when there is no reading."""
    if t < first_reading_s:
        return None
    if config.dropout and rng.random() < config.dropout:
        return None
    sigma = config.position_sigma_m
    if not sigma:
        return truth
    noise = rng.normal(0.0, sigma, 3)
    return (truth[0] + float(noise[0]), truth[1] + float(noise[1]), truth[2] + float(noise[2]))
