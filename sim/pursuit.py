"""How a drone chases the rover: pure pursuit, lead pursuit, proportional navigation (sans-I/O).

- ``pure``: aim at where the rover is (the paper's drone). Against a rover
  crossing its path it trails behind and curves in.
- ``lead``: aim at where the rover will be if it keeps its velocity, at the
  interception time t solving |d + v t| = s t (d = rover - drone, v the
  rover's velocity, s the drone's speed), looking at most ``lead_horizon_s``
  ahead (the horizon when no interception exists).
- ``pn``: proportional navigation, heading rate = N x line-of-sight rate
  (Zarchan, *Tactical and Strategic Missile Guidance*, ch. 2), with
  lambda_dot = (d x v_rel) / |d|^2, v_rel = v_rover - v_drone. A seeker needs
  its target ahead: with the rover more than 90 degrees off its nose, or
  within one step, the drone aims straight at it instead.
"""

from __future__ import annotations

import math

from sim.config import DroneConfig
from sim.vehicles import DroneState, Point, RoverState, step_drone, wrap


def rover_velocity(rover: RoverState) -> Point:
    return (rover.speed * math.cos(rover.heading), rover.speed * math.sin(rover.heading))


def interception_time(relative: Point, target_velocity: Point, speed: float) -> float | None:
    """Smallest t > 0 with |relative + target_velocity t| = speed t, or None when the chaser never can.

    Squared: (|v|^2 - s^2) t^2 + 2 (d . v) t + |d|^2 = 0.
    """
    dn, de = relative
    vn, ve = target_velocity
    a = vn * vn + ve * ve - speed * speed
    b = 2.0 * (dn * vn + de * ve)
    c = dn * dn + de * de
    if abs(a) < 1e-12:
        return -c / b if b < 0.0 else None
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return None
    root = math.sqrt(disc)
    times = [t for t in ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a)) if t > 0.0]
    return min(times) if times else None


def lead_point(drone: DroneState, rover: RoverState, config: DroneConfig) -> Point:
    velocity = rover_velocity(rover)
    t = interception_time((rover.n - drone.n, rover.e - drone.e), velocity, config.speed_mps)
    look = config.lead_horizon_s if t is None else min(t, config.lead_horizon_s)
    return (rover.n + velocity[0] * look, rover.e + velocity[1] * look)


def navigation_turn(drone: DroneState, rover: RoverState, config: DroneConfig, dt: float) -> float | None:
    """This step's turn under proportional navigation, or None where the drone should aim straight."""
    dn, de = rover.n - drone.n, rover.e - drone.e
    range2 = dn * dn + de * de
    if range2 <= (config.speed_mps * dt) ** 2:
        return None
    if abs(wrap(math.atan2(de, dn) - drone.heading)) > math.pi / 2:
        return None
    rvn, rve = rover_velocity(rover)
    vn, ve = rvn - drone.speed * math.cos(drone.heading), rve - drone.speed * math.sin(drone.heading)
    los_rate = (dn * ve - de * vn) / range2
    return config.navigation_gain * los_rate * dt


def chase(drone: DroneState, rover: RoverState, config: DroneConfig, dt: float) -> DroneState:
    """One step of the drone pursuing the rover under its configured law."""
    if config.pursuit == "lead":
        return step_drone(drone, lead_point(drone, rover, config), config, dt)
    if config.pursuit == "pn":
        return step_drone(drone, (rover.n, rover.e), config, dt, navigation_turn(drone, rover, config, dt))
    return step_drone(drone, (rover.n, rover.e), config, dt)
