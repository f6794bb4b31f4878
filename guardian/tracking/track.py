"""A track: one threat's filter plus the bookkeeping the roles read and write."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from guardian.events import Vec3
from guardian.tracking.motion import TrackFilter, inverse_3x3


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

    # The state read as Python floats (tolist) rather than numpy scalars: the same IEEE arithmetic,
    # without numpy's per-scalar cost, several times per track and decision.

    def position_at(self, t: float) -> Vec3:
        """Constant-velocity extrapolation to ``t``; the filter is not touched."""
        n, e, d, vn, ve, vd = self.filter.x.tolist()
        dt = t - self.t
        return (n + vn * dt, e + ve * dt, d + vd * dt)

    @property
    def velocity(self) -> Vec3:
        _, _, _, vn, ve, vd = self.filter.x.tolist()
        return (vn, ve, vd)

    def height_m(self) -> float:
        """Height above home at the filter's time (NED: minus the down coordinate)."""
        return -float(self.filter.x[2])

    def velocity_nis(self) -> float:
        """v' P_v^-1 v: how far the velocity estimate is from zero in its own uncertainty (chi-square,
        3 dof, for a still target)."""
        velocity = self.filter.x[3:]
        return float(velocity @ inverse_3x3(self.filter.P[3:, 3:]) @ velocity)

    @property
    def position_sigma_m(self) -> float:
        """The largest position standard deviation along an axis."""
        pn, pe, pd = self.filter.P.diagonal()[:3].tolist()
        return max(pn, pe, pd) ** 0.5
