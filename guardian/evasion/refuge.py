"""Hideaways evade may run to: only those the rover wins the race to.

A hideaway is worth taking only when it lies in the rover's dominance region, the points it
reaches before any pursuer (R. Isaacs, *Differential Games*, Wiley 1965). For simple motion,
rover at r with speed v_r and threat at p with speed v_t, k = v_r / v_t, the region is
{x : |x - r| < k |x - p|}, bounded by the Apollonius circle

    centre (r - k^2 p) / (1 - k^2),  radius k |r - p| / |1 - k^2|   (k != 1),

(the perpendicular bisector of r p when k = 1): the inside of the circle when the rover is
slower, the outside when it is faster. The test evade applies is the race of
guardian/evasion/race.py along the whole path, which adds the rover's turn in place, the
threat's capture radius and turn limit, and a margin in seconds; with those at zero it
accepts exactly the hideaways inside the region (tests/test_evasion.py checks the two agree).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from guardian.evasion.models import RoverModel, ThreatArrays, ThreatModel
from guardian.evasion.race import race
from guardian.events import Vec2
from guardian.geometry import nearest


def apollonius_circle(rover: Vec2, threat: Vec2, rover_speed: float, threat_speed: float) -> tuple[Vec2, float] | None:
    """(centre, radius) of the points both reach at once; None for equal speeds (a straight line)."""
    k2 = (rover_speed / threat_speed) ** 2
    if math.isclose(k2, 1.0):
        return None
    centre = ((rover[0] - k2 * threat[0]) / (1.0 - k2), (rover[1] - k2 * threat[1]) / (1.0 - k2))
    return centre, math.sqrt(k2) * math.dist(rover, threat) / abs(1.0 - k2)


def in_dominance_region(point: Vec2, rover: Vec2, threat: Vec2, rover_speed: float, threat_speed: float) -> bool:
    """True when the rover, driving straight, gets to ``point`` strictly before the threat does."""
    return math.dist(point, rover) / rover_speed < math.dist(point, threat) / threat_speed


def reachable_refuges(
    position: Vec2, heading: float, refuges: Sequence[Vec2], threats: ThreatArrays,
    rover: RoverModel, model: ThreatModel, margin_s: float, spacing_m: float,
) -> tuple[Vec2, ...]:
    """The hideaways the rover wins the race to by ``margin_s`` against every threat, in the given order."""
    return tuple(
        refuge for refuge in refuges
        if race(position, heading, refuge, threats, rover, model, margin_s, spacing_m).won
    )


def occupied_refuge(position: Vec2, refuges: Sequence[Vec2], radius_m: float) -> Vec2 | None:
    """The hideaway the rover is inside (within ``radius_m``), if any."""
    inside = [refuge for refuge in refuges if math.dist(position, refuge) <= radius_m]
    return nearest(position, inside)


def any_threat_within(position: Vec2, threats: ThreatArrays, radius_m: float) -> bool:
    return bool(np.any(np.hypot(threats.north - position[0], threats.east - position[1]) <= radius_m))


__all__ = [
    "any_threat_within", "apollonius_circle", "in_dominance_region", "nearest", "occupied_refuge",
    "reachable_refuges",
]
