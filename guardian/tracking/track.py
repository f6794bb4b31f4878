"""A track: one threat's filter plus the bookkeeping the roles read and write."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from guardian.events import Vec3
from guardian.tracking.motion import TrackFilter


class Status(StrEnum):
    TENTATIVE = "tentative"  # not yet M hits: invisible to the risk model
    CONFIRMED = "confirmed"


@dataclass(slots=True, eq=False)
class Track:
    track_id: str
    identified: bool  # named by its source (system id, ICAO, Remote ID) rather than associated
    source: str  # the source that started it
    filter: TrackFilter
    t: float  # the time the filter's state is at (last predict or update)
    last_update_t: float
    created_t: float = 0.0
    status: Status = Status.TENTATIVE
    hits: int = 1  # M-of-N: detections taken ...
    chances: int = 1  # ... out of this many scans or messages since it started

    @property
    def confirmed(self) -> bool:
        return self.status is Status.CONFIRMED

    def position_at(self, t: float) -> Vec3:
        """Constant-velocity extrapolation to ``t``; the filter is not touched."""
        x = self.filter.x
        dt = t - self.t
        return (float(x[0] + x[3] * dt), float(x[1] + x[4] * dt), float(x[2] + x[5] * dt))

    @property
    def velocity(self) -> Vec3:
        x = self.filter.x
        return (float(x[3]), float(x[4]), float(x[5]))

    @property
    def position_sigma_m(self) -> float:
        """The largest position standard deviation along an axis."""
        p = self.filter.P
        return float(max(p[0, 0], p[1, 1], p[2, 2])) ** 0.5
