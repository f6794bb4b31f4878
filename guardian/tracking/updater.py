"""Updater: folds an admitted measurement into a track's filter."""

from __future__ import annotations

import numpy as np

from guardian.tracking.track import Track


class Updater:
    def update(self, track: Track, z: np.ndarray, r: np.ndarray, distance2: float) -> None:
        """Kalman update at the track's time; ``distance2`` (the gate's NIS) drives adaptive noise."""
        track.filter.update(z, r, distance2)
        track.last_update_t = track.t
