"""Telemetry logs in the standard .tlog layout, written and read without losing good records.

A .tlog is a sequence of records: an 8-byte big-endian timestamp in
microseconds since the Unix epoch, then one raw MAVLink packet (v1 or v2, as
it crossed the link). It is what MAVProxy and QGroundControl write and what
pymavlink's ``mavutil.mavlink_connection`` reads.

The reader is sans-I/O over a bytes object: it walks record by record, takes
each packet's length from its own header, and on damage (a bad CRC, garbage,
a record cut short, a clock going backwards, a message this dialect does not
know) reports the byte offset and the reason, skips, and carries on.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.framing import V1_MAGIC, V2_MAGIC, crc_ok, header_ids, packet_length

TIMESTAMP = struct.Struct(">Q")
#: How far apart two neighbouring records' clocks may plausibly be when resynchronising (1 day).
RESYNC_WINDOW_US = 86_400_000_000
#: A record this far ahead of the one before (1 hour) must be borne out by the record after it, or its
#: timestamp is taken for damage: a live link logs something every second (guardian's own heartbeat).
JUMP_US = 3_600_000_000


@dataclass(frozen=True, slots=True)
class Record:
    offset: int  # byte offset of the record's timestamp in the file
    timestamp_us: int
    packet: bytes
    message: object | None  # the decoded pymavlink message; None for a checked packet nobody asked to decode
    msg_id: int
    system: int
    component: int


@dataclass(frozen=True, slots=True)
class Skipped:
    offset: int
    reason: str


class TlogReader:
    """Iterate the good records of a .tlog held in memory; ``skipped`` lists what was not good.

    ``decode`` names the message ids worth decoding; the others are only
    checked (length, id, checksum) and come with ``message = None``, which
    makes reading a full autopilot log several times cheaper. None decodes all.
    """

    def __init__(self, data: bytes, decode: frozenset[int] | None = None):
        self.data = data
        self.decode = decode
        self.skipped: list[Skipped] = []
        self._decoder = mavlink.MAVLink(None)
        self._decoder.robust_parsing = True

    @classmethod
    def open(cls, path: str | Path) -> TlogReader:
        return cls(Path(path).read_bytes())

    def __iter__(self) -> Iterator[Record]:
        data, offset, last_us = self.data, 0, None
        if not data:
            self.skipped.append(Skipped(0, "empty log"))
            return
        while offset < len(data):
            if offset + TIMESTAMP.size >= len(data):
                self.skipped.append(Skipped(offset, f"truncated record: {len(data) - offset} bytes at the end"))
                return
            (timestamp_us,) = TIMESTAMP.unpack_from(data, offset)
            start = offset + TIMESTAMP.size
            length = packet_length(data, start)
            if length is None:
                self.skipped.append(Skipped(offset, "not a MAVLink packet"))
                offset = self._resync(offset + 1, last_us)
                continue
            if start + length > len(data):
                self.skipped.append(Skipped(offset, f"truncated record: packet needs {length} bytes, {len(data) - start} left"))
                return
            packet = data[start : start + length]
            msg_id, system, component = header_ids(packet)
            message = None
            if msg_id not in mavlink.mavlink_map:
                if start + length < len(data) and not self._record_starts(start + length, timestamp_us):
                    # Not a real packet of an unknown kind: damage whose false length would eat good records.
                    self.skipped.append(Skipped(offset, "corrupt packet: unknown message id and no record after it"))
                    offset = self._resync(offset + 1, last_us)
                    continue
                self.skipped.append(Skipped(offset, f"unknown message id {msg_id}"))
                offset = start + length
                continue
            if self.decode is None or msg_id in self.decode:
                try:
                    message = self._decoder.decode(bytearray(packet))
                except mavlink.MAVError as error:
                    self.skipped.append(Skipped(offset, f"corrupt packet: {error}"))
                    offset = self._resync(offset + 1, last_us)
                    continue
            elif not crc_ok(packet, msg_id):
                self.skipped.append(Skipped(offset, f"corrupt packet: bad checksum in message id {msg_id}"))
                offset = self._resync(offset + 1, last_us)
                continue
            if last_us is not None and timestamp_us < last_us:
                self.skipped.append(Skipped(offset, f"timestamp goes backwards by {last_us - timestamp_us} us"))
            elif (last_us is None or timestamp_us - last_us > JUMP_US) and not self._borne_out(
                    timestamp_us, last_us, start + length):
                ahead = "" if last_us is None else f" {timestamp_us - last_us} us ahead"
                self.skipped.append(Skipped(offset, f"timestamp jumps{ahead} and the next record's does not"))
            else:
                last_us = timestamp_us
                yield Record(offset, timestamp_us, packet, message, msg_id, system, component)
            offset = start + length

    def _borne_out(self, timestamp_us: int, last_us: int | None, next_offset: int) -> bool:
        """False for a timestamp far from the one before (or, for the first record, from those after) that the
        next records' do not follow: one damaged clock, which would otherwise swallow every later record."""
        following = self._timestamps_after(next_offset, 2)
        if not following:
            return last_us is None  # nothing after it to agree: a lone first record stands, a last jump does not
        return any(abs(t - timestamp_us) <= JUMP_US for t in following)

    def _timestamps_after(self, offset: int, count: int) -> list[int]:
        """The timestamps of the next ``count`` records that check, from ``offset`` on."""
        found = []
        while len(found) < count:
            offset = self._resync(offset, None)
            if offset >= len(self.data):
                break
            found.append(TIMESTAMP.unpack_from(self.data, offset)[0])
            offset += TIMESTAMP.size + packet_length(self.data, offset + TIMESTAMP.size)
        return found

    def _resync(self, offset: int, last_us: int | None) -> int:
        """The next offset that looks like a record: a plausible timestamp followed by a packet that checks.

        Bytes between the damage and that offset are covered by the damage's report.
        """
        data = self.data
        while offset + TIMESTAMP.size < len(data):
            start = offset + TIMESTAMP.size
            if data[start] in (V1_MAGIC, V2_MAGIC):
                (timestamp_us,) = TIMESTAMP.unpack_from(data, offset)
                if last_us is None or abs(timestamp_us - last_us) <= RESYNC_WINDOW_US:
                    length = packet_length(data, start)
                    if length is not None and start + length <= len(data) and self._checks(data[start : start + length]):
                        return offset
            offset += 1
        return len(data)

    def _record_starts(self, offset: int, near_us: int) -> bool:
        """Does a plausible record (timestamp near ``near_us``, then a packet that checks) start here?"""
        data = self.data
        start = offset + TIMESTAMP.size
        if start >= len(data) or data[start] not in (V1_MAGIC, V2_MAGIC):
            return False
        (timestamp_us,) = TIMESTAMP.unpack_from(data, offset)
        length = packet_length(data, start)
        return (abs(timestamp_us - near_us) <= RESYNC_WINDOW_US and length is not None
                and start + length <= len(data) and self._checks(data[start : start + length]))

    def _checks(self, packet: bytes) -> bool:
        try:
            self._decoder.decode(bytearray(packet))
        except mavlink.MAVError:
            return False
        return True


class TlogWriter:
    """Append records and flush each one, so a killed process leaves every complete record readable."""

    def __init__(self, handle: BinaryIO):
        self.handle = handle

    @classmethod
    def open(cls, path: str | Path) -> TlogWriter:
        return cls(open(path, "ab", buffering=0))

    def write(self, timestamp_us: int, packet: bytes) -> None:
        # One write call per record: with an unbuffered file a SIGKILL can cut only the last record.
        self.handle.write(TIMESTAMP.pack(timestamp_us) + packet)

    def close(self) -> None:
        self.handle.close()
