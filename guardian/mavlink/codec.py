"""guardian's MAVLink codec, sans-I/O: decoded messages in, core events out; reports and commands as messages.

Time: the core runs on the autopilot's clock. Own-state messages carry it
(``time_boot_ms``); a threat message is stamped with the latest autopilot time
seen, since a threat's own clock (another system's boot time) means nothing
here. Replaying a log therefore reproduces the live run's times exactly.

A reboot of the autopilot starts its clock again from 0; a jump back of more
than REBOOT_JUMP_S is taken for one, and the core's time carries on from where
it was (``reboots`` counts them). A smaller step back is a late or duplicated
message, dropped as such.

Positions: GLOBAL_POSITION_INT and friends convert to local NED about the first
HOME_POSITION the autopilot reports (units.ned_from_geodetic); until it is known
no position is passed on, so every event the core sees is in one frame. That
origin then stays put: ArduPilot Rover moves its home while disarmed
(``Rover::update_home``) and on DO_SET_HOME, and a moving origin would shift the
goal and refuges, placed once, against everything placed later.
``home_moved_m`` says how far the autopilot's home now is from the origin.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import Event, OwnState
from guardian.tracking import measurements
from guardian.mavlink.units import (
    Geodetic,
    deg_from_degE7,
    local_from_degE7,
    m_from_cm,
    m_from_mm,
    ned_from_geodetic,
    rad_from_cdeg,
    valid_lat_lon,
)

THREAT_SOURCES = frozenset({"ADSB_VEHICLE", "OPEN_DRONE_ID_LOCATION", "OBSTACLE_DISTANCE_3D"})
LINK_MESSAGES = frozenset({"COMMAND_ACK", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK", "MISSION_REQUEST_INT",
                           "MISSION_REQUEST", "STATUSTEXT"})
#: Every message the decoder acts on; anything else it drops unread (replay need not decode it).
WANTED_MESSAGES = THREAT_SOURCES | LINK_MESSAGES | {
    "HEARTBEAT", "HOME_POSITION", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYS_STATUS", "MISSION_CURRENT"}
WANTED_MESSAGE_IDS = frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in WANTED_MESSAGES)
UNKNOWN_HEADING_CDEG = 65535  # GLOBAL_POSITION_INT.hdg when unknown
UNKNOWN_BATTERY = -1  # BATTERY_STATUS / SYS_STATUS battery_remaining when unknown
GCS_SYSTEM_ID = 255
REBOOT_JUMP_S = 5.0  # a step back in time_boot_ms larger than this: the autopilot rebooted


@dataclass(frozen=True, slots=True)
class AutopilotStatus:
    """The autopilot's HEARTBEAT: its mode (custom_mode), whether it is armed, and what it is.

    ``autopilot`` (MAV_AUTOPILOT) and ``vehicle_type`` (MAV_TYPE) say how to read
    the mode: custom_mode 4 is HOLD on ArduPilot Rover but GUIDED on ArduCopter.
    """

    mode: int
    armed: bool
    autopilot: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    vehicle_type: int = mavlink.MAV_TYPE_GROUND_ROVER


@dataclass(frozen=True, slots=True)
class MissionState:
    """MISSION_CURRENT: the current item and how many the mission has."""

    seq: int
    total: int


class TelemetryDecoder:
    """Turns what the autopilot and the threat sources send into core events and link notes.

    ``decode(message)`` returns a list of core events (OwnState, ThreatPosition)
    and notes for the link layer (AutopilotStatus, MissionState, the raw
    COMMAND_ACK and mission-protocol messages). Messages that cannot be used are
    dropped and counted in ``rejected`` by reason.
    """

    def __init__(
        self,
        own_system: int = 1,
        own_component: int = 1,
        threat_systems: frozenset[int] | None = None,
        friendly_systems: frozenset[int] = frozenset({GCS_SYSTEM_ID}),
    ):
        self.own_system = own_system
        self.own_component = own_component
        self.threat_systems = threat_systems  # None: any other system that reports a position
        self.friendly_systems = friendly_systems
        self.home: Geodetic | None = None  # the local frame's origin: the first home reported
        self.home_moved_m = 0.0
        self.autopilot_t: float | None = None
        self.reboots = 0
        self._clock_offset_s = 0.0  # added to time_boot_ms after a reboot, so core time runs on
        self.battery_pct: float | None = None
        self.rejected: Counter[str] = Counter()
        self.autopilot_messages: Counter[int] = Counter()  # by message id, all the autopilot sent (stream rates)

    def decode(self, message) -> list:
        kind = message.get_type()
        system = message.get_srcSystem()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
            self.rejected["unparseable_or_unknown_message"] += 1
            return []
        if kind in THREAT_SOURCES:
            # Receivers and sensors: whoever forwards them (the autopilot, a peripheral), the threat is elsewhere.
            return self._threat_source(kind, message)
        if system == self.own_system and message.get_srcComponent() == self.own_component:
            self.autopilot_messages[message.get_msgId()] += 1
            return self._from_autopilot(kind, message)
        return self._from_other(kind, system, message)

    # ------------------------------------------------------------ own rover

    def _from_autopilot(self, kind: str, message) -> list:
        if kind == "HEARTBEAT":
            if message.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER):
                return []
            armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            return [AutopilotStatus(int(message.custom_mode), armed, int(message.autopilot), int(message.type))]
        if kind == "HOME_POSITION":
            return self._home(message)
        if kind == "GLOBAL_POSITION_INT":
            return self._own_position(message)
        if kind == "BATTERY_STATUS":
            self._battery(message.battery_remaining)
            return []
        if kind == "SYS_STATUS":
            if self.battery_pct is None:  # BATTERY_STATUS, where sent, is the better source
                self._battery(message.battery_remaining)
            return []
        if kind == "MISSION_CURRENT":
            return [MissionState(int(message.seq), int(getattr(message, "total", 0) or 0))]
        if kind in LINK_MESSAGES:
            return [message]
        return []

    def _home(self, message) -> list:
        lat, lon = deg_from_degE7(message.latitude), deg_from_degE7(message.longitude)
        if not valid_lat_lon(lat, lon) or (message.latitude == 0 and message.longitude == 0):
            self.rejected["home_position_invalid"] += 1
            return []
        reported = Geodetic(lat, lon, m_from_mm(message.altitude))
        if self.home is None:
            self.home = reported
        else:
            north, east, _ = ned_from_geodetic(reported, self.home)
            self.home_moved_m = math.hypot(north, east)
        return []

    def _own_position(self, message) -> list[Event]:
        if not self._clock(message.time_boot_ms):
            return []  # a late packet: its position is older than what the core already has
        local = self._local(message.lat, message.lon, message.alt, "own_position")
        if local is None:
            return []
        velocity = (m_from_cm(message.vx), m_from_cm(message.vy), m_from_cm(message.vz))
        heading = 0.0 if message.hdg == UNKNOWN_HEADING_CDEG else rad_from_cdeg(message.hdg)
        return [OwnState(self.autopilot_t, local, velocity, heading, self.battery_pct)]

    def _clock(self, time_boot_ms: int) -> bool:
        """Advance the autopilot clock; False for a message older than the clock (late, reordered)."""
        t = time_boot_ms / 1000.0 + self._clock_offset_s
        if self.autopilot_t is not None and t < self.autopilot_t:
            if self.autopilot_t - t > REBOOT_JUMP_S:
                self.reboots += 1
                self._clock_offset_s = self.autopilot_t - time_boot_ms / 1000.0
                return True  # this message is the new clock's zero, at the core's present
            # A late duplicate or a reordered packet: the core's time never runs backwards.
            self.rejected["autopilot_clock_went_backwards"] += 1
            return False
        self.autopilot_t = t
        return True

    def _battery(self, remaining: int) -> None:
        if remaining == UNKNOWN_BATTERY:
            return
        if not 0 <= remaining <= 100:
            self.rejected["battery_out_of_range"] += 1
            return
        self.battery_pct = float(remaining)

    def _local(self, lat_e7: int, lon_e7: int, alt_mm: int, what: str) -> tuple[float, float, float] | None:
        if self.home is None:
            self.rejected[f"{what}_before_home"] += 1
            return None
        local = local_from_degE7(lat_e7, lon_e7, m_from_mm(alt_mm), self.home)
        if local is None:
            self.rejected[f"{what}_invalid_lat_lon"] += 1
        return local

    # --------------------------------------------------------------- threats

    def _from_other(self, kind: str, system: int, message) -> list:
        if kind != "GLOBAL_POSITION_INT" or system in self.friendly_systems or system == self.own_system:
            return []  # our own vehicle's other components (guardian included) are not threats
        if self.threat_systems is not None and system not in self.threat_systems:
            self.rejected["position_from_unknown_system"] += 1
            return []
        if not self._ready("threat_position"):
            return []
        threat = measurements.from_global_position_int(
            self.autopilot_t, system, message.lat, message.lon, message.alt, message.vx, message.vy, message.vz,
            self.home)
        return self._placed(threat, "threat_position")

    def _threat_source(self, kind: str, message) -> list:
        what = kind.lower()
        if not self._ready(what):
            return []
        t = self.autopilot_t
        if kind == "ADSB_VEHICLE":
            event = measurements.from_adsb_vehicle(
                t, message.ICAO_address, message.lat, message.lon, message.altitude, message.heading,
                message.hor_velocity, message.ver_velocity, message.flags, self.home)
        elif kind == "OPEN_DRONE_ID_LOCATION":
            event = measurements.from_open_drone_id_location(
                t, message.id_or_mac, message.latitude, message.longitude, message.altitude_geodetic,
                message.direction, message.speed_horizontal, message.speed_vertical, message.horizontal_accuracy,
                message.vertical_accuracy, self.home)
        else:
            event = measurements.from_obstacle_distance_3d(
                t, message.frame, message.x, message.y, message.z, message.min_distance, message.max_distance,
                message.obstacle_id)
        return self._placed(event, what)

    def _ready(self, what: str) -> bool:
        if self.autopilot_t is None:
            self.rejected[f"{what}_before_autopilot_clock"] += 1
            return False
        if self.home is None:
            self.rejected[f"{what}_before_home"] += 1
            return False
        return True

    def _placed(self, event, what: str) -> list:
        if event is None:
            self.rejected[f"{what}_unusable"] += 1
            return []
        return [event]
