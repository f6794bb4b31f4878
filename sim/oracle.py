"""The escape oracle: could any simple open-loop policy have saved this rover? (sans-I/O)

An encounter is *escapable* when at least one policy survives it in the same
world, on the same seeds: drive the task (AUTO) until the first threat
reading arrives (the earliest a guardian could know anything), then GUIDED
at the rover's ``max_speed_mps``, never changing its mind, straight to

- the delivery goal,
- the hideaway,
- or a point 500 m away on one of 36 headings (10 degrees apart).

A policy survives when it is not captured before it reaches the goal, or
the hideaway where the hideaway protects (elsewhere a parked rover is
caught there), or every drone has given up, or the time limit. Captures
under a guardian on escapable sets are the ones a guardian answers for.

Policies run in order (goal, hideaway, then headings nearest to straight
away from the nearest drone first) and the first survivor settles the
answer. A heading run also ends early once the rover provably outruns every
drone: a drone slower than the rover that is behind it along the rover's
straight track can never close the gap, which grows at least at the
difference of the speeds.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from sim.config import SensingConfig, WorldConfig
from sim.scenarios import WORLD_KEY, Scenario, encounter_seed
from sim.sensors import SensingState
from sim.vehicles import RoverControl
from sim.world import World, WorldState

HEADINGS = 36
FAR_M = 500.0
GAVE_UP = ("home", "landed")


def policy_targets(state: WorldState) -> list[tuple[float, float]]:
    """The policies' fixed GUIDED targets, in the order they are tried."""
    scenario, rover = state.scenario, state.rover
    airborne = [d for d in state.drones if d.phase != "grounded"] or list(state.drones)
    nearest = min(airborne, key=lambda d: math.hypot(d.n - rover.n, d.e - rover.e))
    away = math.atan2(rover.e - nearest.e, rover.n - nearest.n)
    headings = [2 * math.pi * k / HEADINGS for k in range(HEADINGS)]
    headings.sort(key=lambda h: (abs(math.remainder(h - away, 2 * math.pi)), h))
    far = [(rover.n + FAR_M * math.cos(h), rover.e + FAR_M * math.sin(h)) for h in headings]
    return [scenario.goal, scenario.refuge, *far]


def _outruns_every_drone(world: World, state: WorldState, target: tuple[float, float], speed: float) -> bool:
    """True when no drone can ever reach the rover driving on straight to ``target`` until the time limit.

    Per drone, any of: it has given up (flies home or has landed, for good); it waits in ambush
    beyond its trigger radius while the rover already moves away from it (the distance to a
    fixed point only grows past the closest point of a straight line); it is slower than the
    rover and behind it along the track by more than its capture radius.
    """
    rover = state.rover
    if rover.speed < speed - 1e-9:  # still turning in place (or slowed): not yet on its straight track
        return False
    dn, de = target[0] - rover.n, target[1] - rover.e
    length = math.hypot(dn, de)
    if length / speed < world.config.time_limit_s - state.t:
        return False  # it would stop at the target and wait
    un, ue = dn / length, de / length
    for drone, config in zip(state.drones, world.drone_configs):
        if drone.phase in GAVE_UP:
            continue
        along = (rover.n - drone.n) * un + (rover.e - drone.e) * ue
        if (config.ambush is not None and drone.phase in ("grounded", "hover") and along >= 0.0
                and math.hypot(rover.n - drone.n, rover.e - drone.e) > config.ambush.trigger_radius_m):
            continue
        if config.speed_mps < speed and along > config.capture_radius_m:
            continue
        return False
    return True


def survives(world: World, state: WorldState, target: tuple[float, float], is_far: bool) -> bool:
    """Play one policy from ``state`` (the moment the first reading arrived) to its end."""
    speed = world.config.rover.max_speed_mps
    control = RoverControl("guided", target, speed)
    hideaway = world.config.hideaway
    refuge = state.scenario.refuge
    rng = np.random.default_rng(0)  # no draws: the oracle's world senses nothing and drops no parcel
    while True:
        if hideaway.protects and math.dist((state.rover.n, state.rover.e), refuge) <= hideaway.radius_m:
            return True
        if all(d.phase in GAVE_UP for d in state.drones):
            return True
        if is_far and _outruns_every_drone(world, state, target, speed):
            return True
        state = world.advance(state, control, rng)
        if state.outcome is not None:
            return state.outcome != "captured"


def first_reading_state(world: World, scenario: Scenario, rng: np.random.Generator) -> WorldState:
    """The world under AUTO up to the step at which the first threat reading arrives (or the encounter ends)."""
    state, _ = world.initial(scenario, rng)
    control = RoverControl()
    while not state.readings and state.outcome is None:
        state = world.advance(state, control, rng)
    return state


def escapable(world_config: WorldConfig, campaign_seed: int, scenario: Scenario) -> bool:
    """Whether any oracle policy survives initial set ``scenario`` of the campaign (see the module docstring)."""
    world = World(world_config)
    rng = np.random.default_rng(encounter_seed(campaign_seed, scenario.index, WORLD_KEY))
    state = first_reading_state(world, scenario, rng)
    if state.outcome is not None:
        return state.outcome != "captured"
    # From here on nothing is sensed: the policies are open-loop, and a quiet world steps faster.
    blind = World(world_config.model_copy(update={"sensing": SensingConfig()}))
    quiet = replace(state, scenario=replace(state.scenario, first_reading_s=math.inf), sensing=SensingState(),
                    readings=())
    targets = policy_targets(quiet)
    return any(survives(blind, quiet, target, is_far=k >= 2) for k, target in enumerate(targets))
