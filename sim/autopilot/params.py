"""The parameter protocol (PARAM_REQUEST_LIST / _READ / PARAM_SET) and a MAVFTP that has no files.

A mixin of :class:`sim.autopilot.RoverAutopilot`. Parameters are REAL32 unless
``_param_types`` names another type; an INT32 one goes out as the firmware
encodes it: its own four bytes in param_value when ``_param_bytewise`` (PX4,
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), else the value cast to float
(ArduPilot). A PARAM_SET is read back the same way.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from sim.link import Out, mavlink
from sim.autopilot.base import _FTP_NAK, _FTP_ACK, _FTP_ERR_FILE_NOT_FOUND, _FTP_ERR_INVALID_SESSION


def int32_in_float(value: int) -> float:
    """An INT32's bytes read as the float that carries them (bytewise encoding)."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def int32_from_float(carrier: float) -> int:
    return struct.unpack("<i", struct.pack("<f", carrier))[0]


class ParameterServer:
    """PARAM_* and MAVFTP, over ``self.params``."""

    _param_types: dict[str, int] = {}  # a personality's non-REAL32 parameters (never mutated here)
    _param_bytewise = False

    def _param_type(self, name: str) -> int:
        return self._param_types.get(name, mavlink.MAV_PARAM_TYPE_REAL32)

    def _param_value(self, name: str) -> object:
        names = list(self.params)
        param_type, value = self._param_type(name), self.params[name]
        if param_type == mavlink.MAV_PARAM_TYPE_REAL32:
            carried = float(np.float32(value))
        else:
            carried = int32_in_float(value) if self._param_bytewise else float(value)
        return mavlink.MAVLink_param_value_message(name.encode(), carried, param_type, len(names), names.index(name))

    def _on_param_request_list(self, msg, channel) -> list[Out]:
        return [Out(self._param_value(name), (self.sysid, self.compid), channel) for name in self.params]

    def _on_param_request_read(self, msg, channel) -> list[Out]:
        names = list(self.params)
        name = msg.param_id if msg.param_index < 0 else (names[msg.param_index] if msg.param_index < len(names) else None)
        if name not in self.params:
            self.counters.ignored += 1
            return []  # ArduPilot does not answer for a parameter it does not have
        return [Out(self._param_value(name), (self.sysid, self.compid), channel)]

    def _on_param_set(self, msg, channel) -> list[Out]:
        name, value = msg.param_id, msg.param_value
        if name not in self.params:
            self.counters.ignored += 1
            return []
        if self._param_type(name) != mavlink.MAV_PARAM_TYPE_REAL32:
            value = int32_from_float(value) if self._param_bytewise else value
        if not math.isfinite(value):
            self.counters.bad_fields += 1
            return []  # GCS_Param: NaN and inf are dropped without an answer
        low, high = self._param_limits.get(name, (-math.inf, math.inf))
        if name in self._read_only or not low <= value <= high:
            self.counters.bad_fields += name not in self._read_only
        else:
            self.params[name] = float(value) if self._param_type(name) == mavlink.MAV_PARAM_TYPE_REAL32 else int(value)
        return [Out(self._param_value(name), (self.sysid, self.compid), None)]  # every GCS sees parameter changes

    def _on_ftp(self, msg, channel) -> list[Out]:
        """MAVFTP: no files here. Opens get FileNotFound so ground stations use the parameter protocol at once."""
        payload = bytes(msg.payload)
        if len(payload) < 12:
            self.counters.bad_fields += 1
            return []
        seq, session, opcode = payload[0] | payload[1] << 8, payload[2], payload[3]
        if opcode in (1, 2):  # TerminateSession, ResetSessions: nothing to close, fine
            reply_op, size, data = _FTP_ACK, 0, b""
        else:
            error = _FTP_ERR_INVALID_SESSION if opcode in (5, 7, 12, 15) else _FTP_ERR_FILE_NOT_FOUND
            reply_op, size, data = _FTP_NAK, 1, bytes([error])
        header = bytes([(seq + 1) & 0xFF, ((seq + 1) >> 8) & 0xFF, session, reply_op, size, opcode, 0, 0, 0, 0, 0, 0])
        body = (header + data).ljust(251, b"\0")
        reply = mavlink.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), list(body))
        return [Out(reply, (self.sysid, self.compid), channel)]
