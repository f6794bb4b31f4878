"""Deleter: drops tracks no longer worth keeping, with the reason."""

from __future__ import annotations

from guardian.config import TrackingConfig
from guardian.tracking.initiator import Initiator
from guardian.tracking.track import Track


class Deleter:
    def __init__(self, config: TrackingConfig, initiator: Initiator):
        self.deletion_time_s = config.deletion_time_s
        self.max_sigma_m = config.max_position_sigma_m
        self.tentative_max_age_s = config.tentative_max_age_s
        self.initiator = initiator

    def reason(self, track: Track, t: float) -> str | None:
        """Why the track should go at ``t``: stale, uncertain, or unconfirmable; None to keep it.

        Unconfirmable: M hits can no longer come within N chances, or (anonymous tracks) not
        confirmed within tentative_max_age_s.
        """
        if t - track.last_update_t > self.deletion_time_s:
            return "stale"
        if track.position_sigma_m > self.max_sigma_m:
            return "covariance"
        if self.initiator.hopeless(track):
            return "unconfirmed"
        if not track.confirmed and not track.identified and t - track.created_t > self.tentative_max_age_s:
            return "unconfirmed"
        return None

    def delete(self, tracks: dict[str, Track], t: float) -> list[tuple[str, str]]:
        """Remove from ``tracks`` every track with a reason to go; returns (track id, reason) pairs."""
        gone = [(track_id, why) for track_id, track in tracks.items() if (why := self.reason(track, t))]
        for track_id, _ in gone:
            del tracks[track_id]
        return gone
