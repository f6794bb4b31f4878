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

from sim.config import DroneConfig, Range, ScenarioConfig, WorldConfig

SCENARIO_KEY, WORLD_KEY, GUARDIAN_KEY = 0, 1, 2

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class DroneStart:
    """Where and when one drone begins: its start point and heading, launch time and launch hover."""

    position: Point
    heading_rad: float
    hover_s: float  # hovers this long after its launch, then pursues (an ambush waits for the rover too)
    launch_s: float = 0.0  # sits on the ground, unseen and harmless, until this time


@dataclass(frozen=True, slots=True)
class Scenario:
    index: int
    rover: Point  # north, east (m)
    rover_heading_rad: float
    drone: Point  # the first drone (MAVLink system 2)
    drone_heading_rad: float
    goal: Point  # the delivery location
    refuge: Point  # the hideaway
    drone_hover_s: float  # launch hover before pursuit
    first_reading_s: float  # no threat reading before this
    drone_launch_s: float = 0.0
    other_drones: tuple[DroneStart, ...] = ()  # drones 1.. of a several-drone world
    rover_start_s: float | None = None  # the rover's drive comes up then; None: [world.rover] start_delay_s

    def drone_starts(self) -> tuple[DroneStart, ...]:
        """Every drone's start, drone 0 first."""
        first = DroneStart(self.drone, self.drone_heading_rad, self.drone_hover_s, self.drone_launch_s)
        return (first, *self.other_drones)


def encounter_seed(campaign_seed: int, set_index: int, role: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(entropy=campaign_seed, spawn_key=(set_index, role))


def _draw(rng: np.random.Generator, span: Range) -> float:
    return float(span.min) if span.min == span.max else float(rng.uniform(span.min, span.max))


def _around(rng: np.random.Generator, centre: Point, span: Range) -> Point:
    """A point ``span`` away from ``centre`` on a uniform bearing (the distance is drawn first)."""
    distance = _draw(rng, span)
    return _offset(centre, distance, float(rng.uniform(-math.pi, math.pi)))


def _place(rng: np.random.Generator, rover: Point, half: float, span: Range | None, min_distance: float) -> Point:
    """The goal or the hideaway: on a circle of radius ``span`` when given, else uniform in the +-half square."""
    if span is not None:
        return _around(rng, rover, span)
    while True:
        place = (float(rng.uniform(-half, half)), float(rng.uniform(-half, half)))
        if math.dist(place, rover) >= min_distance:
            return place


def _drone_origin(rng: np.random.Generator, drone: DroneConfig, rover: Point, goal: Point) -> Point:
    """What the start distance is measured from: the rover, or a uniform point of its route to the goal."""
    if drone.start_from == "rover":
        return rover
    s = float(rng.uniform(0.0, 1.0))
    return (rover[0] + s * (goal[0] - rover[0]), rover[1] + s * (goal[1] - rover[1]))


def _offset(origin: Point, distance: float, direction: float) -> Point:
    return (origin[0] + distance * math.cos(direction), origin[1] + distance * math.sin(direction))


def generate(campaign_seed: int, set_index: int, world: WorldConfig) -> Scenario:
    """Initial set ``set_index`` of the campaign seeded with ``campaign_seed``.

    The paper's world draws exactly what it always drew, in the same order;
    every option beyond it draws only when it is set: after those, except the
    first drone's start bearing, drawn where the drone is placed.
    """
    rng = np.random.default_rng(encounter_seed(campaign_seed, set_index, SCENARIO_KEY))
    geometry: ScenarioConfig = world.scenarios
    drones = world.drone_configs()
    first = drones[0]
    rover = (0.0, 0.0)  # the rover starts at home, the local origin
    distance = _draw(rng, first.start_distance_m or geometry.drone_distance_m)
    direction = float(rng.uniform(-math.pi, math.pi))
    goal = _place(rng, rover, geometry.goal_half_width_m, geometry.goal_distance_m, geometry.min_goal_distance_m)
    refuge = _place(rng, rover, geometry.refuge_half_width_m, geometry.refuge_distance_m, 0.0)
    heading = float(rng.uniform(-math.pi, math.pi))
    hover = _draw(rng, first.launch_hover_s)
    first_reading = _draw(rng, world.sensing.first_reading_s)
    if first.ambush is not None:
        position = _around(rng, goal, first.ambush.goal_distance_m)
    else:
        origin = _drone_origin(rng, first, rover, goal)
        bearing_off_goal = first.start_bearing_off_goal_deg
        if isinstance(bearing_off_goal, Range):
            side = 1.0 if rng.random() < 0.5 else -1.0
            off = math.radians(_draw(rng, bearing_off_goal))
            direction = math.atan2(goal[1] - origin[1], goal[0] - origin[0]) + side * off
        position = _offset(origin, distance, direction)
    launch = _draw(rng, first.launch_s)
    others = []
    for drone in drones[1:]:
        if drone.ambush is not None:
            start = _around(rng, goal, drone.ambush.goal_distance_m)
        else:
            span = drone.start_distance_m or geometry.drone_distance_m
            away = _draw(rng, span)
            bearing = (direction + math.radians(_draw(rng, drone.bearing_offset_deg))
                       if drone.bearing_offset_deg is not None else float(rng.uniform(-math.pi, math.pi)))
            start = _offset(_drone_origin(rng, drone, rover, goal), away, bearing)
        others.append(DroneStart(start, float(rng.uniform(-math.pi, math.pi)), _draw(rng, drone.launch_hover_s),
                                 _draw(rng, drone.launch_s)))
    start_delay = world.rover.start_delay_s
    rover_start = _draw(rng, start_delay) if isinstance(start_delay, Range) else None
    return Scenario(
        index=set_index,
        rover=rover,
        rover_heading_rad=0.0,  # spawned facing north, as a robot placed by a launch file
        drone=position,
        drone_heading_rad=heading,
        goal=goal,
        refuge=refuge,
        drone_hover_s=hover,
        first_reading_s=first_reading,
        drone_launch_s=launch,
        other_drones=tuple(others),
        rover_start_s=rover_start,
    )
