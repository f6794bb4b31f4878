"""Seeded initial sets: rover, drone, delivery goal, hideaway (paper section 5.1).

One ``numpy.random.SeedSequence`` per campaign; set k is drawn from the seed
with spawn key ``(k, 0)`` — the same as ``SeedSequence(seed).spawn(n)[k]``'s
first child — so a set never depends on how many others there are, on worker
count or on order. Keys ``(k, 1)`` and ``(k, 2)`` seed the world and the
guardian during the encounter, shared by every configuration of the set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.config import Range, ScenarioConfig, WorldConfig

SCENARIO_KEY, WORLD_KEY, GUARDIAN_KEY = 0, 1, 2

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Scenario:
    index: int
    rover: Point  # north, east (m)
    rover_heading_rad: float
    drone: Point
    drone_heading_rad: float
    goal: Point  # the delivery location
    refuge: Point  # the hideaway
    drone_hover_s: float  # launch hover before pursuit
    first_reading_s: float  # no threat reading before this


def encounter_seed(campaign_seed: int, set_index: int, role: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(entropy=campaign_seed, spawn_key=(set_index, role))


def _draw(rng: np.random.Generator, span: Range) -> float:
    return float(span.min) if span.min == span.max else float(rng.uniform(span.min, span.max))


def generate(campaign_seed: int, set_index: int, world: WorldConfig) -> Scenario:
    """Initial set ``set_index`` of the campaign seeded with ``campaign_seed``."""
    rng = np.random.default_rng(encounter_seed(campaign_seed, set_index, SCENARIO_KEY))
    geometry: ScenarioConfig = world.scenarios
    rover = (0.0, 0.0)  # the rover starts at home, the local origin
    distance = _draw(rng, geometry.drone_distance_m)
    direction = rng.uniform(-math.pi, math.pi)
    drone = (distance * math.cos(direction), distance * math.sin(direction))
    half = geometry.goal_half_width_m
    while True:
        goal = (float(rng.uniform(-half, half)), float(rng.uniform(-half, half)))
        if math.dist(goal, rover) >= geometry.min_goal_distance_m:
            break
    half = geometry.refuge_half_width_m
    refuge = (float(rng.uniform(-half, half)), float(rng.uniform(-half, half)))
    return Scenario(
        index=set_index,
        rover=rover,
        rover_heading_rad=0.0,  # spawned facing north, as a robot placed by a launch file
        drone=drone,
        drone_heading_rad=float(rng.uniform(-math.pi, math.pi)),
        goal=goal,
        refuge=refuge,
        drone_hover_s=_draw(rng, world.drone.launch_hover_s),
        first_reading_s=_draw(rng, world.sensing.first_reading_s),
    )
