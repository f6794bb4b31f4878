"""The daemon's half of the configuration: the MAVLink link, commands, streams, safety, signing and
beliefs (``[daemon]`` in a preset). The decision core never reads it; ``guardian/config.py`` joins it
with the core's sections into :class:`guardian.config.GuardianConfig`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from guardian.config_files import Frozen


class LatLon(Frozen):
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)


class LinkConfig(Frozen):
    """Who is who on the MAVLink network (docs/design.md, "MAVLink profile")."""

    system_id: int = Field(1, ge=1, le=255)  # the vehicle's system id; guardian is one of its components
    component_id: int = Field(191, ge=1, le=255)  # MAV_COMP_ID_ONBOARD_COMPUTER
    autopilot_component: int = Field(1, ge=1, le=255)
    # The systems whose reports count: their own positions (GLOBAL_POSITION_INT) and the ADS-B, Remote ID and
    # obstacle reports they forward; the vehicle's own system (its autopilot's receivers and sensors) may always
    # forward reports. None: any other system.
    threat_systems: tuple[int, ...] | None = None
    # ADS-B reports count only for these ICAO addresses (TOML takes 0xABCDEF), Remote ID ones only for these
    # UAS ids (a MAC address as 12 hex digits); None: any. Refusals are counted by reason (guardian check).
    threat_icao_addresses: tuple[int, ...] | None = Field(None, max_length=10_000)
    threat_remote_ids: tuple[str, ...] | None = Field(None, max_length=10_000)
    friendly_systems: tuple[int, ...] = (255,)  # ground stations are not threats
    heartbeat_period_s: float = Field(1.0, gt=0)
    collision_period_s: float = Field(1.0, gt=0)  # COLLISION per tracked threat
    collision_max_threats: int = Field(8, ge=1, le=255)  # ... for at most this many, the riskiest (nearest) first
    refusal_notice_period_s: float = Field(5.0, gt=0)  # refused packets: one STATUSTEXT per cause per period


class Px4CommandConfig(Frozen):
    """How guardian drives a PX4 rover's GoTo behaviours (docs/px4.md)."""

    # Off: Hold + DO_REPOSITION (the rover drives in Hold and stops there by itself). On: Offboard, with a
    # SET_POSITION_TARGET_GLOBAL_INT stream for as long as guardian owns the mode. If that stream stops for
    # COM_OF_LOSS_T (1 s by default) PX4 leaves Offboard and takes COM_OBL_RC_ACT, so off is the default.
    offboard: bool = False
    # PX4 needs the stream at > 2 Hz; guardian's service polls at 10 Hz (guardian/polling.py), the fastest it can go.
    setpoint_hz: float = Field(5.0, gt=2.0, le=10.0)


class CommandConfig(Frozen):
    # An unacknowledged command is resent after RFC 6298's retransmission timeout, measured on the link's
    # round trips (guardian/mavlink/commands.py, RetransmitTimer): ack_timeout_s (MAVSDK's 0.5 s) before any
    # is measured and at most, never under ack_timeout_min_s; after ack_attempts sends, TIMEOUT.
    ack_timeout_s: float = Field(0.5, gt=0)
    ack_attempts: int = Field(4, ge=1, le=20)
    # The floor: two of the service's 0.1 s polls (a resend goes out only on a poll, so a shorter RTO is
    # late by up to a poll anyway), above an autopilot's answer through a telemetry radio (ArduPilot answers
    # in its next 50 Hz loop; a SiK radio's round trip is tens of ms), so a resend seldom races an ACK on
    # its way; a resend that does costs a few bytes, as the commands guardian sends are idempotent.
    # ack_timeout_min_s = ack_timeout_s: the fixed wait of before.
    ack_timeout_min_s: float = Field(0.2, gt=0)
    on_failure: Literal["hold", "report"] = "hold"  # a refused or unanswered mode change
    # Decide, log and report (STATUSTEXT, COLLISION) but never command the autopilot: a first run beside a rover.
    advisory: bool = False
    # A GUIDED target not echoed in the autopilot's POSITION_TARGET_GLOBAL_INT this long is sent again
    # (ArduPilot streams it in SRn_EXT_STAT while a mode has a destination); after ack_attempts sends
    # the behaviour is reported and sent afresh.
    target_confirm_s: float = Field(1.0, gt=0)
    # A mode change the autopilot acknowledged (or refused) is checked against its HEARTBEATs for this
    # long: acknowledged but never shown is retried, refused but shown is taken as done.
    mode_evidence_s: float = Field(2.5, gt=0)
    px4: Px4CommandConfig = Px4CommandConfig()

    @model_validator(mode="after")
    def _timeout_bounds(self) -> CommandConfig:
        for bound in ("ack_timeout_s", "target_confirm_s"):
            if self.ack_timeout_min_s > getattr(self, bound):
                raise ValueError(f"ack_timeout_min_s ({self.ack_timeout_min_s}) must not exceed {bound} "
                                 f"({getattr(self, bound)}): it is the least a resend waits, {bound} the most")
        return self


class StreamsConfig(Frozen):
    """Telemetry guardian asks the autopilot for when it arrives at under half these rates (guardian/mavlink/streams.py)."""

    request: bool = True  # false: take what the port's SRn_* rates give
    position_hz: float = Field(10.0, gt=0, le=50)  # GLOBAL_POSITION_INT: own state
    status_hz: float = Field(1.0, gt=0, le=50)  # SYS_STATUS (battery) and MISSION_CURRENT (mission changes)


class SafetyConfig(Frozen):
    """When guardian stops trusting its picture of the autopilot (degraded), and what it does then.

    A link is judged lost by time without messages, not by a count of missed heartbeats: MAVLink
    leaves the count to the channel ("four or five" missed 1 Hz heartbeats on RF links, mavlink.io's
    heartbeat protocol), ArduPilot's FS_GCS_TIMEOUT defaults to 5 s and PX4's COM_DL_LOSS_T to 10 s.
    Three lost 1 Hz heartbeats in a row happen every few minutes at 30 % loss, five now and then at
    20 % (bench/link.py, 150 sets: 2 degraded HOLDs); 3 s without any of the autopilot's messages
    (10 Hz positions among them) does not happen while the link works, so link_timeout_s catches a
    lost link as fast as the old 3 s heartbeat rule did, and the heartbeat's own timeout can be PX4's 10 s.
    """

    stale_telemetry_s: float = Field(3.0, gt=0)  # own state older than this: degraded
    # No message of any kind from the autopilot for this long: it, or the link, is gone.
    link_timeout_s: float = Field(3.0, gt=0)
    # No HEARTBEAT for this long (its mode and arming unconfirmed), even with other messages coming.
    heartbeat_timeout_s: float = Field(10.0, gt=0)
    degraded_action: Literal["hold", "stop"] = "hold"  # HOLD the rover, or stop commanding


class SigningConfig(Frozen):
    key_hex: str | None = Field(None, pattern=r"^[0-9a-fA-F]{64}$")  # the 32-byte MAVLink 2 secret key
    link_id: int = Field(0, ge=0, le=255)
    require_signed_telemetry: bool = False  # ignore unsigned messages when a key is set (every link, unless ...)
    # ... a link's own policy says otherwise: "require_signed" or "accept_unsigned", by link role. A receiver
    # of ADS-B or Remote ID that cannot sign can feed the threats link while the autopilot's must sign; the
    # threats link takes only threat reports from other systems whatever its policy (guardian/mavlink/links.py).
    link_policy: dict[Literal["autopilot", "threats"], Literal["require_signed", "accept_unsigned"]] = {}
    max_streams: int = Field(64, ge=1, le=65536)  # signing streams (system, component, link id) kept; no new ones beyond
    # The link id the autopilot signs guardian's port with; None: the one it first signs with, following it
    # only to newer timestamps (guardian/mavlink/signing.py, SigningState.pin_link_id).
    autopilot_link_id: int | None = Field(None, ge=0, le=255)

    @property
    def key(self) -> bytes | None:
        return bytes.fromhex(self.key_hex) if self.key_hex else None

    @model_validator(mode="after")
    def _policy_needs_a_key(self):
        if self.key_hex is None and "require_signed" in self.link_policy.values():
            raise ValueError("link_policy requires signed packets on a link, but no key_hex is set to check them")
        return self

    def requires_signed(self, link: str) -> bool:
        """Whether unsigned packets are refused on this link (only when a key is set: without one nothing is)."""
        if self.key_hex is None:
            return False
        policy = self.link_policy.get(link)
        return self.require_signed_telemetry if policy is None else policy == "require_signed"


class BeliefsConfig(Frozen):
    """How much evidence changes what guardian believes about its autopilot (guardian/beliefs/).

    No single frame changes a belief: each change needs the evidence below, and every refusal is
    counted by reason (``guardian check`` lists them).
    """

    # Home must lie this close to the rover's own position to be believed; the delivery goal and
    # the refuges this close to home (a forged mission item 5 km away is refused).
    max_from_home_m: float = Field(1000.0, gt=0)
    # A mode or arming state guardian did not ask for: believed once every HEARTBEAT this long shows it.
    mode_confirm_s: float = Field(1.5, gt=0)
    # Another autopilot type on the autopilot's ids: believed after this long with the first one silent.
    identity_change_s: float = Field(10.0, gt=0)
    # A reboot (the autopilot's clock starting again) or a re-anchored clock: this many consistent
    # own-position stamps over clock_confirm_s, none on the old clock between.
    reboot_messages: int = Field(5, ge=2, le=100)
    clock_confirm_s: float = Field(1.0, gt=0)
    # A battery level further from the last than it could drain: believed after this long.
    battery_confirm_s: float = Field(5.0, gt=0)


class DaemonConfig(Frozen):
    link: LinkConfig = LinkConfig()
    beliefs: BeliefsConfig = BeliefsConfig()
    commands: CommandConfig = CommandConfig()
    streams: StreamsConfig = StreamsConfig()
    safety: SafetyConfig = SafetyConfig()
    signing: SigningConfig = SigningConfig()
    # Decision records: every change (a factor's value, behaviour, intents), else one per this period.
    decision_log_period_s: float = Field(0.2, ge=0)
    # ... at most this many a second (on the autopilot's clock), so a flood of threats or changes cannot
    # flood the log; a record after some were held back says how many in "unrecorded".
    decision_log_max_per_s: float = Field(50.0, gt=0)
    goal: LatLon | None = None  # overrides the mission's last waypoint
    refuges: tuple[LatLon, ...] | None = None  # override the rally points
