"""Signed MAVLink 2 packets made by hand, fast enough to forge a hundred thousand of them in a test."""

import hashlib

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.framing import CRC_EXTRA, crc16
from guardian.mavlink.signing import MAX_TIMESTAMP

KEY = bytes(range(32))
WRONG_KEY = bytes(range(1, 33))
T0 = 31_000_000_000_000  # a signing timestamp (10 us units since 2015-01-01): late 2024


def heartbeat(mode=10):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             base, mode, 4, 3)


def signed(message, system=1, component=1, link_id=0, timestamp=T0, key=KEY, seq=0) -> bytes:
    """``message`` from ``system``/``component``, signed with ``key`` on ``link_id`` at ``timestamp``."""
    unsigned = bytearray(message.pack(mavlink.MAVLink(None, system, component)))
    return sign(unsigned, system, component, link_id, timestamp, key, seq)


def sign(packet: bytes, system: int, component: int, link_id: int, timestamp: int, key: bytes = KEY,
         seq: int = 0) -> bytes:
    """An unsigned v2 packet given another sender and a signature block (a real one for ``key``)."""
    body = bytearray(packet[:-2])
    body[2] |= 0x01  # incompatibility flag: signed
    body[4], body[5], body[6] = seq & 0xFF, system, component
    msg_id = body[7] | body[8] << 8 | body[9] << 16
    crc = crc16(bytes((CRC_EXTRA[msg_id],)), crc16(bytes(body[1:])))
    body += crc.to_bytes(2, "little") + bytes((link_id,)) + min(timestamp, MAX_TIMESTAMP).to_bytes(6, "little")
    return bytes(body + hashlib.sha256(key + bytes(body)).digest()[:6])


def poison(system=1, component=1, link_id=0) -> bytes:
    """The attack: a packet claiming a stream with the largest timestamp there is, signed without the key."""
    return signed(heartbeat(mode=0), system, component, link_id, MAX_TIMESTAMP, key=WRONG_KEY)
