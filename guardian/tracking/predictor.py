"""Predictor: moves a track's estimate forward to a time (constant velocity)."""

from __future__ import annotations

from guardian.tracking.track import Track


class Predictor:
    def predict(self, track: Track, t: float) -> None:
        """Advance the filter to ``t``. Callers never ask for a time before the track's own."""
        dt = t - track.t
        if dt < 0.0:
            raise ValueError(f"track {track.track_id} is at t = {track.t}, cannot predict back to {t}")
        if dt > 0.0:
            track.filter.predict(dt)
            track.t = t
