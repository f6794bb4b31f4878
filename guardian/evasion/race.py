"""The race test: does the rover pass every point of a straight path before any threat can get there?

For points x_j sampled along the segment from the rover to a target (every ``spacing`` metres,
both ends included), the rover passes x_j at

    T_r(x_j) = tau + s_j / v_r        (tau: its turn in place, guardian/evasion/models.py)

and a threat at p with assumed speed v_t can be there (within the capture radius c) at the earliest

    T_t(x_j) = max(0, |x_j - p| - c) / v_t  [+ |angle(velocity, x_j - p)| / omega_t, turn-limited].

The rover wins when T_t(x_j) >= T_r(x_j) + margin at every point against every threat.
With no turn, no margin and c = 0 the points the rover wins form its dominance region of the
pursuit-evasion game with simple motion, bounded by the Apollonius circle of the two speeds
(R. Isaacs, *Differential Games*, Wiley 1965; guardian/evasion/refuge.py computes the circle).
The rover's region is convex, a disc or a half-plane, when it is not faster than the threat.
Judging the whole path, not only its end, keeps the test honest for a faster rover, whose
region is the outside of a disc round the threat that a straight path may cross.

The start point counts too: the rover sits there while it turns, so it "passes" it at tau.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from guardian.evasion.models import RoverModel, ThreatArrays, ThreatModel, wrap_angle
from guardian.events import Vec2


@dataclass(frozen=True, slots=True)
class RaceResult:
    won: bool
    lead_s: float  # smallest T_t - T_r over the path and the threats (inf with no threat)
    # T_t - T_r at the start point alone: below 0, a threat reaches the rover before its turn in
    # place ends, where the race model is exact (a pursuer heads for the rover itself)
    start_lead_s: float = math.inf


def path_distances(start: Vec2, end: Vec2, spacing: float) -> np.ndarray:
    """Distances s_j from start of points every ``spacing`` metres or less, from 0 to |end - start| inclusive."""
    length = math.dist(start, end)
    intervals = max(1, math.ceil(length / spacing))
    return np.arange(intervals + 1) * (length / intervals)  # np.linspace, at a tenth of its cost


def path_points(start: Vec2, end: Vec2, distances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(north, east) arrays of the points ``distances`` metres from start towards end."""
    length = math.dist(start, end)
    if length == 0.0:
        return np.full(distances.shape, float(start[0])), np.full(distances.shape, float(start[1]))
    fraction = distances / length
    return start[0] + fraction * (end[0] - start[0]), start[1] + fraction * (end[1] - start[1])


def rover_arrival_times(
    position: Vec2, heading: float, target: Vec2, distances: np.ndarray, rover: RoverModel
) -> np.ndarray:
    """T_r(s) = tau + s / v: when the rover passes each point ``distances`` metres along its path to ``target``.

    tau = max(0, |wrap(bearing - heading)| - tolerance) / omega is the turn in place first;
    a target where the rover already is needs no turn.
    """
    if math.dist(position, target) == 0.0:
        turn = 0.0
    else:
        turn = rover.turn_time(heading, math.atan2(target[1] - position[1], target[0] - position[0]))
    return turn + np.asarray(distances, dtype=float) / rover.speed_mps


def threat_arrival_times(
    threats: ThreatArrays, north: np.ndarray, east: np.ndarray, model: ThreatModel
) -> np.ndarray:
    """T_t, shape (threats, points): the earliest each threat can come within the capture radius of each point.

    Straight line at the assumed speed; with a turn limit, plus the time to swing its
    velocity round to the point (no turn when its course is unknown, or the point is already reached).
    """
    d_north = north[None, :] - threats.north[:, None]
    d_east = east[None, :] - threats.east[:, None]
    reach = np.maximum(np.hypot(d_north, d_east) - model.capture_radius_m, 0.0)
    times = reach / threats.speeds[:, None]
    if model.turn_rate_radps is not None:
        swing = np.abs(wrap_angle(np.arctan2(d_east, d_north) - threats.courses[:, None]))
        swing = np.where(np.isnan(swing) | (reach == 0.0), 0.0, swing)
        times = times + swing / model.turn_rate_radps
    return times


def rover_lead(rover_times: np.ndarray, threat_times: np.ndarray) -> float:
    """min over threats and points of T_t - T_r (inf with no threat)."""
    return float((threat_times - rover_times[None, :]).min()) if threat_times.size else math.inf


def rover_wins(rover_times: np.ndarray, threat_times: np.ndarray, margin_s: float) -> bool:
    """True when every threat arrives at every point at least ``margin_s`` after the rover."""
    return rover_lead(rover_times, threat_times) >= margin_s


def race(
    position: Vec2, heading: float, target: Vec2, threats: ThreatArrays,
    rover: RoverModel, model: ThreatModel, margin_s: float, spacing_m: float,
) -> RaceResult:
    """The race along the straight path to ``target`` against every threat."""
    if threats.count == 0:
        return RaceResult(True, math.inf)
    distances = path_distances(position, target, spacing_m)
    rover_times = rover_arrival_times(position, heading, target, distances, rover)
    threat_times = threat_arrival_times(threats, *path_points(position, target, distances), model)
    lead = rover_lead(rover_times, threat_times)
    start_lead = float((threat_times[:, 0] - rover_times[0]).min())
    return RaceResult(lead >= margin_s, lead, start_lead)


__all__ = [
    "RaceResult", "path_distances", "path_points", "race", "rover_arrival_times", "rover_lead", "rover_wins",
    "threat_arrival_times",
]
