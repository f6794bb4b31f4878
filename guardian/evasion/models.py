"""The motion models evade predicts with: a rover that turns in place and then drives, and
threats that fly at an assumed top speed.

Rover (sim/vehicles.py ``step_rover``, and a skid-steer rover under ArduPilot's GUIDED):
it turns in place at omega until its heading is within the tolerance of the bearing to its
target, then drives straight at its speed (the last small correction is made while
driving). Starting from heading h, it sets off towards bearing b after

    tau(b) = max(0, |wrap(b - h)| - tolerance) / omega

seconds, and is s metres along that bearing at tau(b) + s / v.

Threat: a point moving at s = max(observed speed, assumed top speed). A hovering drone's
track says nothing about how fast it can go, so the assumed speed is a floor, never a
replacement for what is seen. Turn-limited threats (``turn_rate_radps``) need
|angle between their velocity and the desired course| / turn rate to come about; a threat
with no known velocity is assumed to face wherever suits it (the cautious reading).

Positions are (north, east) metres, headings radians from north towards east, as in
guardian/events.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from guardian.events import Vec2

#: Below this a speed counts as zero (a hovering track has no usable course).
STILL_MPS = 1e-6


def wrap_angle(angle):
    """An angle (or array of angles) wrapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class ThreatEstimate:
    """A threat as the planner sees it: where it is and, when a track or its own report knows, its velocity."""

    position: Vec2
    velocity: Vec2 | None = None


@dataclass(frozen=True, slots=True)
class RoverModel:
    """Turn in place at ``turn_rate_radps`` until within ``heading_tolerance_rad``, then drive at ``speed_mps``."""

    speed_mps: float
    turn_rate_radps: float
    heading_tolerance_rad: float

    def turn_times(self, heading: float, bearings) -> np.ndarray:
        """tau(b): seconds spent turning in place before driving off towards each bearing."""
        error = np.abs(wrap_angle(np.asarray(bearings, dtype=float) - heading))
        return np.maximum(error - self.heading_tolerance_rad, 0.0) / self.turn_rate_radps

    def turn_time(self, heading: float, bearing: float) -> float:
        """tau(b) for one bearing (plain floats: numpy's per-call cost would dominate)."""
        error = abs(wrap_angle(bearing - heading))
        return max(error - self.heading_tolerance_rad, 0.0) / self.turn_rate_radps


@dataclass(frozen=True, slots=True)
class ThreatModel:
    """How fast and how nimble a threat is assumed to be."""

    min_speed_mps: float  # the assumed top speed; an observed speed above it is used instead
    turn_rate_radps: float | None = None  # None: turns instantly
    capture_radius_m: float = 0.0  # a threat this close to a point has reached it


@dataclass(frozen=True, slots=True)
class ThreatArrays:
    """Every threat as arrays, for vectorised predictions (M threats)."""

    north: np.ndarray  # (M,)
    east: np.ndarray  # (M,)
    speeds: np.ndarray  # (M,) the assumed speed of each: max(observed, floor)
    courses: np.ndarray  # (M,) course of the observed velocity; NaN when unknown or hovering

    @property
    def count(self) -> int:
        return int(self.north.shape[0])


def threat_arrays(threats: Sequence[ThreatEstimate], model: ThreatModel) -> ThreatArrays:
    """The threats' positions, assumed speeds and observed courses as numpy arrays."""
    count = len(threats)
    north, east = np.empty(count), np.empty(count)
    speeds, courses = np.full(count, model.min_speed_mps), np.full(count, np.nan)
    for index, threat in enumerate(threats):  # one pass to unpack the inputs; the maths is vectorised
        north[index], east[index] = threat.position[0], threat.position[1]
        if threat.velocity is not None:
            vn, ve = threat.velocity[0], threat.velocity[1]
            observed = math.hypot(vn, ve)
            speeds[index] = max(observed, model.min_speed_mps)
            if observed > STILL_MPS:
                courses[index] = math.atan2(ve, vn)
    return ThreatArrays(north, east, speeds, courses)


__all__ = ["RoverModel", "ThreatArrays", "ThreatEstimate", "ThreatModel", "threat_arrays", "wrap_angle"]
