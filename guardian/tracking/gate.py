"""Gate: is a measurement plausibly from this track? Squared Mahalanobis distance of the innovation.

d^2 = y' S^-1 y with y = z - H x and S = H P H' + R from the track's filterpy
state; for the true target it is chi-square distributed with 3 degrees of
freedom, so ``gate_chi2`` = 16.27 lets through all but 0.1 % of true detections.
"""

from __future__ import annotations

import numpy as np

from guardian.tracking.track import Track


class Gate:
    def __init__(self, threshold: float):
        self.threshold = threshold

    def distance2(self, track: Track, z: np.ndarray, r: np.ndarray) -> float:
        """The squared Mahalanobis distance of ``z`` from the track at its current time."""
        return track.filter.distance2(z, r)

    def admits(self, distance2: float) -> bool:
        return distance2 <= self.threshold
