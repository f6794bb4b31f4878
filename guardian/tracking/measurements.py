"""Threat sources as codec-independent events: unit, frame, sentinel and identity rules.

The MAVLink codec decodes a message into plain numbers and calls one builder
here; the builder returns a :class:`~guardian.events.ThreatPosition` (a
source that names the threat) or a :class:`~guardian.events.ThreatDetection`
(an anonymous detection, to be associated), or ``None`` when the message says
the position is unknown. Field names, units and "unknown" sentinels follow
MAVLink's common.xml and ardupilotmega.xml (as shipped in pymavlink 2.4.x,
``dialects/v20``):

- GLOBAL_POSITION_INT (33): lat/lon degE7, alt mm (MSL), vx/vy/vz cm/s NED.
- ADSB_VEHICLE (246): lat/lon degE7, altitude mm (ASL), heading cdeg (course over
  ground), hor_velocity cm/s, ver_velocity cm/s up; validity in ``flags`` (ADSB_FLAGS).
- OPEN_DRONE_ID_LOCATION (12901): lat/lon degE7 (unknown: both 0), altitudes m
  (unknown: -1000), direction cdeg (unknown: 36100), speed_horizontal cm/s
  (unknown: 25500), speed_vertical cm/s up (unknown: 6300), accuracies as
  MAV_ODID_HOR_ACC / MAV_ODID_VER_ACC bounds.
- OBSTACLE_DISTANCE_3D (11037, ardupilotmega): x/y/z m in ``frame`` (MAV_FRAME),
  obstacle_id UINT16_MAX when unknown.

Identity rules: ``mavlink:<system id>`` (as guardian/mavlink/codec.py names them),
``adsb:<ICAO address, 6 hex digits>``, ``remote_id:<UAS id or MAC>``; obstacle
detections carry none. Units and geodetic -> local NED are guardian/mavlink/units.py's
(ArduPilot's flat-earth model); what is added here is per source: sentinels,
validity flags, frames, accuracies and identities. A position that is not a
latitude/longitude (or is 0, 0) gives None, as the codec counts it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from guardian.events import ThreatDetection, ThreatPosition, Vec3
from guardian.mavlink.units import Geodetic, local_from_degE7, m_from_cm, m_from_mm, rad_from_cdeg

# ------------------------------------------------------------------ frames


def velocity_from_course(course_rad: float, ground_speed_mps: float, climb_mps: float = 0.0) -> Vec3:
    """Course over ground (from north, clockwise), ground speed and climb rate (up) to an NED velocity."""
    return (ground_speed_mps * math.cos(course_rad), ground_speed_mps * math.sin(course_rad), -climb_mps)


#: MAV_FRAME values an obstacle position may come in, by the name ThreatDetection uses.
#: BODY_NED (8) and BODY_OFFSET_NED (9) are deprecated synonyms of BODY_FRD (12) for positions.
MAV_FRAMES = {1: "local_ned", 7: "local_offset_ned", 8: "body_frd", 9: "body_frd", 12: "body_frd"}


def body_to_ned(offset_frd: Vec3, heading_rad: float) -> Vec3:
    """A forward-right-down offset to north-east-down axes, rotating by the rover's heading.

    Roll and pitch are ignored: a ground rover's are small, and the sensor
    error dwarfs what they would correct at the ranges that matter.
    """
    forward, right, down = offset_frd
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return (forward * c - right * s, forward * s + right * c, down)


def detection_position(detection: ThreatDetection, own_position: Vec3, own_heading_rad: float) -> Vec3:
    """Where an anonymous detection is in the local frame, given the rover's pose."""
    if detection.frame == "local_ned":
        return detection.offset
    offset = detection.offset if detection.frame == "local_offset_ned" else body_to_ned(detection.offset, own_heading_rad)
    return (own_position[0] + offset[0], own_position[1] + offset[1], own_position[2] + offset[2])


# ------------------------------------------------------------------ sentinels and identities

UINT16_MAX = 0xFFFF
ADSB_FLAGS_VALID_COORDS = 1
ADSB_FLAGS_VALID_ALTITUDE = 2
ADSB_FLAGS_VALID_HEADING = 4
ADSB_FLAGS_VALID_VELOCITY = 8
ADSB_FLAGS_VERTICAL_VELOCITY_VALID = 128

ODID_ALTITUDE_UNKNOWN_M = -1000.0
ODID_DIRECTION_UNKNOWN_CDEG = 36100
ODID_SPEED_UNKNOWN_CMPS = 25500
ODID_VERTICAL_SPEED_UNKNOWN_CMPS = 6300

#: MAV_ODID_HOR_ACC: enum value -> accuracy bound in metres (0 = unknown).
ODID_HORIZONTAL_ACCURACY_M = {
    1: 18520.0, 2: 7408.0, 3: 3704.0, 4: 1852.0, 5: 926.0, 6: 555.6,
    7: 185.2, 8: 92.6, 9: 30.0, 10: 10.0, 11: 3.0, 12: 1.0,
}
#: MAV_ODID_VER_ACC: enum value -> accuracy bound in metres (0 = unknown).
ODID_VERTICAL_ACCURACY_M = {1: 150.0, 2: 45.0, 3: 25.0, 4: 10.0, 5: 3.0, 6: 1.0}
#: The ODID bounds are read as 95 % bounds, i.e. two standard deviations (an
#: assumption: ASTM F3411 states the bound, MAVLink does not say which quantile).
ODID_BOUND_SIGMAS = 2.0
#: The standard deviation given to an axis nothing is known about; large enough
#: that the filter takes nothing from it.
UNKNOWN_SIGMA_M = 1000.0


def adsb_identity(icao_address: int) -> str:
    return f"adsb:{icao_address & 0xFFFFFF:06x}"


def mavlink_identity(system_id: int) -> str:
    return f"mavlink:{system_id}"


def remote_id_identity(id_or_mac: bytes | Sequence[int]) -> str:
    """``remote_id:`` + the UAS id if it is printable text, else the bytes in hex (a MAC address)."""
    raw = bytes(id_or_mac).rstrip(b"\0")
    text = raw.decode("ascii", errors="replace")
    shown = text if raw and text.isprintable() and "\ufffd" not in text else raw.hex()
    return f"remote_id:{shown}"


def odid_sigma_m(accuracy: int, bounds: dict[int, float]) -> float | None:
    """The 1-sigma an ODID accuracy enum implies, or None when it says "unknown" (0)."""
    bound = bounds.get(accuracy)
    return None if bound is None else bound / ODID_BOUND_SIGMAS


# ------------------------------------------------------------------ builders, one per message


def from_global_position_int(
    t: float, system_id: int, lat: int, lon: int, alt: int, vx: int, vy: int, vz: int, home: Geodetic
) -> ThreatPosition | None:
    """A MAVLink system broadcasting its position: identity is its system id.

    ``alt`` is mm above mean sea level, against home's AMSL altitude, as the
    codec places it; vx/vy/vz (cm/s) are already NED.
    """
    position = local_from_degE7(lat, lon, m_from_mm(alt), home)
    if position is None:
        return None
    velocity = (m_from_cm(vx), m_from_cm(vy), m_from_cm(vz))
    return ThreatPosition(t, mavlink_identity(system_id), position, "mavlink", velocity)


def from_adsb_vehicle(
    t: float, icao_address: int, lat: int, lon: int, altitude: int, heading: int, hor_velocity: int,
    ver_velocity: int, flags: int, home: Geodetic,
) -> ThreatPosition | None:
    """An ADS-B report: identity is the ICAO address; None without valid coordinates.

    Altitude (mm ASL) counts only with ADSB_FLAGS_VALID_ALTITUDE; velocity only
    with both VALID_HEADING and VALID_VELOCITY (ver_velocity with its own flag).
    An unknown altitude gets UNKNOWN_SIGMA_M vertically.
    """
    if not flags & ADSB_FLAGS_VALID_COORDS:
        return None
    has_altitude = bool(flags & ADSB_FLAGS_VALID_ALTITUDE)
    position = local_from_degE7(lat, lon, m_from_mm(altitude) if has_altitude else None, home)
    if position is None:
        return None
    velocity = None
    if flags & ADSB_FLAGS_VALID_HEADING and flags & ADSB_FLAGS_VALID_VELOCITY:
        climb = m_from_cm(ver_velocity) if flags & ADSB_FLAGS_VERTICAL_VELOCITY_VALID else 0.0
        velocity = velocity_from_course(rad_from_cdeg(heading), m_from_cm(hor_velocity), climb)
    vertical_sigma = None if has_altitude else UNKNOWN_SIGMA_M
    return ThreatPosition(
        t, adsb_identity(icao_address), position, "adsb", velocity, vertical_sigma_m=vertical_sigma
    )


def from_open_drone_id_location(
    t: float, id_or_mac: bytes | Sequence[int], latitude: int, longitude: int, altitude_geodetic: float,
    direction: int, speed_horizontal: int, speed_vertical: int, horizontal_accuracy: int,
    vertical_accuracy: int, home: Geodetic,
) -> ThreatPosition | None:
    """A Remote ID location: identity from id_or_mac; None when lat and lon are both 0 (unknown).

    ``home.alt_m`` must be on the WGS84 datum for ``altitude_geodetic``; an
    unknown altitude (-1000 m) puts the drone at our level with UNKNOWN_SIGMA_M
    vertically. Direction or speed unknown (36100 cdeg, 25500 cm/s): no
    velocity; vertical speed unknown (6300 cm/s): no climb.
    """
    altitude = None if altitude_geodetic <= ODID_ALTITUDE_UNKNOWN_M else altitude_geodetic
    position = local_from_degE7(latitude, longitude, altitude, home)  # lat and lon both 0: unknown
    if position is None:
        return None
    velocity = None
    if direction != ODID_DIRECTION_UNKNOWN_CDEG and speed_horizontal != ODID_SPEED_UNKNOWN_CMPS:
        climb = 0.0 if speed_vertical == ODID_VERTICAL_SPEED_UNKNOWN_CMPS else m_from_cm(speed_vertical)
        velocity = velocity_from_course(rad_from_cdeg(direction), m_from_cm(speed_horizontal), climb)
    vertical = UNKNOWN_SIGMA_M if altitude is None else odid_sigma_m(vertical_accuracy, ODID_VERTICAL_ACCURACY_M)
    return ThreatPosition(
        t, remote_id_identity(id_or_mac), position, "remote_id", velocity,
        odid_sigma_m(horizontal_accuracy, ODID_HORIZONTAL_ACCURACY_M), vertical,
    )


def from_obstacle_distance_3d(
    t: float, frame: int, x: float, y: float, z: float, min_distance: float, max_distance: float,
    obstacle_id: int = UINT16_MAX,
) -> ThreatDetection | None:
    """An obstacle sensor's detection: anonymous (the tracker associates it).

    None for a frame guardian cannot place (only MAV_FRAMES), a non-finite
    position, or a range outside the sensor's [min_distance, max_distance].
    The sensor's own obstacle_id (UINT16_MAX = unknown) is kept for logs but
    not trusted as an identity: it restarts with the sensor.
    """
    name = MAV_FRAMES.get(frame)
    if name is None or not all(math.isfinite(v) for v in (x, y, z)):
        return None
    if name != "local_ned" and not (min_distance <= math.sqrt(x * x + y * y + z * z) <= max_distance):
        return None
    return ThreatDetection(t, (x, y, z), name, "obstacle", None if obstacle_id == UINT16_MAX else obstacle_id)


__all__ = [
    "MAV_FRAMES",
    "UNKNOWN_SIGMA_M",
    "adsb_identity",
    "body_to_ned",
    "detection_position",
    "from_adsb_vehicle",
    "from_global_position_int",
    "from_obstacle_distance_3d",
    "from_open_drone_id_location",
    "mavlink_identity",
    "odid_sigma_m",
    "remote_id_identity",
    "velocity_from_course",
]
