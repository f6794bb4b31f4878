"""The encounter world, Gymnasium-functional: explicit state, seeded rng, terminated vs truncated.

``World(config).initial(scenario, rng)`` gives the first state and observation;
``World.step(state, control, rng, dt)`` advances by dt and tells whether the
encounter ended (goal reached or rover captured: terminated) or ran out of
time (truncated). Frames are local NED metres with home at the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sim.config import DroneConfig, Range, WorldConfig
from sim.pursuit import chase
from sim.scenarios import DroneStart, Scenario
from sim.sensors import PRIMARY, SensingState, SensorReading, perfect_sensing, sense
from sim.vehicles import DroneState, RoverControl, RoverState, closest_approach, step_drone, step_rover

Outcome = Literal["goal", "captured", "timeout"]
Vec3 = tuple[float, float, float]


# Not frozen: a frozen dataclass's __init__ costs 4x, and the campaign builds these every step.
# Treat them as values all the same: nothing mutates one after it is built.
@dataclass(slots=True)
class Observation:
    """What the rover knows at ``t``: its own state, its battery, the drone if sensed."""

    t: float
    rover_position: Vec3
    rover_velocity: Vec3
    rover_heading_rad: float
    battery_pct: float
    threat_position: Vec3 | None  # the newest primary-source reading of drone 0 that arrived now (None: none)
    parcel_released: bool
    readings: tuple[SensorReading, ...] = ()  # every reading that arrived now, with the time it was taken


# Not frozen: a frozen dataclass's __init__ costs 4x, and the campaign builds these every step.
# Treat them as values all the same: nothing mutates one after it is built.
@dataclass(slots=True)
class WorldState:
    t: float
    scenario: Scenario
    rover: RoverState
    drones: tuple[DroneState, ...]  # drone 0 first, in WorldConfig.drone_configs() order
    control: RoverControl
    parcel: tuple[float, float] | None = None  # where a released parcel lies
    drone_wants_parcel: bool = False
    parcel_taken: bool = False
    min_distance_m: float = math.inf  # smallest horizontal rover-drone distance so far
    outcome: Outcome | None = None
    sensing: SensingState = SensingState()  # sensors' sample times and readings still in flight
    readings: tuple[SensorReading, ...] = ()  # what arrived at t

    @property
    def drone(self) -> DroneState:
        """Drone 0, the only one of a one-drone world."""
        return self.drones[0]


# Not frozen: a frozen dataclass's __init__ costs 4x, and the campaign builds these every step.
# Treat them as values all the same: nothing mutates one after it is built.
@dataclass(slots=True)
class Step:
    state: WorldState
    observation: Observation
    terminated: bool  # goal reached or captured
    truncated: bool  # time limit


class World:
    def __init__(self, config: WorldConfig):
        self.config = config
        self.drone_configs: tuple[DroneConfig, ...] = config.drone_configs()
        self._starts: tuple[Scenario | None, tuple[DroneStart, ...]] = (None, ())
        # A scenario drawn from a start-delay range carries its own start; any other starts at the range's earliest.
        delay = config.rover.start_delay_s
        self._rover_start_s: float = delay.min if isinstance(delay, Range) else delay
        self._perfect_sensing = perfect_sensing(config.sensing)  # asked once, not every step

    def drone_starts(self, scenario: Scenario) -> tuple[DroneStart, ...]:
        """``scenario.drone_starts()``, built once per scenario rather than every step."""
        if self._starts[0] is not scenario:
            self._starts = (scenario, scenario.drone_starts())
        return self._starts[1]

    def initial(self, scenario: Scenario, rng: np.random.Generator) -> tuple[WorldState, Observation]:
        rover = RoverState(scenario.rover[0], scenario.rover[1], scenario.rover_heading_rad)
        drones = tuple(
            DroneState(start.position[0], start.position[1], config.altitude_m if start.launch_s <= 0.0 else 0.0,
                       start.heading_rad, "hover" if start.launch_s <= 0.0 else "grounded")
            for config, start in zip(self.drone_configs, self.drone_starts(scenario))
        )
        sensing, readings = self._sense(SensingState(), 0.0, rover, drones, scenario, rng)
        state = WorldState(
            t=0.0,
            scenario=scenario,
            rover=rover,
            drones=drones,
            control=RoverControl(),
            min_distance_m=min(math.dist(scenario.rover, (d.n, d.e)) for d in drones),
            sensing=sensing,
            readings=readings,
        )
        return state, self.observe(state)

    def battery_pct(self, t: float) -> float:
        """Remaining charge: 100 (B_TOTAL - t phi) / B_TOTAL, i.e. (B_TOTAL - t phi) / 6 for B_TOTAL = 600 (eq. 11)."""
        battery = self.config.battery
        pct = 100.0 * (battery.capacity - t * battery.discharge_per_s) / battery.capacity
        pct = pct if pct < 100.0 else 100.0  # min(100, max(0, pct)) as conditionals: every step
        return pct if pct > 0.0 else 0.0

    def _sense(
        self, sensing: SensingState, t: float, rover: RoverState, drones: tuple[DroneState, ...], scenario: Scenario,
        rng: np.random.Generator, dt: float | None = None,
    ) -> tuple[SensingState, tuple[SensorReading, ...]]:
        """The sensors' readings at ``t`` (sim/sensors.py); a drone still on the ground is not sensed."""
        truths = tuple([None if d.phase == "grounded" else (d.n, d.e, -d.altitude) for d in drones])
        return sense(
            sensing, t, self.config.dt_s if dt is None else dt, truths,
            (rover.n, rover.e, 0.0), scenario.first_reading_s, self.config.sensing, rng, self._perfect_sensing,
        )

    def observe(self, state: WorldState, rng: np.random.Generator | None = None) -> Observation:
        """What the rover knows in ``state``; the sensing itself happened in initial() or step()."""
        rover = state.rover
        primary = None
        for reading in reversed(state.readings):
            if reading.source == PRIMARY and reading.target == 0:
                primary = reading.position
                break
        speed, heading = rover.speed, rover.heading
        # Positional, in the field order: keyword arguments cost more, every step.
        return Observation(
            state.t, (rover.n, rover.e, 0.0), (speed * math.cos(heading), speed * math.sin(heading), 0.0), heading,
            self.battery_pct(state.t), primary, not rover.has_parcel, state.readings,
        )

    def step(self, state: WorldState, control: RoverControl, rng: np.random.Generator, dt: float | None = None) -> Step:
        new_state = self.advance(state, control, rng, dt)
        outcome = new_state.outcome
        return Step(new_state, self.observe(new_state), outcome == "goal" or outcome == "captured",
                    outcome == "timeout")

    def advance(
        self, state: WorldState, control: RoverControl, rng: np.random.Generator, dt: float | None = None,
    ) -> WorldState:
        """step()'s new state alone, for callers that read no observation (the escape oracle, a world only
        passive configurations share): the same state and the same draws, without building what the rover
        would be told."""
        if state.outcome is not None:
            raise ValueError(f"the encounter is over ({state.outcome}); start a new one with initial()")
        dt = self.config.dt_s if dt is None else dt
        config = self.config
        t = round(state.t + dt, 9)  # keeps 0.1 s steps landing on the decimal grid
        rover = state.rover
        parcel, wants_parcel, parcel_taken = state.parcel, state.drone_wants_parcel, state.parcel_taken
        if control.release_parcel and rover.has_parcel:
            rover = RoverState(rover.n, rover.e, rover.heading, rover.speed, has_parcel=False)
            parcel = (rover.n, rover.e)
            wants_parcel = bool(rng.random() < config.drone.parcel_preference)
            control = RoverControl(control.mode, control.target, control.speed_mps)

        scenario = state.scenario
        target, speed = self._rover_goal(state, control)
        new_rover = step_rover(rover, target, speed, config.rover, dt)
        hideaway = config.hideaway
        hidden = hideaway.protects and math.dist((new_rover.n, new_rover.e), scenario.refuge) <= hideaway.radius_m

        drones: list[DroneState] = []
        captured = False
        approach_min = math.inf
        for drone, drone_config, start in zip(state.drones, self.drone_configs, self.drone_starts(scenario)):
            drone = self._drone_phase(drone, drone_config, start, t, new_rover, parcel if wants_parcel else None, hidden)
            if drone.phase == "parcel" and parcel is not None:
                new_drone = step_drone(drone, parcel, drone_config, dt)
            elif drone.phase == "home":
                new_drone = step_drone(drone, start.position, drone_config, dt)
            else:
                new_drone = chase(drone, new_rover, drone_config, dt)
            if new_drone.phase == "home" and math.dist((new_drone.n, new_drone.e), start.position) < 0.2:
                new_drone = DroneState(new_drone.n, new_drone.e, 0.0, new_drone.heading, "landed")
            capture = drone_config.capture_radius_m
            approach = closest_approach(
                (rover.n, rover.e), (new_rover.n, new_rover.e), (drone.n, drone.e), (new_drone.n, new_drone.e)
            )
            approach_min = approach if approach < approach_min else approach_min
            if new_drone.phase == "parcel" and parcel is not None and math.dist((new_drone.n, new_drone.e), parcel) < capture:
                parcel, parcel_taken = None, True
                new_drone = DroneState(new_drone.n, new_drone.e, new_drone.altitude, new_drone.heading, "home")
            if new_drone.phase == "pursue" and approach < capture:
                captured = True
            drones.append(new_drone)
        new_drones = tuple(drones)

        outcome: Outcome | None = None
        if captured:
            outcome = "captured"
        elif math.dist((new_rover.n, new_rover.e), scenario.goal) <= config.rover.goal_radius_m:
            outcome = "goal"
        elif t >= config.time_limit_s - 1e-9:
            outcome = "timeout"
        sensing, readings = self._sense(state.sensing, t, new_rover, new_drones, scenario, rng, dt)
        # Positional, in the field order (t, scenario, rover, drones, control, parcel, drone_wants_parcel,
        # parcel_taken, min_distance_m, outcome, sensing, readings): keywords cost more, every step.
        return WorldState(
            t, scenario, new_rover, new_drones, control, parcel, wants_parcel, parcel_taken,
            approach_min if approach_min < state.min_distance_m else state.min_distance_m, outcome, sensing, readings,
        )

    def _rover_goal(self, state: WorldState, control: RoverControl) -> tuple[tuple[float, float] | None, float]:
        rover = self.config.rover
        start = state.scenario.rover_start_s
        if state.t < (self._rover_start_s if start is None else start) or control.mode == "hold":
            return None, 0.0
        if control.mode == "auto":
            # The mission's current waypoint when the autopilot says which; the delivery goal otherwise.
            target = state.scenario.goal if control.target is None else control.target
            if control.speed_mps is None:
                return target, rover.cruise_speed_mps
            return target, min(control.speed_mps, rover.max_speed_mps)
        speed = rover.cruise_speed_mps if control.speed_mps is None else control.speed_mps
        return control.target, min(speed, rover.max_speed_mps)

    def _drone_phase(
        self, drone: DroneState, config: DroneConfig, start: DroneStart, t: float, rover: RoverState,
        parcel: tuple[float, float] | None, hidden: bool,
    ) -> DroneState:
        """The drone's phase at ``t``: launch, the end of its hover (or ambush), giving up, the parcel, the hideaway."""
        phase, altitude, lost_since = drone.phase, drone.altitude, drone.lost_since
        if phase == "grounded" and t >= start.launch_s:
            phase, altitude = "hover", config.altitude_m
        if phase == "hover" and t >= start.launch_s + start.hover_s and (
            config.ambush is None
            or math.hypot(rover.n - drone.n, rover.e - drone.e) <= config.ambush.trigger_radius_m
        ):
            phase = "pursue"
        if phase in ("pursue", "parcel", "lost") and self.config.mode == "cautious" and t >= config.give_up_s:
            phase = "home"
        if phase == "pursue" and parcel is not None:
            phase = "parcel"
        elif phase == "parcel" and parcel is None:
            phase = "pursue"  # another drone took it
        if hidden and phase == "pursue":
            phase, lost_since = "lost", t
        elif not hidden and phase == "lost":
            phase, lost_since = "pursue", None
        give_up = self.config.hideaway.give_up_s
        if phase == "lost" and give_up is not None and lost_since is not None and t - lost_since >= give_up - 1e-9:
            phase = "home"
        if phase == drone.phase and altitude == drone.altitude:
            return drone
        return DroneState(drone.n, drone.e, altitude, drone.heading, phase, drone.speed, lost_since)
