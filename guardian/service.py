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

from collections import Counter

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.autopilot_beliefs import AutopilotBeliefWiring
from guardian.beliefs.mode import ModeBelief
from guardian.beliefs.own_position import OwnPositionBelief
from guardian.beliefs.places import Places
from guardian.config import GuardianConfig
from guardian.core import GuardianCore
from guardian.events import Behaviour, GoTo, Hold, OwnState, ThreatDetection, ThreatPosition, Tick, Vec2
from guardian.mavlink.codec import WANTED_MESSAGE_IDS, AutopilotStatus, MissionState, TelemetryDecoder
from guardian.mavlink.collision import collision_reports
from guardian.mavlink.commander import Commander, CommandingConfig, ack_addressed_to
from guardian.mavlink.links import open_links
from guardian.mavlink.notices import NoticeBudget, TokenBucket
from guardian.mavlink.parameters import ParameterCheck
from guardian.mavlink.profiles import CommandProfile
from guardian.mavlink.streams import StreamRequester
from guardian.mavlink.units import Geodetic
from guardian.polling import POLL_PERIOD_US

SEVERITY = {"critical": mavlink.MAV_SEVERITY_CRITICAL, "warning": mavlink.MAV_SEVERITY_WARNING,
            "notice": mavlink.MAV_SEVERITY_NOTICE, "info": mavlink.MAV_SEVERITY_INFO}
STATUSTEXT_LEN = 50
HOME_REQUEST_PERIOD_S = 1.0
#: How often the shell lets time pass (poll); replay steps the log's clock by the same period.
POLL_PERIOD_S = POLL_PERIOD_US / 1e6
MAX_EXTRAPOLATION_S = 0.5


class GuardianService(AutopilotBeliefWiring):
    """See the module's docstring; acting on the beliefs' conclusions is AutopilotBeliefWiring's job
    (guardian/autopilot_beliefs.py)."""

    def __init__(self, config: GuardianConfig, rng: np.random.Generator, signing_timestamp: int = 0):
        daemon = config.daemon
        self.config = config
        link = daemon.link
        self.mav = mavlink.MAVLink(None, srcSystem=link.system_id, srcComponent=link.component_id)
        # One framer per link, signatures checked by guardian itself (guardian/mavlink/links.py, signing.py).
        self.signing, self.links = open_links(daemon, signing_timestamp, WANTED_MESSAGE_IDS)
        if daemon.signing.key is not None:
            self._setup_signing(signing_timestamp)
        # Every refusal, by reason, from the decoder and its beliefs, the commander and the downloads.
        self.rejected: Counter[str] = Counter()
        beliefs = daemon.beliefs
        self.decoder = TelemetryDecoder(
            own_system=link.system_id,
            own_component=link.autopilot_component,
            threat_systems=frozenset(link.threat_systems) if link.threat_systems is not None else None,
            friendly_systems=frozenset(link.friendly_systems),
            beliefs=beliefs,
            rejected=self.rejected,
            threat_icao_addresses=None if link.threat_icao_addresses is None else frozenset(link.threat_icao_addresses),
            threat_remote_ids=None if link.threat_remote_ids is None else frozenset(link.threat_remote_ids),
        )
        self.mode = ModeBelief(beliefs.mode_confirm_s, self.rejected)
        self.own = OwnPositionBelief(daemon.safety.stale_telemetry_s, self.rejected)
        self.core = GuardianCore(config, rng)
        commands = daemon.commands
        self.commanding_config = CommandingConfig(
            link.system_id, link.autopilot_component, commands.ack_timeout_s, commands.ack_attempts,
            commands.on_failure, commands.target_confirm_s, commands.mode_evidence_s, beliefs.mode_confirm_s + 1.0,
            offboard=commands.px4.offboard, setpoint_period_s=1.0 / commands.px4.setpoint_hz,
            ack_timeout_min_s=commands.ack_timeout_min_s)
        # The command profile fits the autopilot's first HEARTBEAT (guardian/mavlink/profiles/); until then
        # (and for an autopilot none fits) the firmware-neutral commander, which is never handed an intent.
        self.profile: CommandProfile | None = None
        self.commander = Commander(self.commanding_config, to_global=self.to_global, rejected=self.rejected)
        self.parameters: ParameterCheck | None = None  # the settings the profile says could stop the rover
        self.places = Places(daemon, self.decoder.places, lambda: self.decoder.autopilot_t,
                             lambda event: self.core.handle(event, event.t), lambda: (self.core.goal, self.core.refuges),
                             self._restore_place, self.rejected)
        self.downloads = self.places.downloads
        streams = daemon.streams
        self.streams = StreamRequester(
            {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: streams.position_hz,
             mavlink.MAVLINK_MSG_ID_SYS_STATUS: streams.status_hz,
             mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: streams.status_hz},
            link.system_id, link.autopilot_component, ack_timeout_s=daemon.commands.ack_timeout_s,
        ) if streams.request else None
        self.mission_total: int | None = None
        self.outgoing: list[bytes] = []
        self.records: list[dict] = []
        self.counters: Counter[str] = Counter()
        self.started_at: float | None = None  # link time of the autopilot's first heartbeat
        self.polled_at: float | None = None  # link time of the last poll: the service's present
        self.last_heartbeat_at: float | None = None
        self.last_autopilot_at: float | None = None  # link time of the autopilot's last message of any kind
        self.degraded: str | None = None
        # What it is, and its mode and arming as believed (guardian/beliefs/mode.py), not one HEARTBEAT's.
        self.autopilot_status: AutopilotStatus | None = None
        self._disarmed_said = False
        # Why guardian only advises (decides, logs, reports, never commands), or None while it commands.
        self.advisory: str | None = "set in the configuration" if daemon.commands.advisory else None
        self.next_heartbeat_at = 0.0
        self.next_collision_at = 0.0
        self.next_home_request_at = 0.0
        # The first HOME_POSITION request's send, until its ACK: the link's first round trip for the commander's
        # retransmission timer, before any threat. Only the first (Karn's algorithm, RFC 6298 section 3: the
        # ACK of a request sent again may be the earlier one's).
        self.home_asked_at: float | None = None
        self._home_asked = False
        self.behaviour = self.core.behaviour
        self.last_decision_t = 0.0
        self.last_record_t = float("-inf")
        self._commands_logged = 0
        # Floods: STATUSTEXT and decision records are budgeted (guardian/mavlink/notices.py); what is held
        # back is counted and said as one summary, or folded into the next decision record.
        self.notice_budget = NoticeBudget(link.refusal_notice_period_s)
        self.record_budget = TokenBucket(daemon.decision_log_max_per_s, 1.0 / daemon.decision_log_max_per_s)
        self._unrecorded = 0  # decisions that changed something but found the record budget spent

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
        link = self.config.daemon.link
        if message.get_srcSystem() == link.system_id and message.get_srcComponent() == link.autopilot_component:
            self.last_autopilot_at = now  # any of its messages says the autopilot and the link are there
        had_home = self.decoder.home is not None
        items = self.decoder.decode(message, now)
        self._belief_reports(self.decoder.take_reports(), now)
        if not had_home and self.decoder.home is not None:
            self.places.apply(now)
            self._flush_places(now)
        for item in items:
            if isinstance(item, OwnState):
                self._own_state(item, now)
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

    def _advise(self, reason: str, now: float, severity: str) -> None:
        self.records.append({"kind": "advisory", "link_t": now, "t": self.decoder.autopilot_t, "reason": reason})
        self._notice(f"advisory only: {reason}", now, severity)

    @property
    def commanding(self) -> bool:
        """Whether guardian may command the autopilot now: not advisory, not degraded."""
        return self.advisory is None and self.degraded is None and self.profile is not None

    def _link_message(self, message, now: float) -> None:
        kind = message.get_type()
        if kind == "COMMAND_ACK":
            link = self.config.daemon.link
            if not ack_addressed_to(message, link.system_id, link.component_id):
                # Cross-talk (the autopilot answering a ground station) or a forgery: not guardian's answer.
                self.rejected["command_ack_for_another_system"] += 1
                return
            if message.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
                # The service's own HOME_POSITION request: the message itself is the answer, the ACK a round trip.
                if self.home_asked_at is not None:
                    self.commander.measured_round_trip(now - self.home_asked_at)
                    self.home_asked_at = None
                return
            if self.streams is not None and message.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                self._send(self.streams.on_ack(message))
                self._flush_streams(now)
                return
            self.commander.on_ack(message, now)
            return
        if kind == "POSITION_TARGET_GLOBAL_INT":
            self.commander.on_position_target(message, now)
            return
        if kind == "STATUSTEXT":
            self._autopilot_text(message, now)
            return
        if kind == "PARAM_VALUE":
            problem = self.parameters.on_value(message) if self.parameters is not None else None
            if problem is not None:
                self.records.append({"kind": "setting", "link_t": now, "t": self.decoder.autopilot_t,
                                     "problem": problem})
                self._notice(problem, now, "critical")
            return
        self._send(self.places.on_message(message, now))
        self._flush_places(now)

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
            # A record whenever anything changed, and otherwise at the log period (paths for the plots),
            # within daemon.decision_log_max_per_s: a flood of threats must not make the log a flood.
            if self.record_budget.take(event.t):
                record = self.core.record(event.t, intents)
                record["link_t"] = now
                if self._unrecorded:
                    record["unrecorded"] = self._unrecorded  # changes since the last record, not written
                    self._unrecorded = 0
                self.records.append(record)
                self.last_record_t = event.t
            else:
                self._unrecorded += 1
                self.counters["decision_records_held_back"] += 1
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
            self.home_asked_at = None if self._home_asked else now
            self._home_asked = True
            self.next_home_request_at = now + HOME_REQUEST_PERIOD_S
        self._send(self.places.poll(now))
        self._flush_places(now)
        if self.parameters is not None:
            self._send(self.parameters.poll(now))
        self.mode.tick(self.decoder.clock.extrapolate(now))
        self._mode_settled(None, now)
        self.own.fire("tick", now)
        self._check_health(now)
        if self.streams is not None and self.autopilot_there(now):
            # Only while the autopilot is there to answer: a lost link is not a slow stream.
            self._send(self.streams.poll(now, self.decoder.autopilot_messages))
            self._flush_streams(now)
        if now >= self.next_collision_at and self.core.threat_positions and self.core.own is not None:
            self._send(self.collision_reports())
            self.next_collision_at = now + self.config.daemon.link.collision_period_s
        self.commander.poll(now)
        self._flush_commander(now)
        held_back = self.notice_budget.summary(now)
        if held_back is not None:
            self._say(held_back, now, "warning")

    # ------------------------------------------------------------ mission

    def _start_downloads(self, now: float) -> None:
        self._send(self.places.start(now))

    def to_global(self, target: Vec2) -> Geodetic | None:
        return self.places.to_global(target)

    def _restore_place(self, name: str, value) -> None:
        # The core takes places as events and has no "unknown" event: a goal taken back to none is set directly.
        if name == "mission":
            self.core.goal = value
        else:
            self.core.refuges = value if value is not None else ()

    def collision_reports(self) -> list:
        """COLLISION (247) per threat in view (guardian/mavlink/collision.py)."""
        return collision_reports(self.core, self.config)

    # ------------------------------------------------------------ output

    def _notice(self, text: str, now: float, severity: str = "info") -> None:
        if not self.notice_budget.allow(text, severity, now):
            self.counters["notices_held_back"] += 1
            return
        self._say(text, now, severity)

    def _say(self, text: str, now: float, severity: str) -> None:
        message = f"guardian: {text}"
        self.records.append({"kind": "status", "link_t": now, "t": self.decoder.autopilot_t, "text": message})
        self._send([mavlink.MAVLink_statustext_message(SEVERITY[severity], message[:STATUSTEXT_LEN].encode(), 0, 0)])

    def _flush_places(self, now: float) -> None:
        for text, severity in self.places.take_notices():
            self._notice(text, now, severity)
        self.records.extend(self.places.take_records())

    def _flush_streams(self, now: float) -> None:
        for text in self.streams.take_notices():
            self._notice(text, now, "warning")
        for record in self.streams.take_records():
            self.records.append({**record, "link_t": now, "t": self.decoder.autopilot_t})

    def _flush_commander(self, now: float) -> None:
        commander = self.commander
        if not (commander.outgoing or commander.notices or commander.resolved or commander.retry
                or len(commander.records) != self._commands_logged):
            return  # the common case, once per message: nothing to do
        self._send(commander.take_outgoing())
        if commander.retry is not None:
            # Its commands were not confirmed: the behaviour in force goes out again at the next decision.
            self.records.append({"kind": "retry", "link_t": now, "t": self.decoder.autopilot_t,
                                 "reason": commander.retry, "behaviour": str(self.core.behaviour)})
            commander.retry = None
            self.core.navigation = None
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

