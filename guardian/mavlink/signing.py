"""MAVLink 2 message signing, checked by guardian itself: signature first, then the stream's timestamp.

Written to the specification, https://mavlink.io/en/guide/message_signing.html
(cited below by its section names), and not to pymavlink 2.4.50's
``MAVLink.check_signature``, which stores a stream's timestamp *before* it
compares the signature: there one badly signed packet claiming a stream with
timestamp 2**48 - 1, sent by anyone without the key, makes every later genuine
packet of that stream a replay (tests/test_signing.py shows both behaviours).
Here nothing a packet says is believed, nor stored, until its signature holds.

The stream table (one timestamp per ``(system, component, link id)``) is
capped, as the C library caps it with ``MAVLINK_MAX_SIGNING_STREAMS``: a key
holder opening streams without end is refused new ones beyond the cap, and
told so once (``table_full_said``). Entries are never dropped, since dropping
one would let that stream's old packets be replayed.

Sans-I/O: no clock is read. The local timestamp starts where the caller says
(the shell's wall clock, or a stored value) and then follows the signed
packets accepted, as the specification's "Timestamp Handling" asks.
"""

from __future__ import annotations

import hashlib
import hmac
from collections import Counter
from collections.abc import Collection

#: "Timestamp Handling": 10 us units since 2015-01-01T00:00:00Z; from Unix time, an offset of 1420070400 s.
SIGNING_EPOCH_S = 1420070400
TIMESTAMP_UNITS_PER_S = 100_000
#: "Timestamp Handling", last rule: a new stream "not more than 6 million (one minute) behind" is accepted.
NEW_STREAM_WINDOW = 6_000_000
MAX_TIMESTAMP = (1 << 48) - 1
SIGNATURE_BLOCK_LEN = 13  # "Frame Format": link id (1), timestamp (6), signature (6)
SIGNATURE_LEN = 6
#: Streams kept before new ones are refused. The C library's default is 16; a companion computer behind a
#: router may hear the autopilot's components, a ground station or two and several signed threat sources.
DEFAULT_MAX_STREAMS = 64

#: Why a packet was refused, as counted and reported (LinkError.kind in guardian.mavlink.framing).
UNSIGNED = "unsigned"
BAD_SIGNATURE = "bad_signature"
REPLAY = "replay"
STALE_NEW_STREAM = "stale_new_stream"
STREAM_TABLE_FULL = "stream_table_full"
WRONG_LINK_ID = "wrong_link_id"
REFUSALS = (UNSIGNED, BAD_SIGNATURE, REPLAY, STALE_NEW_STREAM, STREAM_TABLE_FULL, WRONG_LINK_ID)

Stream = tuple[int, int, int]  # (system id, component id, link id)


def signing_key(text: str) -> bytes:
    """The 32-byte key for ``text``: 64 hex digits are the key itself, anything else a passphrase
    hashed with SHA-256 ("Secret Key Management", as MAVProxy's ``signing setup`` does)."""
    text = text.strip()
    if not text:
        raise ValueError("empty signing key: give 64 hex digits or a passphrase")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


def signing_timestamp(unix_s: float) -> int:
    """The signing timestamp for a Unix time in seconds (10 us units since 2015-01-01), never negative."""
    return min(MAX_TIMESTAMP, max(0, int((unix_s - SIGNING_EPOCH_S) * TIMESTAMP_UNITS_PER_S)))


def signature_fields(packet: bytes) -> tuple[int, int]:
    """(link id, timestamp) from a signed packet's signature block."""
    block = packet[-SIGNATURE_BLOCK_LEN:]
    return block[0], int.from_bytes(block[1:7], "little")


def signature(key: bytes, packet: bytes) -> bytes:
    """"Signature": sha256_48(secret_key + header + payload + CRC + link-ID + timestamp)."""
    return hashlib.sha256(key + packet[:-SIGNATURE_LEN]).digest()[:SIGNATURE_LEN]


class StatePolicy:
    """The type of STATE_POLICY: a link without a policy of its own follows the signing state's."""


STATE_POLICY = StatePolicy()


class SigningState:
    """Checks signed packets for guardian, on all its links: the key, the local timestamp, the stream table.

    One table for every link, as the C library asks of ``signing_streams``
    ("must point to a structure shared by all channels, to prevent
    cross-channel replay attacks"): a packet heard on one link and replayed on
    another is the same stream, so a replay.

    ``check(packet, msg_id, system, component, signed)`` returns None for a
    packet to accept and otherwise why it is refused (one of REFUSALS).
    Unsigned packets are accepted when ``unsigned_allowed`` is None (signing
    optional) or holds their message id (RADIO_STATUS, which radios inject
    unsigned: "Accepting Unsigned Packets"). A badly signed packet is never
    accepted: the specification allows that only with a UI that says the link
    is insecure ("Accepting Incorrectly Signed Packets"), and guardian has none.

    ``pin_link_id(system, component)`` makes a sender speak on one link id at a
    time. The specification lets a stream never seen before in if it is less
    than a minute old, so a packet of the autopilot's captured on another of
    its ports (a telemetry radio, another link id) could be replayed here
    within that minute. Pinned, a sender's packets on another link id are
    refused unless correctly signed and newer than everything accepted from
    that sender: a replay, older by nature, never is, while a sender that
    really moved (another port after a reboot) is followed. ``link_id`` fixes
    the pin for good.
    """

    def __init__(self, key: bytes, local_timestamp: int = 0, max_streams: int = DEFAULT_MAX_STREAMS,
                 unsigned_allowed: Collection[int] | None = frozenset()):
        if len(key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, not {len(key)}")
        if max_streams < 1:
            raise ValueError(f"max_streams must be at least 1, not {max_streams}")
        self.key = key
        self.local_timestamp = min(MAX_TIMESTAMP, max(0, local_timestamp))
        self.max_streams = max_streams
        self.unsigned_allowed = None if unsigned_allowed is None else frozenset(unsigned_allowed)
        self.streams: dict[Stream, int] = {}
        self.refused: Counter[str] = Counter()
        self.accepted_signed = 0
        self.table_full_said = False  # True once the first stream beyond the cap was refused and said so
        self._pins: dict[tuple[int, int], _Pin] = {}

    def pin_link_id(self, system: int, component: int, link_id: int | None = None) -> None:
        self._pins[(system, component)] = _Pin(link_id, fixed=link_id is not None)

    def pinned_link_id(self, system: int, component: int) -> int | None:
        pin = self._pins.get((system, component))
        return None if pin is None else pin.link_id

    def check(self, packet: bytes, msg_id: int, system: int, component: int, signed: bool,
              unsigned_allowed: Collection[int] | None | StatePolicy = STATE_POLICY) -> str | None:
        """``unsigned_allowed``: one link's policy for unsigned packets, as the constructor's (the state's own
        if not given); signed packets meet the same checks and the same stream table on every link."""
        if not signed:
            allowed = self.unsigned_allowed if unsigned_allowed is STATE_POLICY else unsigned_allowed
            if allowed is None or msg_id in allowed:
                return None
            return self._refuse(UNSIGNED)
        link_id, timestamp = signature_fields(packet)
        pin = self._pins.get((system, component))
        if pin is not None and pin.fixed and link_id != pin.link_id:
            return self._refuse(WRONG_LINK_ID)  # decided on fields in the clear: nothing is stored
        # The signature is compared before anything the packet says is believed or kept: of the checks
        # "Accepting Signed Packets" lists, it is the one a packet without the key cannot pass.
        if not hmac.compare_digest(signature(self.key, packet), packet[-SIGNATURE_LEN:]):
            return self._refuse(BAD_SIGNATURE)
        if pin is not None and pin.link_id is not None and link_id != pin.link_id and timestamp <= pin.newest:
            return self._refuse(WRONG_LINK_ID)
        stream = (system, component, link_id)
        last = self.streams.get(stream)
        if last is not None:
            # "Timestamp Handling": every timestamp sent is at least 1 more than the previous one on the
            # stream, so one not greater than the last accepted is a replay (the C library refuses <= too).
            if timestamp <= last:
                return self._refuse(REPLAY)
        else:
            # "Timestamp Handling", last rule: a stream never seen is accepted if not more than one minute
            # behind the local timestamp. "Accepting Signed Packets" lists that minute among the reasons to
            # discard any packet; it is applied to new streams only, as the C library and pymavlink do:
            # applied to every packet, one key holder whose clock runs ahead would shut out all the others.
            if timestamp + NEW_STREAM_WINDOW < self.local_timestamp:
                return self._refuse(STALE_NEW_STREAM)
            if len(self.streams) >= self.max_streams:
                return self._refuse(STREAM_TABLE_FULL)
        self.streams[stream] = timestamp
        if pin is not None:
            pin.link_id, pin.newest = link_id, max(pin.newest, timestamp)
        # "Timestamp Handling": the local timestamp takes a correctly signed packet's if that one is greater.
        if timestamp > self.local_timestamp:
            self.local_timestamp = timestamp
        self.accepted_signed += 1
        return None

    def _refuse(self, reason: str) -> str:
        self.refused[reason] += 1
        return reason

    def take_table_full_notice(self) -> str | None:
        """Once in the table's life: that new streams are now refused."""
        if self.table_full_said or not self.refused[STREAM_TABLE_FULL]:
            return None
        self.table_full_said = True
        return f"signing stream table full ({self.max_streams} streams): refusing new ones"


class _Pin:
    """The link id a sender is held to, and the newest timestamp accepted from it on any."""

    __slots__ = ("link_id", "fixed", "newest")

    def __init__(self, link_id: int | None, fixed: bool):
        self.link_id, self.fixed, self.newest = link_id, fixed, -1
