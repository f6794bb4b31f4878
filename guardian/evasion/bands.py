"""Heading bands: which escape headings keep the rover clear of every threat over a horizon.

In the manner of DAIDALUS track bands (C. Muñoz, A. Narkawicz, G. Hagen, J. Upchurch,
A. Dutle, M. Consiglio, J. Chamberlain, "DAIDALUS: Detect and Avoid Alerting Logic for
Unmanned Systems", 34th Digital Avionics Systems Conference, NASA Langley, 2015): each of N
evenly spaced candidate headings is flown forward over a lookahead time and marked in
conflict when it loses separation; the rover then takes the conflict-free heading nearest
the one it wants (the delivery goal's bearing). DAIDALUS flies the intruder straight on
its current velocity; a pursuer does not, so here each threat is predicted as a pure
pursuer of the rover's predicted position:

- rover, for heading psi: turns in place for tau(psi) (guardian/evasion/models.py), then
  drives at v_r on psi, stopping at the leg's end ``leg_m`` away;
- threat: at each step of dt it moves min(v_t dt, d) straight at where the rover will be at
  the end of the step (d the distance to it): a pure-pursuit law discretised one step
  ahead, which is the cautious side of aiming at where the rover was. With a turn limit
  omega_t the threat's course turns by at most omega_t dt per step towards that point and
  it flies v_t dt along it.

The loop runs over the horizon's time steps only; every step works on all
headings x threats at once (complex numbers n + i e hold positions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from guardian.evasion.models import RoverModel, ThreatArrays, ThreatModel, wrap_angle
from guardian.events import Vec2


@dataclass(frozen=True, slots=True)
class BandChoice:
    index: int  # into the candidate headings
    heading: float
    separation_m: float  # its predicted minimum separation over the horizon
    safe: bool  # separation_m >= the safe separation


def candidate_headings(count: int) -> np.ndarray:
    """``count`` headings evenly spaced round the compass, starting at north."""
    return np.arange(count) * (2.0 * math.pi / count)


def horizon_steps(horizon_s: float, step_s: float) -> int:
    return max(1, round(horizon_s / step_s))


def rover_rollout(
    position: Vec2, heading: float, headings: np.ndarray, times: np.ndarray, rover: RoverModel, leg_m: float
) -> np.ndarray:
    """Rover positions (n + i e), shape (times, headings): turn in place, then drive, stop at the leg's end."""
    start = rover.turn_times(heading, headings)
    travelled = np.minimum(np.maximum(times[:, None] - start[None, :], 0.0) * rover.speed_mps, leg_m)
    return complex(position[0], position[1]) + travelled * np.exp(1j * headings)[None, :]


def predicted_separations(
    position: Vec2, heading: float, headings: np.ndarray, threats: ThreatArrays,
    rover: RoverModel, model: ThreatModel, horizon_s: float, step_s: float, leg_m: float,
) -> np.ndarray:
    """Distance to the nearest threat at each step of (0, horizon], shape (steps, headings); inf with no threat.

    The present separation is left out: no heading can change it.
    """
    headings = np.asarray(headings, dtype=float)
    steps = horizon_steps(horizon_s, step_s)
    if threats.count == 0:
        return np.full((steps, headings.shape[0]), math.inf)
    times = np.arange(steps + 1) * step_s
    count = headings.shape[0]
    # Pairs threat-major (index m * headings + h), so the minimum over threats runs along contiguous rows.
    rover_at = np.tile(rover_rollout(position, heading, headings, times, rover, leg_m), (1, threats.count))
    threat_at = np.repeat(threats.north + 1j * threats.east, count)
    step_travel = np.repeat(threats.speeds * step_s, count)
    separations = np.empty((steps, count * threats.count))
    if model.turn_rate_radps is None:
        _pursue_turning_instantly(rover_at, threat_at, step_travel, separations)
    else:
        courses = np.repeat(threats.courses, count)
        unknown = np.isnan(courses)  # no course known: assume it already faces the rover
        courses[unknown] = np.angle(rover_at[0, unknown] - threat_at[unknown])
        _pursue_turn_limited(rover_at, threat_at, step_travel, courses, model.turn_rate_radps * step_s, separations)
    nearest = separations.reshape(steps, threats.count, count).min(axis=1)
    return np.maximum(nearest, 0.0, out=nearest)


def min_separation(
    position: Vec2, heading: float, headings: np.ndarray, threats: ThreatArrays,
    rover: RoverModel, model: ThreatModel, horizon_s: float, step_s: float, leg_m: float,
) -> np.ndarray:
    """Predicted minimum rover-threat distance over (0, horizon] for each candidate heading, shape (headings,)."""
    profile = predicted_separations(position, heading, headings, threats, rover, model, horizon_s, step_s, leg_m)
    return profile.min(axis=0)


def first_time_below(separations: np.ndarray, distance_m: float, step_s: float) -> np.ndarray:
    """When each heading's predicted separation first drops below ``distance_m`` (inf: not within the horizon).

    From ``predicted_separations``' (steps, headings), whose step k is at (k + 1) * step_s. With
    the capture radius it is the predicted time to capture, which DAIDALUS-style recovery
    maximises when no heading keeps its separation.
    """
    below = separations < distance_m
    first = np.argmax(below, axis=0)
    return np.where(below.any(axis=0), (first + 1) * step_s, math.inf)


def time_within(separations: np.ndarray, distance_m: float, step_s: float) -> np.ndarray:
    """How long each heading's predicted separation stays below ``distance_m`` over the horizon (s).

    With the capture radius it is the rover's exposure: where every heading is caught at the
    first step (a threat on top of a rover that was held still), the one that leaves the
    threat's reach soonest, without a long turn first, is the one to take.
    """
    return (separations < distance_m).sum(axis=0) * step_s


def _pursue_turning_instantly(rover_at, threat_at, step_travel, separations) -> None:
    # Preallocated buffers and a 0-d "one": at 72 x 1 elements numpy's per-call overhead is the cost.
    offset, one = np.empty_like(threat_at), np.array(1.0)
    distance, fraction = np.empty(threat_at.shape), np.empty(threat_at.shape)
    with np.errstate(divide="ignore"):  # a threat on the rover: travel / 0 = inf, clipped to 1 below
        for k in range(separations.shape[0]):
            np.subtract(rover_at[k + 1], threat_at, out=offset)
            np.abs(offset, out=distance)
            np.divide(step_travel, distance, out=fraction)
            np.minimum(fraction, one, out=fraction)  # never past the point it aims at
            np.subtract(distance, step_travel, out=separations[k])  # d - v dt, clamped at 0 by the caller
            offset *= fraction
            threat_at += offset


def _pursue_turn_limited(rover_at, threat_at, step_travel, courses, max_turn, separations) -> None:
    for k in range(separations.shape[0]):
        wanted = np.angle(rover_at[k + 1] - threat_at)  # atan2(east, north): a bearing
        courses += np.clip(wrap_angle(wanted - courses), -max_turn, max_turn)
        threat_at += step_travel * np.exp(1j * courses)
        separations[k] = np.abs(rover_at[k + 1] - threat_at)


def safe_headings(separations: np.ndarray, safe_separation_m: float) -> np.ndarray:
    """The band: True where the heading keeps at least ``safe_separation_m`` from every threat."""
    return separations >= safe_separation_m


def choose_heading(
    headings: np.ndarray, separations: np.ndarray, safe_separation_m: float,
    preferred_bearing: float | None, current_heading: float, capture_times: np.ndarray | None = None,
    exposure_times: np.ndarray | None = None,
) -> BandChoice:
    """The safe heading nearest ``preferred_bearing`` (ties: the larger separation).

    Without a preference, or when no heading is safe, the one with the largest separation;
    ties (every heading captured: all at 0) go to the latest ``capture_times`` when given, then
    to the shortest ``exposure_times`` (time within the capture radius), then to the nearest
    the preference, else to the smallest turn from ``current_heading``.
    """
    safe = safe_headings(separations, safe_separation_m)
    towards = current_heading if preferred_bearing is None else preferred_bearing
    off = np.abs(wrap_angle(headings - towards))
    index = np.arange(headings.shape[0])
    later = np.zeros(headings.shape) if capture_times is None else -np.asarray(capture_times)
    exposure = np.zeros(headings.shape) if exposure_times is None else np.asarray(exposure_times)
    if preferred_bearing is not None and np.any(safe):
        order = np.lexsort((index, -separations, off))  # the last key sorts first
    else:
        order = np.lexsort((index, off, exposure, later, -separations))
    if np.any(safe):
        order = order[safe[order]]
    best = int(order[0])
    return BandChoice(best, float(headings[best]), float(separations[best]), bool(safe[best]))


__all__ = [
    "BandChoice", "candidate_headings", "choose_heading", "horizon_steps", "min_separation", "predicted_separations",
    "rover_rollout", "safe_headings", "first_time_below", "time_within",
]
