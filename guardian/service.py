"""The whole guardian as one sans-I/O protocol object: MAVLink bytes in, MAVLink bytes and log records out.

``receive(data, now)`` takes whatever bytes the link delivered (a datagram, a
piece of a TCP stream, one .tlog record) and ``poll(now)`` lets time pass;
``take_outgoing()`` and ``take_records()`` hand back the packets to send and
the decision-log records to write. ``now`` is the link's clock (monotonic
seconds live, the log's timestamps in replay); the core itself runs on the
autopilot's clock, carried by the telemetry. The asyncio daemon and replay
are thin shells around this object, so both take the same decisions from the
same messages.
"""

from __future__ import annotations

import zlib
from collections import Counter

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig, LatLon
from guardian.core import GuardianCore
from guardian.events import (
    Behaviour, GoTo, Hold, MissionGoal, OwnState, Refuges, ThreatDetection, ThreatPosition, Tick, Vec2,
)
from guardian.mavlink.codec import WANTED_MESSAGE_IDS, AutopilotStatus, MissionState, TelemetryDecoder
from guardian.mavlink.commander import CommandingConfig, RoverCommander, unsupported_autopilot
from guardian.mavlink.links import open_links
from guardian.mavlink.mission import MISSION_TYPES, MissionDownloader
from guardian.mavlink.streams import StreamRequester
from guardian.mavlink.units import Geodetic, geodetic_from_ned, local_from_degE7, ned_from_geodetic
from guardian.tracking.prediction import predict_encounter

SEVERITY = {"critical": mavlink.MAV_SEVERITY_CRITICAL, "warning": mavlink.MAV_SEVERITY_WARNING,
            "notice": mavlink.MAV_SEVERITY_NOTICE, "info": mavlink.MAV_SEVERITY_INFO}
STATUSTEXT_LEN = 50
HOME_REQUEST_PERIOD_S = 1.0
#: How often the shell lets time pass (poll); replay steps the log's clock by the same period.
POLL_PERIOD_S = 0.1
MAX_REPORTED_S = 3600.0  # COLLISION.time_to_minimum_delta is a float; keep "never" finite for ground stations
MOVING_RESPONSES = frozenset({Behaviour.FLEE, Behaviour.PROTEAN, Behaviour.REFUGE, Behaviour.AUTOTOMY, Behaviour.EVADE})
MAX_EXTRAPOLATION_S = 0.5
WAYPOINT_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_WAYPOINT})
RALLY_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_RALLY_POINT})


def collision_source(threat_id: str) -> tuple[int, int]:
    """COLLISION's (src, id) for a threat: MAVLink system ids and ICAO addresses as numbers, others hashed."""
    kind, _, key = threat_id.partition(":")
    if kind == "adsb":
        return mavlink.MAV_COLLISION_SRC_ADSB, int(key, 16) if key else 0
    if kind == "mavlink" and key.isdigit():
        return mavlink.MAV_COLLISION_SRC_MAVLINK_GPS_GLOBAL_INT, int(key)
    return mavlink.MAV_COLLISION_SRC_MAVLINK_GPS_GLOBAL_INT, zlib.crc32(threat_id.encode())


class GuardianService:
    def __init__(self, config: GuardianConfig, rng: np.random.Generator, signing_timestamp: int = 0):
        daemon = config.daemon
        self.config = config
        link = daemon.link
        self.mav = mavlink.MAVLink(None, srcSystem=link.system_id, srcComponent=link.component_id)
        # One framer per link, signatures checked by guardian itself (guardian/mavlink/links.py, signing.py).
        self.signing, self.links = open_links(daemon, signing_timestamp, WANTED_MESSAGE_IDS)
        if daemon.signing.key is not None:
            self._setup_signing(signing_timestamp)
        self.decoder = TelemetryDecoder(
            own_system=link.system_id,
            own_component=link.autopilot_component,
            threat_systems=frozenset(link.threat_systems) if link.threat_systems is not None else None,
            friendly_systems=frozenset(link.friendly_systems),
        )
        self.core = GuardianCore(config, rng)
        self.commander = RoverCommander(
            CommandingConfig(link.system_id, link.autopilot_component, daemon.commands.ack_timeout_s,
                             daemon.commands.ack_attempts, daemon.commands.on_failure),
            to_global=self.to_global,
        )
        self.downloads = {name: MissionDownloader(kind, link.system_id, link.autopilot_component)
                          for name, kind in MISSION_TYPES.items()}
        streams = daemon.streams
        self.streams = StreamRequester(
            {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: streams.position_hz,
             mavlink.MAVLINK_MSG_ID_SYS_STATUS: streams.status_hz,
             mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: streams.status_hz},
            link.system_id, link.autopilot_component, ack_timeout_s=daemon.commands.ack_timeout_s,
        ) if streams.request else None
        self.mission_total: int | None = None
        self.rally_after_mission = False
        self.loaded: dict[str, list] = {}  # downloaded items not yet placed (no home yet)
        self.outgoing: list[bytes] = []
        self.records: list[dict] = []
        self.counters: Counter[str] = Counter()
        self.started_at: float | None = None  # link time of the autopilot's first heartbeat
        self.last_own_at: float | None = None
        self.first_own_at: float | None = None
        self.polled_at: float | None = None  # link time of the last poll: the service's present
        self.last_heartbeat_at: float | None = None
        self.degraded: str | None = None
        self.autopilot_status: AutopilotStatus | None = None  # its last HEARTBEAT (mode, armed, firmware)
        self._disarmed_said = False
        # Why guardian only advises (decides, logs, reports, never commands), or None while it commands.
        self.advisory: str | None = "set in the configuration" if daemon.commands.advisory else None
        self.next_heartbeat_at = 0.0
        self.next_collision_at = 0.0
        self.next_home_request_at = 0.0
        self.behaviour = self.core.behaviour
        self.last_decision_t = 0.0
        self.last_record_t = float("-inf")
        self._commands_logged = 0

    def _setup_signing(self, timestamp: int) -> None:
        signing = self.config.daemon.signing
        self.mav.signing.secret_key = signing.key
        self.mav.signing.link_id = signing.link_id
        self.mav.signing.timestamp = timestamp  # 10 us units since 2015-01-01, from the shell's clock
        self.mav.signing.sign_outgoing = True  # outgoing only: what comes in is checked by self.signing

    # ------------------------------------------------------------ input

    def receive(self, data: bytes, now: float, link: str = "autopilot", datagram: bool = False) -> list[bytes]:
        """Parse one link's bytes (``datagram``: they end on a packet boundary); returns the packets taken
        (for the telemetry log)."""
        reader = self.links[link]
        packets: list[bytes] = []
        for packet, message in reader.read(data, now, datagram):
            packets.append(packet)
            if message is not None:
                self.handle_message(message, now)
        self.counters["received"] += len(packets)
        counts = reader.take_counts()
        if counts:
            self.counters.update(counts)
        for text in reader.take_notices():
            self._notice(text, now, "warning")
        if self.signing is not None:
            # "Timestamp Handling": what guardian signs next follows the newest timestamp it accepted.
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, self.signing.local_timestamp)
        return packets

    def handle_message(self, message, now: float) -> None:
        had_home, reboots, moved = self.decoder.home is not None, self.decoder.reboots, self.decoder.home_moved_m
        items = self.decoder.decode(message)
        if not had_home and self.decoder.home is not None:
            self._apply_places(now)
        if self.decoder.reboots != reboots:
            self.records.append({"kind": "autopilot_rebooted", "link_t": now, "t": self.decoder.autopilot_t})
            self._notice("autopilot rebooted; reloading mission", now, "warning")
            self._start_downloads(now)
            if self.streams is not None:
                self.streams.restart()
        if self.decoder.home_moved_m != moved:
            self.records.append({"kind": "home_moved", "link_t": now, "t": self.decoder.autopilot_t,
                                 "from_origin_m": round(self.decoder.home_moved_m, 2)})
        for item in items:
            if isinstance(item, OwnState):
                self.last_own_at = now
                if self.first_own_at is None:
                    self.first_own_at = now
                self.counters["own_states"] += 1
                self._decide(item, now)
            elif isinstance(item, (ThreatPosition, ThreatDetection)):
                self.core.handle(item, item.t)
                if self.core.own is not None:
                    # Decide now rather than at the next own state: reaction latency counts from here.
                    self._decide(Tick(self._autopilot_time_now(now)), now)
            elif isinstance(item, AutopilotStatus):
                self._autopilot_status(item, now)
            elif isinstance(item, MissionState):
                if self.mission_total is not None and item.total != self.mission_total:
                    self._notice("mission changed; downloading it again", now, "info")
                    self._start_downloads(now)
                self.mission_total = item.total
            else:
                self._link_message(item, now)
        self._flush_commander(now)

    def _autopilot_status(self, status: AutopilotStatus, now: float) -> None:
        self.last_heartbeat_at = now
        previous, self.autopilot_status = self.autopilot_status, status
        self.counters["autopilot_heartbeats"] += 1
        if self.started_at is None:
            self.started_at = now
            self._start_downloads(now)
            if self.advisory is not None:
                self._advise(self.advisory, now, "notice")  # as asked: worth a line, not an alarm
        unsupported = unsupported_autopilot(status)
        if unsupported is not None:
            if self.advisory is None:
                self.advisory = f"no command profile for {unsupported}"
                self.counters["unsupported_autopilot"] += 1
                self._advise(self.advisory, now, "critical")
            return  # its mode numbers mean something else: the commander must not read them
        if status.armed and previous is not None and not previous.armed:
            self.core.navigation = None  # armed again: send whatever the current behaviour asks for
            self._disarmed_said = False
        self.commander.on_status(status, now)

    def _advise(self, reason: str, now: float, severity: str) -> None:
        self.records.append({"kind": "advisory", "link_t": now, "t": self.decoder.autopilot_t, "reason": reason})
        self._notice(f"advisory only: {reason}", now, severity)

    @property
    def commanding(self) -> bool:
        """Whether guardian may command the autopilot now: not advisory, not degraded."""
        return self.advisory is None and self.degraded is None

    def _link_message(self, message, now: float) -> None:
        kind = message.get_type()
        if kind == "COMMAND_ACK":
            if self.streams is not None and message.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                self._send(self.streams.on_ack(message))
                self._flush_streams(now)
                return
            self.commander.on_ack(message, now)
            return
        if kind == "STATUSTEXT":
            self._autopilot_text(message, now)
            return
        for name, download in self.downloads.items():
            was_active = download.active
            self._send(download.on_message(message, now))
            self._download_progress(name, was_active, now)

    def _download_progress(self, name: str, was_active: bool, now: float) -> None:
        download = self.downloads[name]
        if not was_active or download.active:
            return
        if download.done:
            self._mission_loaded(name, now)
        elif download.failed:
            self._notice(f"{name} download failed: {download.failed}", now, "warning")

    def _autopilot_text(self, message, now: float) -> None:
        text = message.text if isinstance(message.text, str) else message.text.decode(errors="replace")
        self.records.append({"kind": "autopilot_status", "link_t": now, "t": self.decoder.autopilot_t,
                             "severity": message.severity, "text": text})
        if "signing" in text.lower() and "reject" in text.lower():
            # Someone is sending the autopilot commands it will not trust: worth a ground station's attention.
            self.counters["autopilot_signing_rejections"] += 1
            self._notice(f"autopilot refused unsigned commands: {text}", now, "critical")

    # ------------------------------------------------------------ deciding

    def _autopilot_time_now(self, now: float) -> float:
        """The autopilot's clock extrapolated to ``now`` from its last own-state reading.

        Own-state time stamps advance only with telemetry; a threat arriving in
        between would otherwise wait for the next own state to be sampled. The
        extrapolation uses the link clock (the log's timestamps in replay, so it
        replays exactly) and never reaches further than one telemetry gap of
        MAX_EXTRAPOLATION_S, nor behind the last decision.
        """
        own_t, own_at = self.core.own.t, self.last_own_at
        ahead = min(max(0.0, now - own_at), MAX_EXTRAPOLATION_S) if own_at is not None else 0.0
        return max(own_t + ahead, self.last_decision_t)

    def _decide(self, event: OwnState | Tick, now: float) -> None:
        self.last_decision_t = max(self.last_decision_t, event.t)
        assessment_before = self.core.assessment
        intents = self.core.handle(event, event.t)
        behaviour = self.core.behaviour
        # By value: a factor re-sampled to the same risk is no change, and the log stays small at high rates.
        rescored = self.core.assessment.contributions != assessment_before.contributions
        due = event.t - self.last_record_t >= self.config.daemon.decision_log_period_s - 1e-9
        if intents or behaviour != self.behaviour or rescored or (isinstance(event, OwnState) and due):
            # A record whenever anything changed, and otherwise at the log period (paths for the plots).
            record = self.core.record(event.t, intents)
            record["link_t"] = now
            self.records.append(record)
            self.last_record_t = event.t
        if behaviour != self.behaviour:
            self._behaviour_changed(behaviour, now)
        if intents and self.commanding:
            self.commander.apply(self._movable(intents, now), event.t, now)

    def _movable(self, intents: list, now: float) -> list:
        """The intents a disarmed rover can take: none that move or hold it.

        A disarmed rover cannot drive, and a GUIDED target left behind would
        send it off the moment someone arms it; the core's navigation is reset
        on arming, so the behaviour then in force is sent afresh.
        """
        if self.autopilot_status is None or self.autopilot_status.armed:
            return intents
        kept = [i for i in intents if not isinstance(i, (GoTo, Hold))]
        if len(kept) != len(intents) and not self._disarmed_said:
            self._disarmed_said = True
            self._notice(f"rover disarmed: not commanding {self.core.behaviour}", now, "warning")
        return kept

    def _behaviour_changed(self, behaviour, now: float) -> None:
        assessment = self.core.assessment
        threat = f", threat {assessment.threat_id}" if assessment.threat_id else ""
        severity = "info" if behaviour == Behaviour.GOAL else "warning"
        self._notice(f"{behaviour} (risk {assessment.total:.1f}{threat})", now, severity)
        self.behaviour = behaviour

    # -------------------------------------------------------------- time

    def poll(self, now: float) -> None:
        self.polled_at = now
        if now >= self.next_heartbeat_at:
            status = mavlink.MAV_STATE_CRITICAL if self.degraded else mavlink.MAV_STATE_ACTIVE
            self._send([mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, status, 3)])
            self.next_heartbeat_at = now + self.config.daemon.link.heartbeat_period_s
        if self.started_at is not None and self.decoder.home is None and now >= self.next_home_request_at:
            self._send([mavlink.MAVLink_command_long_message(
                self.config.daemon.link.system_id, self.config.daemon.link.autopilot_component,
                mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)])
            self.next_home_request_at = now + HOME_REQUEST_PERIOD_S
        for name, download in self.downloads.items():
            was_active = download.active
            self._send(download.poll(now))
            self._download_progress(name, was_active, now)
        self._check_health(now)
        if self.streams is not None and self.last_heartbeat_at is not None and (
                now - self.last_heartbeat_at <= self.config.daemon.safety.heartbeat_timeout_s):
            # Only while the autopilot is there to answer: a lost link is not a slow stream.
            self._send(self.streams.poll(now, self.decoder.autopilot_messages))
            self._flush_streams(now)
        if now >= self.next_collision_at and self.core.threat_positions and self.core.own is not None:
            self._send(self.collision_reports())
            self.next_collision_at = now + self.config.daemon.link.collision_period_s
        self.commander.poll(now)
        self._flush_commander(now)

    def _check_health(self, now: float) -> None:
        if self.started_at is None:
            return
        safety = self.config.daemon.safety
        problem = None
        if self.last_heartbeat_at is not None and now - self.last_heartbeat_at > safety.heartbeat_timeout_s:
            problem = f"autopilot heartbeat lost for {now - self.last_heartbeat_at:.1f} s"
        elif now - (self.last_own_at if self.last_own_at is not None else self.started_at) > safety.stale_telemetry_s:
            problem = "own-state telemetry stale"
        if problem and self.degraded is None:
            self.degraded = problem
            self.records.append({"kind": "degraded", "link_t": now, "t": self.decoder.autopilot_t, "reason": problem})
            self._notice(f"degraded: {problem}", now, "critical")
            if safety.degraded_action == "hold" and self.advisory is None:
                self.commander.hold_now(self.decoder.autopilot_t, now, problem)
        elif problem is None and self.degraded is not None:
            self.records.append({"kind": "recovered", "link_t": now, "t": self.decoder.autopilot_t})
            self._notice("telemetry back; guardian resumes", now, "notice")
            self.degraded = None
            self.core.navigation = None  # re-send whatever the current behaviour asks for

    # ------------------------------------------------------------ mission

    def _start_downloads(self, now: float) -> None:
        # One download at a time: the mission first, then the rally points.
        self._send(self.downloads["mission"].start(now))
        self.rally_after_mission = True

    def _mission_loaded(self, name: str, now: float) -> None:
        self.loaded[name] = self.downloads[name].items
        if name == "mission" and self.rally_after_mission:
            self.rally_after_mission = False
            self._send(self.downloads["rally"].start(now))
        self._apply_places(now)

    def _apply_places(self, now: float) -> None:
        """Goal and refuges from the downloaded items; they need home to be placed, so wait for it."""
        if self.decoder.home is None:
            return
        if "mission" in self.loaded:
            self._set_goal(self.loaded.pop("mission"), now)
        if "rally" in self.loaded:
            self._set_refuges(self.loaded.pop("rally"), now)

    def _set_goal(self, items: list, now: float) -> None:
        override = self.config.daemon.goal
        waypoints = [self.from_item(i) for i in items if i.command in WAYPOINT_COMMANDS]
        goal = self.from_latlon(override) if override is not None else next(
            (w for w in reversed(waypoints) if w is not None), None)
        if goal is None:
            self._notice("no delivery goal: the mission has no waypoint", now, "warning")
            return
        self.core.handle(MissionGoal(self.decoder.autopilot_t or 0.0, goal), self.decoder.autopilot_t or 0.0)
        self.records.append({"kind": "mission", "link_t": now, "goal": list(goal)})

    def _set_refuges(self, items: list, now: float) -> None:
        override = self.config.daemon.refuges
        if override is not None:
            places = [self.from_latlon(p) for p in override]
        else:
            places = [self.from_item(i) for i in items if i.command in RALLY_COMMANDS]
        refuges = tuple(p for p in places if p is not None)
        self.core.handle(Refuges(self.decoder.autopilot_t or 0.0, refuges), self.decoder.autopilot_t or 0.0)
        self.records.append({"kind": "refuges", "link_t": now, "refuges": [list(r) for r in refuges]})

    def from_item(self, item) -> Vec2 | None:
        local = None if self.decoder.home is None else local_from_degE7(item.x, item.y, None, self.decoder.home)
        return None if local is None else local[:2]

    def from_latlon(self, place: LatLon) -> Vec2 | None:
        if self.decoder.home is None:
            return None
        north, east, _ = ned_from_geodetic(Geodetic(place.lat, place.lon, self.decoder.home.alt_m), self.decoder.home)
        return (north, east)

    def to_global(self, target: Vec2) -> Geodetic | None:
        if self.decoder.home is None:
            return None
        return geodetic_from_ned(target[0], target[1], 0.0, self.decoder.home)

    def collision_reports(self) -> list:
        """COLLISION (247) per threat in view: its level, and when and how close it will pass if nothing changes."""
        core = self.core
        own = core.own
        velocities = core.threats.velocities(core.decided_t)
        flee = self.config.trigger.thresholds.flee
        capture = self.config.risk.closing.capture_radius_m
        reports = []
        for threat_id, position in core.threat_positions.items():
            prediction = predict_encounter(own.position, own.velocity, position,
                                           velocities.get(threat_id, (0.0, 0.0, 0.0)), capture)
            factors = core.risk.threats.get(threat_id)
            risk = sum(factors.weighted().values()) if factors is not None else 0.0
            level = (mavlink.MAV_COLLISION_THREAT_LEVEL_HIGH if flee is not None and risk >= flee
                     else mavlink.MAV_COLLISION_THREAT_LEVEL_LOW if risk > 0.0
                     else mavlink.MAV_COLLISION_THREAT_LEVEL_NONE)
            action = (mavlink.MAV_COLLISION_ACTION_MOVE_HORIZONTALLY if core.behaviour in MOVING_RESPONSES
                      else mavlink.MAV_COLLISION_ACTION_HOVER if core.behaviour == Behaviour.THANATOSIS
                      else mavlink.MAV_COLLISION_ACTION_REPORT)
            source, number = collision_source(threat_id)
            reports.append(mavlink.MAVLink_collision_message(
                source, number, action, level, min(prediction.time_to_cpa_s, MAX_REPORTED_S),
                abs(position[2] - own.position[2]), prediction.miss_distance_m))
        return reports

    # ------------------------------------------------------------ output

    def _notice(self, text: str, now: float, severity: str = "info") -> None:
        message = f"guardian: {text}"
        self.records.append({"kind": "status", "link_t": now, "t": self.decoder.autopilot_t, "text": message})
        self._send([mavlink.MAVLink_statustext_message(SEVERITY[severity], message[:STATUSTEXT_LEN].encode(), 0, 0)])

    def _flush_streams(self, now: float) -> None:
        for text in self.streams.take_notices():
            self._notice(text, now, "warning")
        for record in self.streams.take_records():
            self.records.append({**record, "link_t": now, "t": self.decoder.autopilot_t})

    def _flush_commander(self, now: float) -> None:
        commander = self.commander
        if not (commander.outgoing or commander.notices or commander.resolved
                or len(commander.records) != self._commands_logged):
            return  # the common case, once per message: nothing to do
        self._send(commander.take_outgoing())
        for text in self.commander.notices:
            self._notice(text, now, "warning")
        self.commander.notices.clear()
        for record in self.commander.records[self._commands_logged:]:
            self.records.append({"kind": "command", "link_t": record.sent_t, "t": record.core_t,
                                 "command": record.command})
        self._commands_logged = len(self.commander.records)
        for record in self.commander.take_resolved():
            self.records.append({"kind": "ack", "link_t": record.ack_t, "t": record.core_t,
                                 "command": record.command, "ack": record.ack, "attempts": record.attempts})

    def _send(self, messages: list) -> None:
        for message in messages:
            self.outgoing.append(bytes(message.pack(self.mav)))
            self.counters["sent"] += 1

    def take_outgoing(self) -> list[bytes]:
        out, self.outgoing = self.outgoing, []
        return out

    def take_records(self) -> list[dict]:
        out, self.records = self.records, []
        return out

    def command_summary(self) -> list[dict]:
        """Every command with its ACK, for the demo's summary and the end of the decision log."""
        return [{"command": r.command, "sent_s": r.core_t, "link_t": r.sent_t, "attempts": r.attempts, "ack": r.ack}
                for r in self.commander.records]

