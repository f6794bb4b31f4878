"""Unit conversions at the MAVLink edge: one function per conversion.

Inside guardian and the simulator everything is SI (m, s, rad, m/s) in a local
NED frame about the home position; MAVLink carries degE7, mm, cm, cdeg.

Geodetic <-> local uses the flat-earth (equirectangular) approximation
ArduPilot itself uses for navigation (``AP_Common/Location.cpp``:
``LOCATION_SCALING_FACTOR`` = 2 pi R / 360 / 1e7 m per degE7 of latitude with
R = 6378100 m, ``RADIUS_OF_EARTH`` in ``AP_Math/definitions.h``, and longitude
scaled by cos(latitude)). Its error grows with the square of the distance
from home: well under a centimetre within a kilometre, which is the scale of
an encounter. Here the longitude scale is taken at the home latitude, so the
two conversions are exact inverses of each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Earth radius ArduPilot uses for its flat-earth navigation maths (m).
EARTH_RADIUS_M = 6378100.0
#: Metres per radian of latitude (the flat-earth scale).
_M_PER_RAD = EARTH_RADIUS_M


@dataclass(frozen=True, slots=True)
class Geodetic:
    """A WGS84 position: latitude and longitude in degrees, altitude AMSL in metres."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


# ---------------------------------------------------------------- angles


def degE7_from_deg(deg: float) -> int:
    """Degrees -> degE7 (int32 lat/lon fields), rounded to the nearest unit (~1 cm)."""
    return int(round(deg * 1e7))


def deg_from_degE7(degE7: int) -> float:
    """degE7 -> degrees."""
    return degE7 * 1e-7


def cdeg_from_rad(rad: float) -> int:
    """Radians -> centidegrees, rounded (ATTITUDE is rad; HOME/GPS/ODID headings are cdeg)."""
    return int(round(math.degrees(rad) * 100.0))


def rad_from_cdeg(cdeg: float) -> float:
    """Centidegrees -> radians."""
    return math.radians(cdeg / 100.0)


def heading_cdeg_from_rad(rad: float) -> int:
    """A heading in radians (any range) -> centidegrees in [0, 35999], as GLOBAL_POSITION_INT.hdg wants."""
    return int(round(math.degrees(rad) * 100.0)) % 36000


# ---------------------------------------------------------------- lengths and speeds


def mm_from_m(m: float) -> int:
    """Metres -> millimetres, rounded (altitudes in GLOBAL_POSITION_INT, HOME_POSITION, GPS_RAW_INT)."""
    return int(round(m * 1000.0))


def m_from_mm(mm: float) -> float:
    """Millimetres -> metres."""
    return mm / 1000.0


def cm_from_m(m: float) -> int:
    """Metres (or m/s) -> centimetres (cm/s), rounded (GLOBAL_POSITION_INT vx/vy/vz, GPS_RAW_INT vel)."""
    return int(round(m * 100.0))


def m_from_cm(cm: float) -> float:
    """Centimetres (cm/s) -> metres (m/s)."""
    return cm / 100.0


# ---------------------------------------------------------------- geodetic <-> local NED


def ned_from_geodetic(position: Geodetic, home: Geodetic) -> tuple[float, float, float]:
    """A geodetic position -> local NED metres about ``home`` (flat earth, see the module docstring)."""
    north = math.radians(position.lat_deg - home.lat_deg) * _M_PER_RAD
    east = math.radians(_wrap_180(position.lon_deg - home.lon_deg)) * _M_PER_RAD * _lon_scale(home.lat_deg)
    down = home.alt_m - position.alt_m
    return north, east, down


def geodetic_from_ned(north: float, east: float, down: float, home: Geodetic) -> Geodetic:
    """Local NED metres about ``home`` -> a geodetic position (the inverse of :func:`ned_from_geodetic`)."""
    lat = home.lat_deg + math.degrees(north / _M_PER_RAD)
    lon = _wrap_180(home.lon_deg + math.degrees(east / (_M_PER_RAD * _lon_scale(home.lat_deg))))
    return Geodetic(lat, lon, home.alt_m - down)


def local_from_degE7(lat_e7: int, lon_e7: int, alt_m: float | None, home: Geodetic) -> tuple[float, float, float] | None:
    """degE7 latitude/longitude and an altitude (on home's datum) to local NED about ``home``.

    None when it is no position: not a latitude/longitude, or the 0, 0 that MAVLink
    senders use for "unknown". An unknown altitude (None) is taken as home's level.
    """
    lat, lon = deg_from_degE7(lat_e7), deg_from_degE7(lon_e7)
    if not valid_lat_lon(lat, lon) or (lat_e7 == 0 and lon_e7 == 0):
        return None
    return ned_from_geodetic(Geodetic(lat, lon, home.alt_m if alt_m is None else alt_m), home)


def valid_lat_lon(lat_deg: float, lon_deg: float) -> bool:
    """True for a finite latitude in [-90, 90] and longitude in [-180, 180] (ArduPilot's check_latlng)."""
    return math.isfinite(lat_deg) and math.isfinite(lon_deg) and abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0


def _lon_scale(lat_deg: float) -> float:
    # ArduPilot clamps the scale so it never reaches zero at the poles.
    return max(0.01, math.cos(math.radians(lat_deg)))


def _wrap_180(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0
