"""Plane geometry of local NED points (north, east), shared by the responses and evade."""

from __future__ import annotations

import math
from collections.abc import Sequence

from guardian.events import Vec2


def bearing(origin: Vec2, target: Vec2) -> float:
    """Bearing from origin to target in the NED plane: 0 = north, pi/2 = east."""
    return math.atan2(target[1] - origin[1], target[0] - origin[0])


def angle_between(a: float, b: float) -> float:
    """Absolute difference of two angles, in [0, pi]."""
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def offset(origin: Vec2, heading: float, distance: float) -> Vec2:
    """The point ``distance`` from ``origin`` along ``heading``."""
    return (origin[0] + distance * math.cos(heading), origin[1] + distance * math.sin(heading))


def nearest(origin: Vec2, places: Sequence[Vec2]) -> Vec2 | None:
    """The place nearest ``origin`` (the first of equals), or None when there is none."""
    if not places:
        return None
    return min(places, key=lambda p: (p[0] - origin[0]) ** 2 + (p[1] - origin[1]) ** 2)
