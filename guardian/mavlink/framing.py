"""Cutting link bytes into MAVLink packets, checked and signature-verified, sans-I/O.

The one framer of the project: the daemon (guardian.mavlink.links), the
simulator (sim.link) and the .tlog reader all cut packets here.

``Framer.receive(data, whole)`` takes the bytes a link delivered and returns,
in order, a :class:`Frame` for every packet whose length, message id, CRC
and (with a :class:`~guardian.mavlink.signing.SigningState`) signature hold,
and a :class:`LinkError` for everything else. It never raises on input and
reads no clock. ``whole=True`` says the bytes end on a packet boundary (a UDP
datagram): a packet they cut short is then not completed by the next ones.

Cost is bounded per byte, whatever the input. Candidate packet starts are
found by one compiled pattern scanned in C (a v1 magic, or a v2 magic whose
incompatibility flags this library understands: "MAVLink 2 > Incompatibility
Flags", a packet with others must be dropped); each candidate costs at most
one header check and one CRC over at most MAX_PACKET_LEN bytes, and a failed
candidate advances the scan by one byte, so that a real packet it overlapped
is found again. Nothing is re-scanned from the start.
"""

from __future__ import annotations

import binascii
import re
from collections.abc import Callable, Collection
from typing import NamedTuple

from pymavlink.dialects.v10 import ardupilotmega as mavlink_v1
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.signing import SIGNATURE_BLOCK_LEN, STATE_POLICY, SigningState, StatePolicy, signature_fields

_REVERSED_BITS = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def _reflect16(value: int) -> int:
    return int(f"{value:016b}"[::-1], 2)


def mcrf4xx_stdlib(data, crc: int = 0xFFFF) -> int:
    """CRC-16/MCRF4XX from the standard library, in C: the reflected form of binascii's CRC-CCITT
    (reflect the bytes going in and the register both ways)."""
    return _reflect16(binascii.crc_hqx(bytes(data).translate(_REVERSED_BITS), _reflect16(crc)))


try:  # pymavlink's own fast CRC (Rust), when installed; otherwise the standard library's, as fast
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - depends on what is installed
    _mcrf4xx = mcrf4xx_stdlib

V1_MAGIC, V2_MAGIC = 0xFE, 0xFD
MAGICS = bytes((V1_MAGIC, V2_MAGIC))
V1_HEADER_LEN, V2_HEADER_LEN = 6, 10
V1_OVERHEAD = V1_HEADER_LEN + 2  # header, then CRC
V2_OVERHEAD = V2_HEADER_LEN + 2
SIGNED_FLAG = 0x01
MAX_PACKET_LEN = V2_OVERHEAD + 255 + SIGNATURE_BLOCK_LEN
#: Largest payload of each message id (MAVLink 2 may send fewer bytes: trailing zeros are cut).
MAX_PAYLOAD = {msg_id: cls.unpacker.size for msg_id, cls in mavlink.mavlink_map.items()}
CRC_EXTRA = {msg_id: cls.crc_extra for msg_id, cls in mavlink.mavlink_map.items()}
_EXTRA_BYTES = {msg_id: bytes((extra,)) for msg_id, extra in CRC_EXTRA.items()}


def _v1_lengths() -> dict[int, set[int]]:
    """Payload lengths a MAVLink 1 packet of each id has: without its extension fields (the C library's), or
    with them (pymavlink sends a v2 dialect's whole payload as v1)."""
    lengths: dict[int, set[int]] = {}
    for msg_id, cls in mavlink.mavlink_map.items():
        if msg_id < 256:
            base = mavlink_v1.mavlink_map.get(msg_id)
            lengths[msg_id] = {cls.unpacker.size} | ({base.unpacker.size} if base is not None else set())
    return lengths


V1_LENGTHS = _v1_lengths()


def _byte_class(values) -> bytes:
    return b"[" + b"".join(re.escape(bytes((v,))) for v in sorted(values)) + b"]"


def _v1_starts() -> bytes:
    ids_by_length: dict[int, set[int]] = {}
    for msg_id, lengths in V1_LENGTHS.items():
        for length in lengths:
            ids_by_length.setdefault(length, set()).add(msg_id)
    return b"|".join(re.escape(bytes((length,))) + b"...." + _byte_class(ids)
                     for length, ids in sorted(ids_by_length.items()))


#: Where a packet may start, found in C: a v2 magic whose incompatibility flags are none or "signed" only, or a
#: v1 magic whose length byte and message id agree (v1 has no truncation). So a run of 0xFD or 0xFE bytes, or
#: random bytes, costs no Python-level work a byte (the reason the old framer paid 90 times more for 0xFD).
_CANDIDATE = re.compile(rb"\xfd.[\x00\x01]|\xfe(?:" + _v1_starts() + rb")", re.DOTALL)

#: LinkError kinds for damage; signing refusals use guardian.mavlink.signing's names, roles the reader's.
GARBAGE, BAD_FRAME, UNKNOWN_MSG_ID = "garbage", "bad_frame", "unknown_msg_id"


class Frame(NamedTuple):
    """A whole packet whose CRC holds, and, where signing is checked, whose signature does."""

    packet: bytes
    msg_id: int
    system: int
    component: int
    signed: bool  # carries a signature block
    verified: bool  # the signature block was checked against the key and accepted

    @property
    def link_id(self) -> int | None:
        return signature_fields(self.packet)[0] if self.signed else None


class LinkError(NamedTuple):
    """Bytes that are not a usable packet: what they were, and how many bytes they spanned.

    (A named tuple: on adversarial input one is made for every few bytes, and a dataclass costs more.)
    """

    kind: str
    size: int
    msg_id: int | None = None
    detail: str = ""
    system: int | None = None


#: Screens a checked packet before its signature is looked at: (msg_id, system, component) -> refusal or None.
Screen = Callable[[int, int, int], "str | None"]


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's X.25 checksum (CRC-16/MCRF4XX), continued from ``crc``."""
    return _mcrf4xx(data, crc)


def packet_length(buffer: bytes, start: int) -> int | None:
    """Length of the MAVLink packet starting at ``start``, from its header; None if not (yet) known."""
    if start >= len(buffer):
        return None
    magic = buffer[start]
    if magic == V2_MAGIC and start + 3 <= len(buffer):
        signed = buffer[start + 2] & SIGNED_FLAG
        return V2_OVERHEAD + buffer[start + 1] + (SIGNATURE_BLOCK_LEN if signed else 0)
    if magic == V1_MAGIC and start + 2 <= len(buffer):
        return V1_OVERHEAD + buffer[start + 1]
    return None


def header_ids(packet: bytes) -> tuple[int, int, int]:
    """(message id, system id, component id) from a packet's header."""
    if packet[0] == V2_MAGIC:
        return packet[7] | packet[8] << 8 | packet[9] << 16, packet[5], packet[6]
    return packet[5], packet[3], packet[4]


def crc_ok(packet: bytes, msg_id: int) -> bool:
    """The packet's checksum, with its message's CRC_EXTRA, as MAVLink defines it; False for an unknown id."""
    extra = _EXTRA_BYTES.get(msg_id)
    if extra is None:
        return False
    signature = SIGNATURE_BLOCK_LEN if packet[0] == V2_MAGIC and packet[2] & SIGNED_FLAG else 0
    end = len(packet) - 2 - signature
    crc = _mcrf4xx(extra, _mcrf4xx(packet[1:end], 0xFFFF))
    return crc == (packet[end] | packet[end + 1] << 8)


class _NeedMore:
    """The candidate at the scan position needs bytes not yet received."""


_NEED_MORE = _NeedMore()


class Framer:
    """One link's framer. ``signing``: check signatures (None: take signed packets unchecked).

    ``screen`` is asked about every checked packet before its signature is, so a
    link's role can refuse packets on their clear header fields without the
    signing state ever seeing them. Counters: ``frames``, ``garbage_bytes``
    (bytes in no packet) and ``candidates`` (packet starts examined: a
    candidate waiting for more bytes is counted again when they come).
    ``unsigned_allowed``: this link's policy for unsigned packets (signing.py's SigningState); by default
    the signing state's own.
    """

    def __init__(self, signing: SigningState | None = None, screen: Screen | None = None,
                 unsigned_allowed: Collection[int] | None | StatePolicy = STATE_POLICY):
        self.signing = signing
        self.screen = screen
        self.unsigned_allowed = unsigned_allowed
        self._buffer = bytearray()
        self._shadow_end = 0  # bytes before this offset belong to a failed candidate already reported
        self.frames = 0
        self.garbage_bytes = 0
        self.candidates = 0  # packet starts examined in Python: the framer's cost, at most one each

    @property
    def pending(self) -> bytes:
        """Bytes kept for the next call: the start of a packet not yet whole."""
        return bytes(self._buffer)

    def receive(self, data: bytes, whole: bool = False) -> list[Frame | LinkError]:
        buffer = self._buffer
        buffer += data
        out: list[Frame | LinkError] = []
        search, candidate = _CANDIDATE.search, self._candidate
        end, pos, examined = len(buffer), 0, 0
        run = 0  # garbage bytes skipped since the last thing reported, outside any failed candidate
        shadow = self._shadow_end  # bytes before this offset lie inside a failed candidate already reported
        while pos < end:
            match = search(buffer, pos)
            start = match.start() if match is not None else end - (0 if whole else _magic_tail(buffer, pos, end))
            if start > pos:
                self.garbage_bytes += start - pos
                if start > shadow:
                    run += start - (pos if pos > shadow else shadow)
                pos = start
            if match is None:
                break
            examined += 1
            item, size = candidate(buffer, start, end, whole)
            if item is _NEED_MORE:
                break
            if size:  # a whole packet, taken or refused
                if run:
                    out.append(LinkError(GARBAGE, run))
                    run = 0
                out.append(item)
                pos = start + size
                continue
            # Not a packet: resynchronise one byte on, inside what it claimed. One failing inside the claim of
            # another already reported is the same damage, not reported again (nor paid for downstream).
            if start >= shadow:
                if run:
                    out.append(LinkError(GARBAGE, run))
                    run = 0
                out.append(item)
            if start + item.size > shadow:
                shadow = start + item.size
            self.garbage_bytes += 1
            pos = start + 1
        if run:
            out.append(LinkError(GARBAGE, run))
        del buffer[:pos]
        self._shadow_end = max(0, shadow - pos)
        self.candidates += examined
        return out

    def _candidate(self, buffer: bytearray, start: int, end: int, whole: bool):
        """(Frame or LinkError, bytes it takes: 0 to resynchronise) for the candidate at ``start``."""
        available = end - start
        v2 = buffer[start] == V2_MAGIC
        header_len = V2_HEADER_LEN if v2 else V1_HEADER_LEN
        if available < header_len:
            return (_NEED_MORE, 0) if not whole else (LinkError(BAD_FRAME, available, detail="truncated header"), 0)
        length = buffer[start + 1]
        if v2:
            msg_id = buffer[start + 7] | buffer[start + 8] << 8 | buffer[start + 9] << 16
            system, component = buffer[start + 5], buffer[start + 6]
            signed = bool(buffer[start + 2] & SIGNED_FLAG)
        else:
            msg_id, system, component, signed = buffer[start + 5], buffer[start + 3], buffer[start + 4], False
        total = header_len + length + 2 + (SIGNATURE_BLOCK_LEN if signed else 0)
        max_payload = MAX_PAYLOAD.get(msg_id)
        claimed = total if total < available else available
        if max_payload is None:
            # No CRC_EXTRA to check it against: most likely garbage, and its length may not be believed.
            return LinkError(UNKNOWN_MSG_ID, claimed, msg_id, system=system), 0
        if length > max_payload:
            return LinkError(BAD_FRAME, claimed, msg_id, "length beyond the message's"), 0
        if available < total:
            if not whole:
                return _NEED_MORE, 0
            return LinkError(BAD_FRAME, available, msg_id, "truncated"), 0
        crc_at = start + header_len + length
        crc = _mcrf4xx(_EXTRA_BYTES[msg_id], _mcrf4xx(buffer[start + 1:crc_at], 0xFFFF))
        if crc != buffer[crc_at] | buffer[crc_at + 1] << 8:
            return LinkError(BAD_FRAME, total, msg_id, "bad CRC"), 0
        packet = bytes(buffer[start:start + total])
        # A packet whose CRC holds is taken whole from here on, refused or not: it is a real packet.
        if self.screen is not None:
            refusal = self.screen(msg_id, system, component)
            if refusal is not None:
                return LinkError(refusal, total, msg_id, system=system), total
        verified = False
        if self.signing is not None:
            refusal = self.signing.check(packet, msg_id, system, component, signed, self.unsigned_allowed)
            if refusal is not None:
                return LinkError(refusal, total, msg_id, system=system), total
            verified = signed
        self.frames += 1
        return Frame(packet, msg_id, system, component, signed, verified), total


def _magic_tail(buffer: bytearray, pos: int, end: int) -> int:
    """How many bytes at the end may still begin a candidate once more bytes come.

    The pattern needs 3 bytes of a v2 header and up to 6 of a v1 one before it can match.
    """
    for keep in range(min(V1_HEADER_LEN - 1, end - pos), 0, -1):
        magic = buffer[end - keep]
        if magic == V1_MAGIC or (magic == V2_MAGIC and keep <= 2):
            return keep
    return 0


def decoder() -> mavlink.MAVLink:
    """A pymavlink decoder for packets this framer passed: keyless, since signatures are checked here."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    return parser


def decode(frame: Frame, parser: mavlink.MAVLink) -> mavlink.MAVLink_message | LinkError:
    """The pymavlink message of a frame, marked signed only if its signature was verified here."""
    try:
        message = parser.decode(bytearray(frame.packet))
    except Exception as error:  # pymavlink's unpacking of a CRC-valid packet: never let it raise out
        return LinkError(BAD_FRAME, len(frame.packet), frame.msg_id, f"undecodable: {error}", frame.system)
    message._signed = frame.verified
    if frame.signed:
        message._link_id = frame.link_id
    return message
