"""Build MAVLink messages as they arrive off a link: packed by a given system and component, then parsed."""

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.units import Geodetic, degE7_from_deg, geodetic_from_ned, mm_from_m

HOME = Geodetic(51.4545, -2.5879, 20.0)


def received(message, system=1, component=1):
    sender = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    frame = message.pack(sender)
    return mavlink.MAVLink(None).parse_buffer(frame)[0]


def frame(message, system=1, component=1, sender=None):
    sender = sender or mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    return bytes(message.pack(sender))


def home_position(home=HOME):
    return mavlink.MAVLink_home_position_message(
        degE7_from_deg(home.lat_deg), degE7_from_deg(home.lon_deg), mm_from_m(home.alt_m), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)


def global_position(t_ms, north, east, down=0.0, home=HOME, vn=0.0, ve=0.0):
    place = geodetic_from_ned(north, east, down, home)
    return mavlink.MAVLink_global_position_int_message(
        t_ms, degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), mm_from_m(place.alt_m),
        mm_from_m(-down), int(round(vn * 100)), int(round(ve * 100)), 0, 9000)


def heartbeat(mode=10, armed=True, vehicle_type=mavlink.MAV_TYPE_GROUND_ROVER,
              autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return mavlink.MAVLink_heartbeat_message(vehicle_type, autopilot, base, mode, 4, 3)


# ------------------------------------------------------------ fuzzing

INT_RANGES = {"int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
              "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
              "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
FLOATS = (math.nan, math.inf, -math.inf, 0.0, -1.0, 1e30, -1e30)


def random_value(rng, kind, length):
    """A value for a field of MAVLink type ``kind`` (an array of ``length`` if non-zero): extremes and NaN often."""
    if kind == "char":
        return bytes(rng.integers(0, 256, size=length, dtype=np.uint8)) if length else b"x"
    if kind in ("float", "double"):
        pick = lambda: float(rng.choice(FLOATS)) if rng.random() < 0.3 else float(rng.normal(0, 1e4))  # noqa: E731
    else:
        low, high = INT_RANGES[kind]
        extremes = (low, high, 0)
        pick = lambda: int(rng.choice(extremes)) if rng.random() < 0.3 else int(  # noqa: E731
            rng.integers(low, high, endpoint=True, dtype=np.uint64 if low == 0 else np.int64))
    return [pick() for _ in range(length)] if length else pick()


def random_message(rng, msg_class):
    """An instance of a pymavlink message class with every field drawn by random_value."""
    values = [random_value(rng, kind, length)
              for kind, length in zip(msg_class.fieldtypes, msg_class.array_lengths)]
    return msg_class(*values)
