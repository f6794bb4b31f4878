"""What the simulated drone broadcasts, and what the rover's obstacle sensor reports (message builders, sans-I/O).

The drone is its own MAVLink system (id 2, MAV_TYPE_QUADROTOR): HEARTBEAT and
GLOBAL_POSITION_INT, optionally Remote ID (OPEN_DRONE_ID_BASIC_ID and
OPEN_DRONE_ID_LOCATION, with the Remote ID sentinels for unknown values).
The rover's obstacle sensor is a component of the rover's system that
reports the drone anonymously (OBSTACLE_DISTANCE_3D, obstacle id unknown) in
the rover's body frame (MAV_FRAME_BODY_FRD, as ArduPilot's AP_Proximity_MAV
expects), from the world's noisy threat readings.
"""

from __future__ import annotations

import math

from guardian.mavlink.units import (
    Geodetic,
    cm_from_m,
    degE7_from_deg,
    geodetic_from_ned,
    heading_cdeg_from_rad,
    mm_from_m,
)
from sim.link import mavlink
from sim.vehicles import DroneState, RoverState

DRONE_SYSID, DRONE_COMPID = 2, 1
OBSTACLE_COMPID = mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE  # 196: the rover's perception component
OBSTACLE_MIN_M, OBSTACLE_MAX_M = 0.3, 50.0
UAS_ID = b"GUARDIAN-SIM-DRONE"


def drone_heartbeat(drone: DroneState):
    flying = drone.phase != "landed"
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


def drone_basic_id():
    uas_id = list(UAS_ID.ljust(20, b"\0"))
    return mavlink.MAVLink_open_drone_id_basic_id_message(
        0, 0, [0] * 20, mavlink.MAV_ODID_ID_TYPE_SERIAL_NUMBER,
        mavlink.MAV_ODID_UA_TYPE_HELICOPTER_OR_MULTIROTOR, uas_id)


def drone_remote_id_location(drone: DroneState, home: Geodetic, now: float):
    here = geodetic_from_ned(drone.n, drone.e, -drone.altitude, home)
    flying = drone.phase != "landed"
    return mavlink.MAVLink_open_drone_id_location_message(
        0, 0, [0] * 20,
        mavlink.MAV_ODID_STATUS_AIRBORNE if flying else mavlink.MAV_ODID_STATUS_GROUND,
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


def obstacle_3d(rover: RoverState, threat_ned: tuple[float, float, float] | None, now: float):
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
