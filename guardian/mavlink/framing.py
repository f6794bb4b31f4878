"""Cutting a byte stream into MAVLink packets by their headers, sans-I/O.

A packet's length is in its header (v1: 0xFE, len; v2: 0xFD, len, flags with
the signed bit), so packets are cut without pymavlink's byte-by-byte parser;
each is then decoded (CRC, signature) by pymavlink's ``MAVLink.decode``.
Bytes that do not start a packet are dropped one at a time and counted.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

V1_MAGIC, V2_MAGIC = 0xFE, 0xFD
V1_OVERHEAD = 8  # magic, len, seq, sysid, compid, msgid, crc(2)
V2_OVERHEAD = 12  # magic, len, incompat, compat, seq, sysid, compid, msgid(3), crc(2)
SIGNATURE_LEN = 13
SIGNED_FLAG = 0x01
MAGICS = bytes((V1_MAGIC, V2_MAGIC))


def packet_length(buffer: bytes, start: int) -> int | None:
    """Length of the MAVLink packet starting at ``start``, from its header; None if not (yet) known."""
    if start >= len(buffer):
        return None
    magic = buffer[start]
    if magic == V2_MAGIC and start + 3 <= len(buffer):
        signed = buffer[start + 2] & SIGNED_FLAG
        return V2_OVERHEAD + buffer[start + 1] + (SIGNATURE_LEN if signed else 0)
    if magic == V1_MAGIC and start + 2 <= len(buffer):
        return V1_OVERHEAD + buffer[start + 1]
    return None


def header_ids(packet: bytes) -> tuple[int, int, int]:
    """(message id, system id, component id) from a packet's header."""
    if packet[0] == V2_MAGIC:
        return packet[7] | packet[8] << 8 | packet[9] << 16, packet[5], packet[6]
    return packet[5], packet[3], packet[4]


def crc_ok(packet: bytes, msg_id: int) -> bool:
    """The packet's X.25 checksum, with its message's CRC_EXTRA, as MAVLink defines it."""
    signature = SIGNATURE_LEN if packet[0] == V2_MAGIC and packet[2] & SIGNED_FLAG else 0
    end = len(packet) - 2 - signature
    crc = mavlink.x25crc(packet[1:end])
    crc.accumulate(bytes((mavlink.mavlink_map[msg_id].crc_extra,)))
    return crc.crc == (packet[end] | packet[end + 1] << 8)


class Framer:
    """Feed it link bytes in any chunks; take whole packets one at a time; give back one that fails.

    A packet that fails to decode is most likely garbage that happened to start
    with a magic byte: ``reject`` puts all but its first byte back, so the real
    packets it may have swallowed are found again.
    """

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.garbage_bytes = 0

    def feed(self, data: bytes) -> None:
        self.buffer += data

    def next(self) -> bytes | None:
        """The next whole packet, or None until more bytes arrive."""
        buffer = self.buffer
        while buffer and buffer[0] not in MAGICS:
            starts = [i for i in (buffer.find(b"\xfd"), buffer.find(b"\xfe")) if i >= 0]
            skip = min(starts) if starts else len(buffer)
            self.garbage_bytes += skip
            del buffer[:skip]
        length = packet_length(buffer, 0)
        if length is None or length > len(buffer):
            return None
        packet = bytes(buffer[:length])
        del buffer[:length]
        return packet

    def reject(self, packet: bytes) -> None:
        self.garbage_bytes += 1
        self.buffer[0:0] = packet[1:]

    @property
    def pending(self) -> bytes:
        return bytes(self.buffer)
