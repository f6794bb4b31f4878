"""What guardian reads from each of its links, by the link's role (sans-I/O).

Each link has its own framer, so the bytes of one never break the packets
of another: threat datagrams landing in the middle of a serial read used to
destroy autopilot packets when one framer served both. The roles:

- ``autopilot``: the autopilot's port. Everything that frames and (when
  signing is on) verifies is read; the autopilot's own signed packets are held
  to one link id (guardian.mavlink.signing, ``pin_link_id``).
- ``threats``: a port for threat sources only (an ADS-B or Remote ID
  receiver, a radar, another vehicle's position). It never speaks for guardian's
  own vehicle: a packet from the vehicle's system id is refused, as is any
  message that is not a threat report, before its signature is even looked at.

All links share one :class:`~guardian.mavlink.signing.SigningState`, so a
signed packet replayed from one link onto another is a replay. Whether
unsigned packets are taken is each link's own policy
(``daemon.signing.link_policy``, else ``require_signed_telemetry``): a threat
receiver that cannot sign may feed the threats link while the autopilot's
link requires signing.

``LinkReader.read(data, now)`` returns ``(packet, message)`` for each packet
taken (message is None for a packet checked and logged but not worth
decoding); refusals are counted by cause in ``refused`` and reported through
a :class:`~guardian.mavlink.notices.NoticeLimiter`: one notice per cause per
interval, not one per packet.
"""

from __future__ import annotations

from collections import Counter
from enum import Enum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import DaemonConfig
from guardian.mavlink import signing as sig
from guardian.mavlink.codec import THREAT_SOURCES
from guardian.mavlink.framing import BAD_FRAME, UNKNOWN_MSG_ID, Framer, LinkError, decode, decoder
from guardian.mavlink.notices import NoticeLimiter

#: A packet on the threats link that claims the vehicle's own system id.
CLAIMS_OWN_SYSTEM = "claims_own_system"
#: A packet on the threats link that is not a threat report.
NOT_A_THREAT_SOURCE = "not_a_threat_source"
ROLE_REFUSALS = (CLAIMS_OWN_SYSTEM, NOT_A_THREAT_SOURCE)
#: Refusals said in notices; damage (garbage, bad frames, unknown ids) is only counted: a radio makes it.
#: A full stream table is said once, by the table itself.
NOTICED = (frozenset(sig.REFUSALS) - {sig.STREAM_TABLE_FULL}) | frozenset(ROLE_REFUSALS)
#: The service's counter each refusal adds to (guardian check and the stop record show them).
SERVICE_COUNTER = {BAD_FRAME: "bad_data", UNKNOWN_MSG_ID: "unknown_message_id",
                   **{cause: "unsigned_or_badly_signed" for cause in sig.REFUSALS},
                   **{cause: "refused_by_link_role" for cause in ROLE_REFUSALS}}
#: What a threat source sends: the reports, a drone's own position, and heartbeats (receivers send them).
THREAT_LINK_MESSAGE_IDS = frozenset(
    getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in THREAT_SOURCES | {"GLOBAL_POSITION_INT", "HEARTBEAT"})


_NOTHING: Counter[str] = Counter()


class LinkRole(str, Enum):
    AUTOPILOT = "autopilot"
    THREATS = "threats"


class LinkReader:
    """One link: its framer, its role's rules, the decoder, and what it refused.

    ``decode_ids``: the message ids worth decoding (None: all); the others are
    checked (CRC, signature, role) and handed back undecoded, for the log.
    """

    def __init__(self, name: str, role: LinkRole, own_system: int, signing: sig.SigningState | None = None,
                 decode_ids: frozenset[int] | None = None, notices: NoticeLimiter | None = None,
                 require_signed: bool | None = None):
        self.name = name
        self.role = LinkRole(role)
        self.own_system = own_system
        self.signing = signing
        self.decode_ids = decode_ids
        self.notices = notices if notices is not None else NoticeLimiter()
        screen = self._threat_link_screen if self.role is LinkRole.THREATS else None
        # This link's own policy for unsigned packets (daemon.signing.link_policy), or the signing state's.
        unsigned_allowed = sig.STATE_POLICY if require_signed is None else (frozenset() if require_signed else None)
        self.framer = Framer(signing, screen, unsigned_allowed)
        self.refused: Counter[str] = Counter()  # by cause, damage included
        self.received = 0
        self._parser = decoder()
        self._pending_notices: list[str] = []
        self._unreported: Counter[str] = Counter()  # for take_counts
        self._garbage_reported = 0

    def _threat_link_screen(self, msg_id: int, system: int, component: int) -> str | None:
        if system == self.own_system:
            return CLAIMS_OWN_SYSTEM
        if msg_id not in THREAT_LINK_MESSAGE_IDS:
            return NOT_A_THREAT_SOURCE
        return None

    def read(self, data: bytes, now: float, whole: bool = False) -> list[tuple[bytes, object | None]]:
        taken: list[tuple[bytes, object | None]] = []
        refusals: Counter[str] | None = None  # made only when something is refused: the common case is cheap
        decode_ids, parser = self.decode_ids, self._parser
        for item in self.framer.receive(data, whole):
            if type(item) is LinkError:
                refusals = refusals if refusals is not None else Counter()
                refusals[item.kind] += 1  # a garbage run once (its bytes are the framer's garbage_bytes)
                continue
            message = None
            if decode_ids is None or item.msg_id in decode_ids:
                message = decode(item, parser)
                if type(message) is LinkError:
                    refusals = refusals if refusals is not None else Counter()
                    refusals[message.kind] += 1
                    continue
            taken.append((item.packet, message))
        self.received += len(taken)
        if refusals:
            self._refused(refusals, now)
        self._pending_notices.extend(self.notices.due(now))
        return taken

    def _refused(self, refusals: Counter[str], now: float) -> None:
        for cause, n in refusals.items():
            self.refused[cause] += n
            if cause in SERVICE_COUNTER:
                self._unreported[SERVICE_COUNTER[cause]] += n
            if cause in NOTICED:
                notice = self.notices.count(f"{self.name} link refused {cause}", now, n)
                if notice is not None:
                    self._pending_notices.append(notice)
        table_full = self.signing.take_table_full_notice() if self.signing is not None else None
        if table_full is not None:
            self._pending_notices.append(table_full)

    def take_notices(self) -> list[str]:
        notices, self._pending_notices = self._pending_notices, []
        return notices

    def take_counts(self) -> Counter[str]:
        """What this link added to the service's refusal counters (bad_data, garbage_bytes...) since the last call.
        Packets taken are not in it: the caller counts what ``read`` returned."""
        garbage = self.framer.garbage_bytes
        if not self._unreported and garbage == self._garbage_reported:
            return _NOTHING  # the common case, once a packet: no Counter made
        counts, self._unreported = self._unreported, Counter()
        if garbage != self._garbage_reported:
            counts["garbage_bytes"] += garbage - self._garbage_reported
            self._garbage_reported = garbage
        return counts


def open_links(daemon: DaemonConfig, local_timestamp: int = 0,
               decode_ids: frozenset[int] | None = None) -> tuple[sig.SigningState | None, dict[str, LinkReader]]:
    """The signing state (None without a key) and a reader for each role, as the daemon configuration says."""
    link, signing = daemon.link, daemon.signing
    state = None
    if signing.key is not None:
        state = sig.SigningState(signing.key, local_timestamp, signing.max_streams,
                                 unsigned_allowed=frozenset() if signing.require_signed_telemetry else None)
        state.pin_link_id(link.system_id, link.autopilot_component, signing.autopilot_link_id)
    notices = NoticeLimiter(link.refusal_notice_period_s)
    readers = {role.value: LinkReader(role.value, role, link.system_id, state, decode_ids, notices,
                                      require_signed=signing.requires_signed(role.value))
               for role in LinkRole}
    return state, readers

