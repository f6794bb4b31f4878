"""guardian's MAVLink codec, sans-I/O: decoded messages in, core events out; reports and commands as messages.

Time: the core runs on the autopilot's clock. Own-state messages carry it
(``time_boot_ms``); a threat message is stamped with the latest autopilot time
seen, since a threat's own clock (another system's boot time) means nothing
here. Replaying a log therefore reproduces the live run's times exactly.

What the autopilot's messages say goes through guardian's beliefs about it
(guardian/beliefs/), each a state machine that no single frame can move: who
the autopilot is (HEARTBEAT type, latched at first contact), its clock
(stamps checked against the link's clock; reboots and re-anchoring only on
consistent evidence), where home is (believed only near the rover's own
position; the origin then stays put) and its battery (one streamed source, no
implausible jumps). A message they refuse is dropped and counted in
``rejected`` by reason.

Positions: GLOBAL_POSITION_INT and friends convert to local NED about the
believed home (units.ned_from_geodetic); until it is known no position is
passed on, so every event the core sees is in one frame.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.beliefs.battery import BatteryBelief
from guardian.beliefs.clock import ClockBelief
from guardian.beliefs.identity import Identity, IdentityBelief
from guardian.beliefs.places import HomeBelief
from guardian.config import BeliefsConfig
from guardian.events import Event, OwnState
from guardian.tracking import measurements
from guardian.mavlink.units import (
    Geodetic,
    deg_from_degE7,
    local_from_degE7,
    m_from_cm,
    m_from_mm,
    rad_from_cdeg,
    valid_lat_lon,
)

THREAT_SOURCES = frozenset({"ADSB_VEHICLE", "OPEN_DRONE_ID_LOCATION", "OBSTACLE_DISTANCE_3D"})
#: Handed on as they are, for the commander (ACKs, target feedback) and the mission downloads.
LINK_MESSAGES = frozenset({"COMMAND_ACK", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK", "MISSION_REQUEST_INT",
                           "MISSION_REQUEST", "STATUSTEXT", "POSITION_TARGET_GLOBAL_INT", "PARAM_VALUE"})
#: Every message the decoder acts on; anything else it drops unread (replay need not decode it).
WANTED_MESSAGES = THREAT_SOURCES | LINK_MESSAGES | {
    "HEARTBEAT", "HOME_POSITION", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYS_STATUS", "MISSION_CURRENT"}
WANTED_MESSAGE_IDS = frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in WANTED_MESSAGES)
UNKNOWN_HEADING_CDEG = 65535  # GLOBAL_POSITION_INT.hdg when unknown
UNKNOWN_BATTERY = -1  # BATTERY_STATUS / SYS_STATUS battery_remaining when unknown
FIRST_BATTERY_MONITOR = 0  # BATTERY_STATUS.id of the battery guardian watches (ArduPilot: BATT_*, monitor 1)
GCS_SYSTEM_ID = 255


@dataclass(frozen=True, slots=True)
class AutopilotStatus:
    """The autopilot's HEARTBEAT: its mode (custom_mode), whether it is armed, and what it is.

    ``autopilot`` (MAV_AUTOPILOT) and ``vehicle_type`` (MAV_TYPE) say how to read
    the mode: only the command profile that fits them knows what the number means
    (guardian/mavlink/profiles/), so they have no default.
    """

    mode: int
    armed: bool
    autopilot: int
    vehicle_type: int


@dataclass(frozen=True, slots=True)
class MissionState:
    """MISSION_CURRENT: the current item and how many the mission has."""

    seq: int
    total: int


class TelemetryDecoder:
    """Turns what the autopilot and the threat sources send into core events and link notes.

    ``decode(message, now)`` (``now``: the link's clock) returns a list of core
    events (OwnState, ThreatPosition) and notes for the link layer
    (AutopilotStatus from a believed HEARTBEAT, MissionState, the raw
    COMMAND_ACK, POSITION_TARGET_GLOBAL_INT and mission-protocol messages).
    Messages that cannot be used are dropped and counted in ``rejected`` by
    reason (a counter the service shares with its other parts).
    """

    def __init__(
        self,
        own_system: int = 1,
        own_component: int = 1,
        threat_systems: frozenset[int] | None = None,
        friendly_systems: frozenset[int] = frozenset({GCS_SYSTEM_ID}),
        beliefs: BeliefsConfig = BeliefsConfig(),
        rejected: Counter[str] | None = None,
        threat_icao_addresses: frozenset[int] | None = None,
        threat_remote_ids: frozenset[str] | None = None,
    ):
        self.own_system = own_system
        self.own_component = own_component
        # None: any other system that reports a position or forwards reports (the own system always may).
        self.threat_systems = threat_systems
        # The threat identities each source may name (None: any), as guardian/tracking/measurements names them.
        self.allowed_identities: dict[str, frozenset[str] | None] = {
            "adsb": None if threat_icao_addresses is None else frozenset(
                measurements.adsb_identity(a) for a in threat_icao_addresses),
            "remote_id": None if threat_remote_ids is None else frozenset(
                f"remote_id:{uas_id}" for uas_id in threat_remote_ids),
        }
        self.friendly_systems = friendly_systems
        self.rejected: Counter[str] = rejected if rejected is not None else Counter()
        self.identity = IdentityBelief(beliefs.identity_change_s, self.rejected)
        self.clock = ClockBelief(beliefs.clock_confirm_s, beliefs.reboot_messages, rejected=self.rejected)
        self.places = HomeBelief(beliefs.max_from_home_m, self.rejected)
        self.battery = BatteryBelief(beliefs.battery_confirm_s, self.rejected)
        self.autopilot_messages: Counter[int] = Counter()  # by message id, all the autopilot sent (stream rates)

    @property
    def beliefs(self) -> tuple:
        return self.identity, self.clock, self.places, self.battery

    @property
    def home(self) -> Geodetic | None:
        """The local frame's origin: the first home believed."""
        return self.places.origin

    @property
    def home_moved_m(self) -> float:
        return self.places.moved_m

    @property
    def autopilot_t(self) -> float | None:
        return self.clock.autopilot_t

    @property
    def reboots(self) -> int:
        return self.clock.reboots

    @property
    def battery_pct(self) -> float | None:
        return self.battery.pct

    def take_reports(self) -> list[dict]:
        return [report for belief in self.beliefs for report in belief.take_reports()]

    def decode(self, message, now: float) -> list:
        kind = message.get_type()
        system = message.get_srcSystem()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
            self.rejected["unparseable_or_unknown_message"] += 1
            return []
        if kind in THREAT_SOURCES:
            # Receivers and sensors: whoever forwards them (the autopilot, a peripheral), the threat is elsewhere;
            # the forwarder must still be allowed to report threats.
            if system != self.own_system and self.threat_systems is not None and system not in self.threat_systems:
                self.rejected["threat_report_from_unlisted_system"] += 1
                return []
            return self._threat_source(kind, message)
        if system == self.own_system and message.get_srcComponent() == self.own_component:
            self.autopilot_messages[message.get_msgId()] += 1
            return self._from_autopilot(kind, message, now)
        return self._from_other(kind, system, message)

    # ------------------------------------------------------------ own rover

    def _from_autopilot(self, kind: str, message, now: float) -> list:
        if kind == "HEARTBEAT":
            if message.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER):
                return []
            # The beliefs' confirmation windows run on the autopilot's clock (guardian/beliefs/clock.py).
            if not self.identity.observe(Identity(int(message.autopilot), int(message.type)),
                                         self.clock.extrapolate(now)):
                return []
            armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            return [AutopilotStatus(int(message.custom_mode), armed, int(message.autopilot), int(message.type))]
        if kind == "HOME_POSITION":
            place = self._geodetic(message.latitude, message.longitude, message.altitude, "home_position_invalid")
            if place is not None:
                self.places.fire("home", place, now)
            return []
        if kind == "GLOBAL_POSITION_INT":
            return self._own_position(message, now)
        if kind == "BATTERY_STATUS":
            if message.id == FIRST_BATTERY_MONITOR:
                self._battery("BATTERY_STATUS", message.battery_remaining, now)
            return []
        if kind == "SYS_STATUS":
            self._battery("SYS_STATUS", message.battery_remaining, now)
            return []
        if kind == "MISSION_CURRENT":
            return [MissionState(int(message.seq), int(getattr(message, "total", 0) or 0))]
        if kind in LINK_MESSAGES:
            return [message]
        return []

    def _geodetic(self, lat_e7: int, lon_e7: int, alt_mm: int, reason: str) -> Geodetic | None:
        lat, lon = deg_from_degE7(lat_e7), deg_from_degE7(lon_e7)
        if not valid_lat_lon(lat, lon) or (lat_e7 == 0 and lon_e7 == 0):
            self.rejected[reason] += 1
            return None
        return Geodetic(lat, lon, m_from_mm(alt_mm))

    def _own_position(self, message, now: float) -> list[Event]:
        t = self.clock.stamp(message.time_boot_ms / 1000.0, now)
        if t is None:
            return []  # late, or stamped off the autopilot's clock: the clock belief counted why
        if self.home is None:
            place = self._geodetic(message.lat, message.lon, message.alt, "own_position_invalid_lat_lon")
            if place is not None:
                self.places.fire("fix", place, now)  # what a home report is checked against
                self.rejected["own_position_before_home"] += 1
            return []
        local = self._local(message.lat, message.lon, message.alt, "own_position")
        if local is None:
            return []
        velocity = (m_from_cm(message.vx), m_from_cm(message.vy), m_from_cm(message.vz))
        heading = 0.0 if message.hdg == UNKNOWN_HEADING_CDEG else rad_from_cdeg(message.hdg)
        return [OwnState(t, local, velocity, heading, self.battery.pct)]

    def _battery(self, source: str, remaining: int, now: float) -> None:
        if remaining == UNKNOWN_BATTERY:
            return
        if not 0 <= remaining <= 100:
            self.rejected["battery_out_of_range"] += 1
            return
        self.battery.observe(source, float(remaining), self.clock.extrapolate(now))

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
        allowed = self.allowed_identities.get(getattr(event, "source", None))
        if allowed is not None and event.threat_id not in allowed:
            self.rejected[f"{event.source}_identity_not_listed"] += 1
            return []
        return [event]
