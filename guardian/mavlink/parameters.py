"""Reading the autopilot settings a command profile names, and saying which would stop the rover; sans-I/O.

Some settings decide whether the rover drives where guardian sends it at all
(PX4: a non-positive RO_SPEED_LIM and Hold, Mission and Return do not drive),
so once the profile is known guardian reads each with PARAM_REQUEST_READ
(by name, param_index -1; the MAVLink parameter protocol) and judges the
PARAM_VALUE that answers. An unanswered read is asked again every
``retry_s``, ``attempts`` times at most. Values are read as REAL32, which is
what the settings judged so far are; PX4 sends integer parameters bytewise
(the int32 bits in the float field), so an integer one would need its type
honoured here first.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink


@dataclass
class ParameterCheck:
    checks: Mapping[str, Callable[[float], str | None]]  # name -> the problem its value makes, or None
    target_system: int = 1
    target_component: int = 1
    retry_s: float = 1.0
    attempts: int = 3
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
        if name not in self.checks or message.param_type != mavlink.MAV_PARAM_TYPE_REAL32:
            return None
        first = name not in self.values
        self.values[name] = float(message.param_value)
        problem = self.checks[name](self.values[name])
        if problem is None:
            self.problems.pop(name, None)
        else:
            self.problems[name] = problem
        return problem if first else None


__all__ = ["ParameterCheck"]
