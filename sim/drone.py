"""What the simulated drones broadcast, and what the rover's obstacle sensor reports (sans-I/O).

Every drone of the world is its own MAVLink system: drone k (0-based) is
system 2 + k, component 1, MAV_TYPE_QUADROTOR. Each sends HEARTBEAT always (a
drone on the ground is a live, disarmed system) and its own position —
GLOBAL_POSITION_INT, optionally Remote ID (OPEN_DRONE_ID_BASIC_ID and
OPEN_DRONE_ID_LOCATION, with the Remote ID sentinels for unknown values) —
only while the world's primary sensing source would sense it: airborne, and
within that source's ``range_m`` of the rover. The in-process world
(sim/world.py) senses neither a drone still on the ground nor one out of
range, so a daemon over MAVLink is given what the campaign's guardian is.
The rover's obstacle sensor is a component of the rover's system that
reports each sensed drone anonymously (OBSTACLE_DISTANCE_3D, obstacle id
unknown) in the rover's body frame (MAV_FRAME_BODY_FRD, as ArduPilot's
AP_Proximity_MAV expects), from the world's noisy threat readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from guardian.mavlink.units import (
    Geodetic,
    cm_from_m,
    degE7_from_deg,
    geodetic_from_ned,
    heading_cdeg_from_rad,
    mm_from_m,
)
from sim.config import DroneConfig, SourceConfig
from sim.link import mavlink
from sim.scenarios import Scenario
from sim.sensors import PRIMARY, in_range, threat_reading
from sim.vehicles import DroneState, RoverState

if TYPE_CHECKING:
    from sim.autopilot import RoverAutopilot
    from sim.world import Observation

Vec3 = tuple[float, float, float]

DRONE_SYSID, DRONE_COMPID = 2, 1  # drone 0's system; drone k is DRONE_SYSID + k
OBSTACLE_COMPID = mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE  # 196: the rover's perception component
OBSTACLE_MIN_M, OBSTACLE_MAX_M = 0.3, 50.0
UAS_ID = b"GUARDIAN-SIM-DRONE"


def drone_sysid(index: int) -> int:
    return DRONE_SYSID + index


def airborne(drone: DroneState) -> bool:
    return drone.phase not in ("grounded", "landed")


def drone_heartbeat(drone: DroneState):
    flying = airborne(drone)
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if flying else 0)
    status = mavlink.MAV_STATE_ACTIVE if flying else mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 0, status, 3)


def drone_global_position(drone: DroneState, home: Geodetic, now: float):
    here = geodetic_from_ned(drone.n, drone.e, -drone.altitude, home)
    vn, ve = drone.speed * math.cos(drone.heading), drone.speed * math.sin(drone.heading)
    return mavlink.MAVLink_global_position_int_message(
        _ms(now), degE7_from_deg(here.lat_deg), degE7_from_deg(here.lon_deg), mm_from_m(here.alt_m),
        mm_from_m(drone.altitude), cm_from_m(vn), cm_from_m(ve), 0, heading_cdeg_from_rad(drone.heading))


def uas_id(index: int = 0) -> bytes:
    """Drone 0 keeps the one-drone world's id; the others are numbered from 2, as guardian names them."""
    return UAS_ID if index == 0 else UAS_ID + b"-%d" % (index + 1)


def remote_id_mac(index: int = 0) -> list[int]:
    """OPEN_DRONE_ID_LOCATION.id_or_mac, which guardian takes as the drone's identity. Drone 0 keeps the
    one-drone world's all zeros; the others get a locally administered MAC each, so their tracks stay apart."""
    mac = bytes(6) if index == 0 else bytes([0x02, 0, 0, 0, 0, index])
    return list(mac.ljust(20, b"\0"))


def drone_basic_id(index: int = 0):
    return mavlink.MAVLink_open_drone_id_basic_id_message(
        0, 0, remote_id_mac(index), mavlink.MAV_ODID_ID_TYPE_SERIAL_NUMBER,
        mavlink.MAV_ODID_UA_TYPE_HELICOPTER_OR_MULTIROTOR, list(uas_id(index).ljust(20, b"\0")))


def drone_remote_id_location(drone: DroneState, home: Geodetic, now: float, index: int = 0):
    here = geodetic_from_ned(drone.n, drone.e, -drone.altitude, home)
    return mavlink.MAVLink_open_drone_id_location_message(
        0, 0, remote_id_mac(index),
        mavlink.MAV_ODID_STATUS_AIRBORNE if airborne(drone) else mavlink.MAV_ODID_STATUS_GROUND,
        heading_cdeg_from_rad(drone.heading),  # direction over ground, cdeg 0..35999
        min(25425, cm_from_m(drone.speed)),  # speed_horizontal, cm/s
        0,  # speed_vertical, cm/s
        degE7_from_deg(here.lat_deg), degE7_from_deg(here.lon_deg),
        -1000.0,  # altitude_barometric: unknown (-1000 is the Remote ID sentinel)
        here.alt_m,  # altitude_geodetic
        mavlink.MAV_ODID_HEIGHT_REF_OVER_TAKEOFF, drone.altitude,
        mavlink.MAV_ODID_HOR_ACC_3_METER, mavlink.MAV_ODID_VER_ACC_3_METER,
        mavlink.MAV_ODID_VER_ACC_UNKNOWN, mavlink.MAV_ODID_SPEED_ACC_1_METERS_PER_SECOND,
        (now % 3600.0) * 1.0,  # seconds after the full hour (simulated clock)
        mavlink.MAV_ODID_TIME_ACC_0_1_SECOND)


def obstacle_3d(rover: RoverState, threat_ned: Vec3 | None, now: float):
    """The sensed drone relative to the rover, body FRD; None when unseen or out of range."""
    if threat_ned is None:
        return None
    dn, de, dd = threat_ned[0] - rover.n, threat_ned[1] - rover.e, threat_ned[2]
    rng = math.sqrt(dn * dn + de * de + dd * dd)
    if not OBSTACLE_MIN_M <= rng <= OBSTACLE_MAX_M:
        return None
    c, s = math.cos(rover.heading), math.sin(rover.heading)
    forward, right = c * dn + s * de, -s * dn + c * de
    return mavlink.MAVLink_obstacle_distance_3d_message(
        _ms(now), mavlink.MAV_DISTANCE_SENSOR_RADAR, mavlink.MAV_FRAME_BODY_FRD, 65535,  # UINT16_MAX: id unknown
        forward, right, dd, OBSTACLE_MIN_M, OBSTACLE_MAX_M)


def _ms(now: float) -> int:
    return int(round(now * 1000.0)) & 0xFFFFFFFF


# ---------------------------------------------------------------- which drone sends what, when


@dataclass(frozen=True)
class DroneStream:
    """One periodic message of a drone or of the rover's obstacle sensor. ``build`` gives None (nothing
    to send now), one message, or a list of them (the obstacle sensor reports every drone it sees)."""

    key: tuple[int, int]  # (system id, message id), as the autopilot keys its streams
    hz: float
    build: Callable[[], object]
    src: tuple[int, int]


def waiting_drones(configs: tuple[DroneConfig, ...], scenario: Scenario) -> tuple[DroneState, ...]:
    """The drones before the encounter, as World.initial will start them: hovering at their altitude
    if they launch at t = 0, else on the ground."""
    return tuple(
        DroneState(*start.position, config.altitude_m, start.heading_rad) if start.launch_s <= 0.0
        else DroneState(*start.position, 0.0, start.heading_rad, "grounded")
        for config, start in zip(configs, scenario.drone_starts())
    )


def sensed(drone: DroneState, rover: RoverState, sensing: SourceConfig) -> bool:
    """Whether the world's primary source would sense ``drone`` now: off the ground and within its range."""
    return drone.phase != "grounded" and in_range(_ned(drone), (rover.n, rover.e, 0.0), sensing)


def obstacle_positions(
    observation: Observation | None, drones: tuple[DroneState, ...], rover: RoverState, sensing: SourceConfig,
    rng: np.random.Generator,
) -> list[Vec3]:
    """Where the rover's obstacle sensor sees drones. In the encounter (``observation`` given): the newest
    primary reading of each drone that arrived, so the world's noise, rate and losses are the sensor's.
    Before and after it: each sensed drone, with the source's noise and dropout drawn from ``rng``."""
    if observation is not None:
        newest: dict[int, Vec3] = {}
        for reading in observation.readings:  # oldest first: the last one of a drone is its newest
            if reading.source == PRIMARY:
                newest[reading.target] = reading.position
        return [newest[k] for k in sorted(newest)]
    readings = (threat_reading(_ned(d), math.inf, 0.0, sensing, rng) for d in drones if sensed(d, rover, sensing))
    return [position for position in readings if position is not None]


class _Broadcast:
    """Drone ``index``'s messages, built from the autopilot's present state."""

    def __init__(self, ap: RoverAutopilot, index: int):
        self.ap, self.index = ap, index

    def _sensed(self) -> DroneState | None:
        drone = self.ap.drones[self.index]
        return drone if sensed(drone, self.ap.rover, self.ap.config.sensing) else None

    def heartbeat(self):
        return drone_heartbeat(self.ap.drones[self.index])

    def position(self):
        drone = self._sensed()
        return None if drone is None else drone_global_position(drone, self.ap.home, self.ap.now)

    def basic_id(self):
        return None if self._sensed() is None else drone_basic_id(self.index)

    def remote_id_location(self):
        drone = self._sensed()
        return None if drone is None else drone_remote_id_location(drone, self.ap.home, self.ap.now, self.index)


def drone_streams(ap: RoverAutopilot) -> list[DroneStream]:
    """Each drone's streams, drone 0 first (HEARTBEAT, position, Remote ID as the options say), then the
    rover's obstacle sensor, which reports every drone it sees."""
    options, streams = ap.options, []
    for index in range(len(ap.drones)):
        drone, system = _Broadcast(ap, index), drone_sysid(index)
        src = (system, DRONE_COMPID)
        streams.append(DroneStream((system, mavlink.MAVLINK_MSG_ID_HEARTBEAT), 1.0, drone.heartbeat, src))
        if options.drone_position:
            streams.append(DroneStream((system, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT),
                                       options.drone_position_hz, drone.position, src))
        if options.remote_id:
            streams.append(DroneStream((system, mavlink.MAVLINK_MSG_ID_OPEN_DRONE_ID_BASIC_ID),
                                       options.remote_id_hz, drone.basic_id, src))
            streams.append(DroneStream((system, mavlink.MAVLINK_MSG_ID_OPEN_DRONE_ID_LOCATION),
                                       options.remote_id_hz, drone.remote_id_location, src))
    if options.obstacle:
        def reports() -> list:
            seen = (obstacle_3d(ap.rover, position, ap.now) for position in ap.obstacle_positions())
            return [message for message in seen if message is not None]

        streams.append(DroneStream((ap.sysid, mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE_3D), options.obstacle_hz,
                                   reports, (ap.sysid, OBSTACLE_COMPID)))
    return streams


def _ned(drone: DroneState) -> Vec3:
    return (drone.n, drone.e, -drone.altitude)
