"""Command profiles: one module per firmware guardian can command, chosen from the autopilot's first HEARTBEAT.

A mode number means different things on different firmware (custom_mode 4 is
HOLD on ArduPilot Rover, GUIDED on ArduCopter; PX4 packs a main and a sub mode
into it), so guardian commands an autopilot only through the profile that
fits its HEARTBEAT's ``autopilot`` (MAV_AUTOPILOT) and ``type`` (MAV_TYPE).
When none fits, guardian only advises. Everything firmware-specific lives in
a profile: its commander (a :class:`~guardian.mavlink.commander.Commander`
subclass), its mode names, which
parameters make telemetry stream by itself, and which settings stop the rover
from driving where guardian sends it (for ``guardian check``).

Adding a firmware: a module with a ``PROFILE`` and an entry in ``PROFILES``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink


@dataclass(frozen=True)
class CommandProfile:
    """What guardian knows about commanding one firmware on one kind of vehicle."""

    name: str  # as guardian check and the notices show it
    autopilot: int  # MAV_AUTOPILOT
    vehicle_types: frozenset[int]  # MAV_TYPE values the firmware reports for this vehicle
    commander: Callable  # (CommandingConfig, to_global, rejected) -> Commander
    mode_name: Callable[[int | None], str]
    #: MAV_DATA_STREAM group per message id, for REQUEST_DATA_STREAM when SET_MESSAGE_INTERVAL is unsupported.
    stream_groups: Mapping[int, int] = field(default_factory=dict)
    #: The settings that would make these messages (id -> wanted Hz) come unasked; "" if there are none.
    stream_hint: Callable[[dict[int, float]], str] = lambda asked: ""
    #: What to check when a stream falls short however often it is asked for.
    rates_hint: str = "check the autopilot's stream rates"
    #: Parameters read once the autopilot is known, and what each value means if it stops the rover driving.
    parameters: Mapping[str, Callable[[float], str | None]] = field(default_factory=dict)
    #: Those read as well when the offboard option is on: setpoint period (s) -> the same mapping; None: no offboard.
    offboard_parameters: Callable[[float], Mapping[str, Callable[[float], str | None]]] | None = None
    #: Integer parameters carry their bits in PARAM_VALUE's float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, as
    #: PX4), not the value cast to float (ArduPilot's C cast).
    param_bytewise: bool = False

    def fits(self, autopilot: int, vehicle_type: int) -> bool:
        return autopilot == self.autopilot and vehicle_type in self.vehicle_types


def _profiles() -> tuple[CommandProfile, ...]:
    from guardian.mavlink.profiles import ardupilot_rover, px4_rover

    return (ardupilot_rover.PROFILE, px4_rover.PROFILE)


def choose_profile(autopilot: int, vehicle_type: int) -> CommandProfile | None:
    """The profile that fits a HEARTBEAT's autopilot and type, or None (guardian then only advises)."""
    return next((p for p in _profiles() if p.fits(autopilot, vehicle_type)), None)


FIRMWARE_NAMES = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", mavlink.MAV_AUTOPILOT_PX4: "PX4"}


def autopilot_name(autopilot: int, vehicle_type: int) -> str:
    """An autopilot as its HEARTBEAT names it, e.g. "PX4 GROUND_ROVER" or "ArduPilot QUADROTOR"."""
    return f"{_enum_name('MAV_AUTOPILOT', autopilot)} {_enum_name('MAV_TYPE', vehicle_type)}"


def unsupported_autopilot(status) -> str | None:
    """The autopilot's name if no profile fits its HEARTBEAT (``autopilot``, ``vehicle_type``), else None."""
    if choose_profile(status.autopilot, status.vehicle_type) is not None:
        return None
    return autopilot_name(status.autopilot, status.vehicle_type)


def _enum_name(enum: str, value: int) -> str:
    if enum == "MAV_AUTOPILOT" and value in FIRMWARE_NAMES:
        return FIRMWARE_NAMES[value]
    entry = mavlink.enums[enum].get(value)
    return entry.name.removeprefix(f"{enum}_") if entry is not None else f"{enum} {value}"


__all__ = ["CommandProfile", "autopilot_name", "choose_profile", "unsupported_autopilot"]
