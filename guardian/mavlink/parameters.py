"""Reading the autopilot settings a command profile names, and saying which would stop the rover; sans-I/O.

Some settings decide whether the rover drives where guardian sends it at all
(PX4: a non-positive RO_SPEED_LIM and Hold, Mission and Return do not drive),
so once the profile is known guardian reads each with PARAM_REQUEST_READ
(by name, param_index -1; the MAVLink parameter protocol) and judges the
PARAM_VALUE that answers. An unanswered read is asked again every
``retry_s``, ``attempts`` times at most. An integer parameter's value is read
as its firmware encodes it: PX4 puts the integer's own bytes in the float
field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE; MAVLink's parameter
protocol, "Parameter Encoding"), ArduPilot the integer cast to float.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: MAV_PARAM_TYPE -> the struct format of its bytes, for the integer types carried in param_value's 4 bytes.
INTEGER_FORMATS = {mavlink.MAV_PARAM_TYPE_UINT8: "<B", mavlink.MAV_PARAM_TYPE_INT8: "<b",
                   mavlink.MAV_PARAM_TYPE_UINT16: "<H", mavlink.MAV_PARAM_TYPE_INT16: "<h",
                   mavlink.MAV_PARAM_TYPE_UINT32: "<I", mavlink.MAV_PARAM_TYPE_INT32: "<i"}


def decode_param_value(value: float, param_type: int, bytewise: bool) -> float | None:
    """A PARAM_VALUE's number; None for a type guardian does not read (64-bit and REAL64 do not fit 4 bytes)."""
    if param_type == mavlink.MAV_PARAM_TYPE_REAL32:
        return float(value)
    fmt = INTEGER_FORMATS.get(param_type)
    if fmt is None:
        return None
    if not bytewise:
        return float(value)
    raw = struct.pack("<f", value)  # the float field's 4 bytes, as sent
    return float(struct.unpack(fmt, raw[:struct.calcsize(fmt)])[0])


def encode_param_value(value: float, param_type: int, bytewise: bool) -> float:
    """The float to put in PARAM_SET / PARAM_VALUE for ``value`` of ``param_type`` (the inverse of the above)."""
    fmt = INTEGER_FORMATS.get(param_type)
    if fmt is None or not bytewise:
        return float(value)
    raw = struct.pack(fmt, int(value)).ljust(4, b"\0")
    return struct.unpack("<f", raw)[0]


@dataclass
class ParameterCheck:
    checks: Mapping[str, Callable[[float], str | None]]  # name -> the problem its value makes, or None
    target_system: int = 1
    target_component: int = 1
    retry_s: float = 1.0
    attempts: int = 3
    bytewise: bool = False  # integer values carry their own bytes (PX4), not a cast (ArduPilot)
    values: dict[str, float] = field(default_factory=dict)
    problems: dict[str, str] = field(default_factory=dict)
    _asked: dict[str, int] = field(default_factory=dict)
    _next_at: float = float("-inf")

    def poll(self, now: float) -> list:
        """PARAM_REQUEST_READ for each setting not yet answered, every ``retry_s``."""
        if now < self._next_at:
            return []
        out = []
        for name in self.checks:
            if name in self.values or self._asked.get(name, 0) >= self.attempts:
                continue
            self._asked[name] = self._asked.get(name, 0) + 1
            out.append(mavlink.MAVLink_param_request_read_message(
                self.target_system, self.target_component, name.encode(), -1))
        if out:
            self._next_at = now + self.retry_s
        return out

    def on_value(self, message) -> str | None:
        """A PARAM_VALUE from the autopilot; the problem it shows, the first time it is seen."""
        name = message.param_id if isinstance(message.param_id, str) else message.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        value = decode_param_value(message.param_value, message.param_type, self.bytewise)
        if name not in self.checks or value is None:
            return None
        first = name not in self.values
        self.values[name] = value
        problem = self.checks[name](self.values[name])
        if problem is None:
            self.problems.pop(name, None)
        else:
            self.problems[name] = problem
        return problem if first else None


__all__ = ["ParameterCheck", "decode_param_value", "encode_param_value"]
