"""What a track predicts about the encounter: closest approach and time to capture.

Pure functions of positions and velocities (any dimension; tuples or
arrays), for the risk model's ``closing`` factor (guardian/risk/prediction.py).
Both assume straight-line motion over the horizon, the constant-velocity
model the tracker itself uses.

- Closest point of approach (CPA): relative position r = threat - rover and
  relative velocity v = v_threat - v_rover; r(t) = r + v t is nearest at
  t* = -(r . v) / |v|^2 (clamped to 0 when the two are already separating),
  miss distance |r + v t*|.
- Time to capture: the earliest t >= 0 at which a threat flying straight at
  its current speed s, on the best heading, can come within the capture
  radius c of the rover keeping its own velocity u: the smallest root of
  |r_rover - r_threat + u t| = s t + c (the interception triangle; squared,
  (|u|^2 - s^2) t^2 + 2 (d . u - s c) t + |d|^2 - c^2 = 0 with d = rover - threat).
  A pursuer that re-aims every instant (the paper's drone) can do no better
  than this, so it is a lower bound on its capture time: the cautious reading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Vector = Sequence[float]


# The risk model calls these every decision for every track, so the 2D case (the horizontal
# judgement) is spelled out, adding as sum() does (from 0, left to right; for two terms the
# compensated sum of Python 3.12 on gives the same): the results are the loop's to the last bit.


def _dot(a: Vector, b: Vector) -> float:
    if len(a) == 2 and len(b) == 2:
        return 0 + a[0] * b[0] + a[1] * b[1]
    return sum(x * y for x, y in zip(a, b))


def _minus(a: Vector, b: Vector) -> tuple[float, ...]:
    if len(a) == 2 and len(b) == 2:
        return (a[0] - b[0], a[1] - b[1])
    return tuple(x - y for x, y in zip(a, b))


def closest_approach(relative_position: Vector, relative_velocity: Vector) -> tuple[float, float]:
    """(time to CPA >= 0, miss distance) for r(t) = relative_position + relative_velocity * t."""
    speed2 = _dot(relative_velocity, relative_velocity)
    t_cpa = 0.0 if speed2 == 0.0 else max(0.0, -_dot(relative_position, relative_velocity) / speed2)
    if len(relative_position) == 2 and len(relative_velocity) == 2:
        (pn, pe), (vn, ve) = relative_position, relative_velocity
        return t_cpa, math.sqrt(0 + (pn + vn * t_cpa) ** 2 + (pe + ve * t_cpa) ** 2)
    miss = math.sqrt(sum((p + v * t_cpa) ** 2 for p, v in zip(relative_position, relative_velocity)))
    return t_cpa, miss


def time_to_capture(
    threat_position: Vector, threat_speed: float, rover_position: Vector, rover_velocity: Vector,
    capture_radius: float = 0.0,
) -> float:
    """Earliest time the threat, at ``threat_speed`` on its best straight course, is within ``capture_radius``.

    ``math.inf`` when it never can (the rover outruns it). 0 when already within.
    """
    d = _minus(rover_position, threat_position)
    c = _dot(d, d) - capture_radius * capture_radius
    if c <= 0.0:
        return 0.0
    a = _dot(rover_velocity, rover_velocity) - threat_speed * threat_speed
    b = 2.0 * (_dot(d, rover_velocity) - threat_speed * capture_radius)
    if abs(a) < 1e-12:  # equal speeds: the quadratic is linear
        return -c / b if b < 0.0 else math.inf
    discriminant = b * b - 4.0 * a * c
    if discriminant < 0.0:
        return math.inf
    root = math.sqrt(discriminant)
    if a < 0.0:  # the threat is faster: c > 0 and a < 0 give exactly one positive root
        return (-b - root) / (2.0 * a)
    # The rover is faster: both roots are positive only when it drives towards the threat.
    first = (-b - root) / (2.0 * a)
    return first if first >= 0.0 and b < 0.0 else math.inf


@dataclass(frozen=True, slots=True)
class Prediction:
    time_to_cpa_s: float
    miss_distance_m: float
    time_to_capture_s: float


def predict_encounter(
    rover_position: Vector, rover_velocity: Vector, threat_position: Vector, threat_velocity: Vector,
    capture_radius_m: float, horizontal: bool = True, min_threat_speed_mps: float = 0.0,
) -> Prediction:
    """CPA and time to capture of one threat; ``horizontal`` judges them in the north-east plane (as capture is).

    The time to capture takes the threat at max(its speed, ``min_threat_speed_mps``).
    """
    if horizontal:
        rover_position, rover_velocity = rover_position[:2], rover_velocity[:2]
        threat_position, threat_velocity = threat_position[:2], threat_velocity[:2]
    t_cpa, miss = closest_approach(_minus(threat_position, rover_position), _minus(threat_velocity, rover_velocity))
    speed = max(math.sqrt(_dot(threat_velocity, threat_velocity)), min_threat_speed_mps)
    ttc = time_to_capture(threat_position, speed, rover_position, rover_velocity, capture_radius_m)
    return Prediction(t_cpa, miss, ttc)


__all__ = ["Prediction", "closest_approach", "predict_encounter", "time_to_capture"]
