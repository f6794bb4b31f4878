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
