"""ArduPilot Rover's numbers and GUIDED rules as the simulator plays them: the test oracle's own copy.

Written from ArduPilot's source, deliberately not imported from guardian: the
simulated autopilot is what guardian's ArduPilot profile is tested against,
so a wrong mode number or type-mask rule on either side makes a test fail
instead of both sides agreeing on the same mistake.

Sources: ``Rover/mode.h`` (``enum class Number``), ``Rover/GCS_Mavlink.cpp``
(``handle_set_position_target_global_int``: which type-mask combinations
GUIDED obeys), ``Rover/defines.h`` (``MAVLINK_SET_POS_TYPE_MASK_*``: the
horizontal bits only), ``GCS_Common.cpp`` (the arm/disarm magic values) and
``GCS_Signing.cpp`` (``accept_unsigned_callback``); the bit values are
``POSITION_TARGET_TYPEMASK`` in MAVLink's common.xml.
"""

from __future__ import annotations

from enum import IntEnum


class RoverMode(IntEnum):
    """Rover's ``Mode::Number``: HEARTBEAT.custom_mode and DO_SET_MODE param2."""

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


# POSITION_TARGET_TYPEMASK: a set bit means "ignore this field".
X_IGNORE, Y_IGNORE, Z_IGNORE = 1, 2, 4
VX_IGNORE, VY_IGNORE, VZ_IGNORE = 8, 16, 32
AX_IGNORE, AY_IGNORE, AZ_IGNORE = 64, 128, 256
YAW_IGNORE, YAW_RATE_IGNORE = 1024, 2048

# Rover's groups (Rover/defines.h): any bit of a group set ignores the whole group; z never counts.
POS_IGNORE = X_IGNORE | Y_IGNORE
VEL_IGNORE = VX_IGNORE | VY_IGNORE
ACC_IGNORE = AX_IGNORE | AY_IGNORE

#: What Rover reports in POSITION_TARGET_GLOBAL_INT.type_mask: position only (0x0DF8), plus the upper bits.
POSITION_ONLY = VX_IGNORE | VY_IGNORE | VZ_IGNORE | AX_IGNORE | AY_IGNORE | AZ_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE

#: COMPONENT_ARM_DISARM param2 values that skip the arming / disarming checks.
FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0

#: Accepted unsigned on a signed link: RADIO_STATUS (109), which a telemetry radio cannot sign.
UNSIGNED_ALLOWED_MSG_IDS = frozenset({109})


def guided_target_kind(type_mask: int) -> str:
    """What GUIDED does with a SET_POSITION_TARGET_* of this type mask; the first matching rule wins.

    A usable position always wins; velocity / yaw / yaw-rate combinations are
    obeyed only with acceleration ignored; anything else is silently dropped.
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
    rules = {(True, False, False): "velocity", (True, False, True): "velocity+yaw_rate",
             (True, True, False): "velocity+yaw", (False, True, False): "yaw", (False, False, True): "yaw_rate"}
    return rules.get((vel, yaw, yaw_rate), "none")


__all__ = ["FORCE_ARM_MAGIC", "FORCE_DISARM_MAGIC", "POSITION_ONLY", "UNSIGNED_ALLOWED_MSG_IDS", "RoverMode",
           "guided_target_kind"]
