"""Rover and drone kinematics, pure functions of (state, command, dt).

Rover (Clearpath Jackal-like): turns in place at omega until it faces its
target, then drives straight at its speed (paper section 4.2). Drone (Hector
quadrotor-like): yaws towards its target at omega_d while flying forward at
v_d scaled by the cosine of its heading error, so it slows to turn instead of
orbiting a target inside its turning circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from sim.config import DroneConfig, RoverConfig

Point = tuple[float, float]
RoverMode = Literal["auto", "guided", "hold"]


TWO_PI = 2 * math.pi


def wrap(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


# The steppers below run for every vehicle at every step of every encounter, so they clamp with
# conditional expressions rather than min() and max(), and wrap angles inline: the same values
# (min(a, b) is b if b < a else a; max(a, b) is b if b > a else a), at a fraction of the calls.


@dataclass(frozen=True, slots=True)
class RoverControl:
    """What the rover's autopilot is asked to do.

    ``auto``: drive the mission: to ``target`` (its current waypoint) when
    given, else straight to the delivery goal; at ``speed_mps``, else cruise speed.
    ``guided``: drive to ``target`` at ``speed_mps``. ``hold``: stop.
    """

    mode: RoverMode = "auto"
    target: Point | None = None
    speed_mps: float | None = None
    release_parcel: bool = False


# Not frozen: a frozen dataclass's __init__ costs 4x, and the campaign builds these every step.
# Treat them as values all the same: nothing mutates one after it is built.
@dataclass(slots=True)
class RoverState:
    n: float
    e: float
    heading: float
    speed: float = 0.0  # ground speed over the last step
    has_parcel: bool = True


# Not frozen: a frozen dataclass's __init__ costs 4x, and the campaign builds these every step.
# Treat them as values all the same: nothing mutates one after it is built.
@dataclass(slots=True)
class DroneState:
    n: float
    e: float
    altitude: float
    heading: float
    # grounded: not yet launched (unseen, harmless); lost: the rover hides in a protecting hideaway.
    phase: Literal["grounded", "hover", "pursue", "parcel", "lost", "home", "landed"] = "hover"
    speed: float = 0.0
    lost_since: float | None = None  # when it lost the rover to the hideaway


def step_rover(rover: RoverState, target: Point | None, speed: float, config: RoverConfig, dt: float) -> RoverState:
    if target is None or speed <= 0.0:
        return RoverState(rover.n, rover.e, rover.heading, 0.0, rover.has_parcel)
    dn, de = target[0] - rover.n, target[1] - rover.e
    distance = math.hypot(dn, de)
    if distance <= config.arrive_radius_m:
        return RoverState(rover.n, rover.e, rover.heading, 0.0, rover.has_parcel)
    error = (math.atan2(de, dn) - rover.heading + math.pi) % TWO_PI - math.pi
    if abs(error) > config.heading_tolerance_rad:
        limit = config.turn_rate_radps * dt
        turn = error if error < limit else limit
        turn = turn if turn > -limit else -limit
        heading = (rover.heading + turn + math.pi) % TWO_PI - math.pi
        return RoverState(rover.n, rover.e, heading, 0.0, rover.has_parcel)
    heading = rover.heading + error  # the last small correction happens while driving
    travel = speed * dt
    travel = distance if distance < travel else travel
    return RoverState(
        rover.n + travel * math.cos(heading), rover.e + travel * math.sin(heading), heading, travel / dt, rover.has_parcel
    )


STILL_PHASES = ("grounded", "hover", "lost", "landed")


def step_drone(
    drone: DroneState, target: Point, config: DroneConfig, dt: float, turn: float | None = None
) -> DroneState:
    """Yaw towards ``target`` and fly on; stays put in the still phases.

    ``turn`` (rad this step, within the turn rate) overrides the yaw towards
    the target: proportional navigation steers by the line of sight's rate.
    """
    if drone.phase in STILL_PHASES:
        return DroneState(drone.n, drone.e, drone.altitude, drone.heading, drone.phase, 0.0, drone.lost_since)
    dn, de = target[0] - drone.n, target[1] - drone.e
    distance = math.hypot(dn, de)
    error = (math.atan2(de, dn) - drone.heading + math.pi) % TWO_PI - math.pi
    limit = config.turn_rate_radps * dt
    if turn is None:
        turn = error if error < limit else limit
        turn = turn if turn > -limit else -limit
        alignment = math.cos(error - turn)
        speed = config.speed_mps * (alignment if alignment > 0.0 else 0.0)
    else:
        turn = turn if turn < limit else limit
        turn = turn if turn > -limit else -limit
        speed = config.speed_mps  # a navigating drone flies on at full speed; it does not stop to aim
    heading = (drone.heading + turn + math.pi) % TWO_PI - math.pi
    if config.max_accel_mps2 is not None:
        change = config.max_accel_mps2 * dt
        speed = max(drone.speed - change, min(drone.speed + change, speed))
    travel = speed * dt
    travel = distance if distance < travel else travel
    return DroneState(
        drone.n + travel * math.cos(heading),
        drone.e + travel * math.sin(heading),
        drone.altitude,
        heading,
        drone.phase,
        travel / dt,
        drone.lost_since,
    )


def closest_approach(a0: Point, a1: Point, b0: Point, b1: Point) -> float:
    """Smallest distance between two points moving linearly from (a0, b0) to (a1, b1) in one step.

    Catches a capture that would tunnel between two samples when both move fast.
    """
    rn0, re0 = a0[0] - b0[0], a0[1] - b0[1]
    dn = (a1[0] - b1[0]) - rn0
    de = (a1[1] - b1[1]) - re0
    span = dn * dn + de * de
    if span == 0.0:
        s = 0.0
    else:
        s = -(rn0 * dn + re0 * de) / span
        s = s if s < 1.0 else 1.0
        s = s if s > 0.0 else 0.0
    return math.hypot(rn0 + s * dn, re0 + s * de)
