"""Build MAVLink messages as they arrive off a link: packed by a given system and component, then parsed."""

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
