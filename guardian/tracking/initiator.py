"""Initiator: starts tentative tracks and confirms them after M hits in their first N chances."""

from __future__ import annotations

import numpy as np

from guardian.config import TrackingConfig
from guardian.tracking.motion import ConstantVelocity, TrackFilter
from guardian.tracking.track import Status, Track


class Initiator:
    def __init__(self, config: TrackingConfig, model: ConstantVelocity):
        self.config = config
        self.model = model

    def initiate(
        self, track_id: str, identified: bool, source: str, t: float, z: np.ndarray, r: np.ndarray,
        velocity: tuple[float, float, float] | None = None,
    ) -> Track:
        """A tentative track at a first detection (velocity 0 unless the source reported one)."""
        flt = TrackFilter(self.config, self.model, z, velocity or (0.0, 0.0, 0.0), r)
        track = Track(track_id, identified, source, flt, t, t, created_t=t)
        if self.config.confirm_m <= 1:
            track.status = Status.CONFIRMED
        return track

    def score(self, track: Track, hit: bool) -> bool:
        """Count one chance (a hit or a miss); True when this confirms the track."""
        if track.confirmed:
            return False
        track.chances += 1
        track.hits += hit
        if track.hits >= self.config.confirm_m and track.chances <= self.config.confirm_n:
            track.status = Status.CONFIRMED
            return True
        return False

    def hopeless(self, track: Track) -> bool:
        """A tentative track that can no longer reach M hits within N chances."""
        config = self.config
        return not track.confirmed and config.confirm_m - track.hits > config.confirm_n - track.chances
