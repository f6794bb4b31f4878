"""ArduPilot Rover as seen over MAVLink: mode numbers, type masks, magic values.

Sources: ArduPilot ``Rover/mode.h`` (``Mode::Number``), ``Rover/GCS_Mavlink.cpp``
(``handle_set_position_target_global_int`` / ``_local_ned``: which type-mask
combinations GUIDED obeys), ``Rover/defines.h`` (Rover's own
``MAVLINK_SET_POS_TYPE_MASK_*``: horizontal bits only, a rover ignores z) and
``GCS_Common.cpp`` (arm/disarm magic values). The MAVLink bit values are those of ``POSITION_TARGET_TYPEMASK`` in
common.xml.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class RoverMode(IntEnum):
    """ArduPilot Rover flight modes (HEARTBEAT.custom_mode, DO_SET_MODE param2)."""

    MANUAL = 0
    ACRO = 1
    STEERING = 3
    HOLD = 4
    LOITER = 5
    FOLLOW = 6
    SIMPLE = 7
    AUTO = 10
    RTL = 11
    SMART_RTL = 12
    GUIDED = 15
    INITIALISING = 16


# POSITION_TARGET_TYPEMASK bits: a set bit means "ignore this field".
X_IGNORE = 1 << 0
Y_IGNORE = 1 << 1
Z_IGNORE = 1 << 2
VX_IGNORE = 1 << 3
VY_IGNORE = 1 << 4
VZ_IGNORE = 1 << 5
AX_IGNORE = 1 << 6
AY_IGNORE = 1 << 7
AZ_IGNORE = 1 << 8
FORCE_SET = 1 << 9
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11

# Rover tests these groups with a plain bitwise AND: any bit of a group set means
# the whole group is ignored. Rover's groups hold the horizontal bits only
# (Rover/defines.h), so an ignored z, vz or az changes nothing for a rover.
POS_IGNORE = X_IGNORE | Y_IGNORE
VEL_IGNORE = VX_IGNORE | VY_IGNORE
ACC_IGNORE = AX_IGNORE | AY_IGNORE

#: Position only: velocity, acceleration, yaw and yaw rate ignored (0x0DF8).
POSITION_ONLY = VX_IGNORE | VY_IGNORE | VZ_IGNORE | AX_IGNORE | AY_IGNORE | AZ_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE
#: Velocity only (heading and speed from the velocity vector) (0x0DC7).
VELOCITY_ONLY = X_IGNORE | Y_IGNORE | Z_IGNORE | AX_IGNORE | AY_IGNORE | AZ_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE

GuidedTarget = Literal["position", "velocity", "velocity+yaw_rate", "velocity+yaw", "yaw", "yaw_rate", "none"]


def guided_target_kind(type_mask: int) -> GuidedTarget:
    """What ArduPilot Rover's GUIDED mode does with a SET_POSITION_TARGET_* of this type mask.

    The first matching rule wins, as in ``handle_set_position_target_global_int``:
    a usable position always wins; otherwise velocity/yaw/yaw-rate combinations
    are obeyed only with acceleration ignored; anything else is silently dropped.
    """
    pos = not type_mask & POS_IGNORE
    vel = not type_mask & VEL_IGNORE
    acc_ignored = bool(type_mask & ACC_IGNORE)
    yaw = not type_mask & YAW_IGNORE
    yaw_rate = not type_mask & YAW_RATE_IGNORE
    if pos:
        return "position"
    if not acc_ignored:
        return "none"
    if vel and not yaw and not yaw_rate:
        return "velocity"
    if vel and not yaw and yaw_rate:
        return "velocity+yaw_rate"
    if vel and yaw and not yaw_rate:
        return "velocity+yaw"
    if not vel and yaw and not yaw_rate:
        return "yaw"
    if not vel and not yaw and yaw_rate:
        return "yaw_rate"
    return "none"


#: COMPONENT_ARM_DISARM param2 values that skip the arming / disarming checks.
FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0

#: Message ids ArduPilot accepts unsigned on a signed link (GCS_Signing.cpp
#: accept_unsigned_callback: RADIO_STATUS from a telemetry radio, which cannot sign).
UNSIGNED_ALLOWED_MSG_IDS = frozenset({109})  # RADIO_STATUS


#: What ArduPilot's Rover firmware reports itself as: a rover, or a boat (FRAME_CLASS 2); same modes.
ROVER_TYPES = frozenset({mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SURFACE_BOAT})


def unsupported_autopilot(status) -> str | None:
    """The autopilot's name if ArduPilot Rover's mode numbers would be wrong for it, else None.

    ``status`` has the HEARTBEAT's ``autopilot`` (MAV_AUTOPILOT) and ``vehicle_type`` (MAV_TYPE).

    Mode numbers mean different things on other firmware: 4 is HOLD on Rover
    but GUIDED on ArduCopter, and PX4 packs a main and a sub mode into
    custom_mode. Commanding those with Rover's numbers would be unsafe.
    """
    if status.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and status.vehicle_type in ROVER_TYPES:
        return None
    autopilot = _enum_name("MAV_AUTOPILOT", status.autopilot)
    vehicle = _enum_name("MAV_TYPE", status.vehicle_type)
    return f"{autopilot} {vehicle}"


FIRMWARE_NAMES = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", mavlink.MAV_AUTOPILOT_PX4: "PX4"}


def _enum_name(enum: str, value: int) -> str:
    if enum == "MAV_AUTOPILOT" and value in FIRMWARE_NAMES:
        return FIRMWARE_NAMES[value]
    entry = mavlink.enums[enum].get(value)
    return entry.name.removeprefix(f"{enum}_") if entry is not None else f"{enum} {value}"


def mode_name(mode: int | None) -> str:
    try:
        return RoverMode(mode).name
    except ValueError:
        return f"mode {mode}"
