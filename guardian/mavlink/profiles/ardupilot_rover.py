"""ArduPilot Rover (and boat): its numbers and rules, and how guardian commands it.

- flee / protean / refuge / evade (GoTo): DO_SET_MODE GUIDED, then
  SET_POSITION_TARGET_GLOBAL_INT with the position-only type mask, then
  DO_CHANGE_SPEED (entering GUIDED resets the speed, and Rover takes a speed
  only once GUIDED has a destination); later GoTos send only what changed.
- thanatosis (Hold): DO_SET_MODE HOLD.
- hand-back: DO_SET_MODE to the mode taken over from (AUTO resumes its mission).
- a GUIDED target has no ACK: Rover reports its destination in
  POSITION_TARGET_GLOBAL_INT (``GCS_MAVLINK_Rover::send_position_target_global_int``,
  SRn_EXT_STAT stream) while a mode has one, which confirms it. A speed refused
  before the target arrived (GUIDED's Stop submode refuses DO_CHANGE_SPEED) is
  sent again once the target is confirmed.
- telemetry streams per port as the SRn_* parameters say (``GCS_Common.cpp``).
- missions keep home at item 0 (``AP_Mission``); guardian's goal is the
  mission's last waypoint, so that needs nothing here.

Sources: ArduPilot ``Rover/mode.h`` (``Mode::Number``), ``Rover/GCS_Mavlink.cpp``
(``handle_set_position_target_global_int`` / ``_local_ned``: which type-mask
combinations GUIDED obeys), ``Rover/defines.h`` (Rover's own
``MAVLINK_SET_POS_TYPE_MASK_*``: horizontal bits only, a rover ignores z),
``GCS_Common.cpp`` (arm/disarm magic values, the stream groups). The MAVLink
bit values are those of ``POSITION_TARGET_TYPEMASK`` in common.xml.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import GoTo, Vec2
from guardian.mavlink.commander import Commander, CommandingConfig, Step
from guardian.mavlink.profiles import CommandProfile
from guardian.mavlink.units import Geodetic, degE7_from_deg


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


def mode_name(mode: int | None) -> str:
    try:
        return RoverMode(mode).name
    except ValueError:
        return f"mode {mode}"


#: What ArduPilot's Rover firmware reports itself as: a rover, or a boat (FRAME_CLASS 2); same modes.
ROVER_TYPES = frozenset({mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SURFACE_BOAT})

GROUND_SPEED = 1  # DO_CHANGE_SPEED param1: speed type

#: The REQUEST_DATA_STREAM group ArduPilot sends each message in (GCS_Common.cpp, its stream tables).
STREAM_GROUPS = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: mavlink.MAV_DATA_STREAM_POSITION,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: mavlink.MAV_DATA_STREAM_EXTRA3,
}
#: The ArduPilot parameter that sets each group's rate on port n (SRn_POSITION, ...), for the hint to set it.
GROUP_PARAMETERS = {
    mavlink.MAV_DATA_STREAM_POSITION: "POSITION",
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: "EXT_STAT",
    mavlink.MAV_DATA_STREAM_EXTRA3: "EXTRA3",
}


def parameter_hint(asked: dict[int, float]) -> str:
    """The SRn_* settings that would make these messages (id -> wanted Hz) come unasked on ArduPilot."""
    rates: dict[str, float] = {}
    for msg_id, hz in asked.items():
        group = STREAM_GROUPS.get(msg_id)
        if group in GROUP_PARAMETERS:
            name = f"SRn_{GROUP_PARAMETERS[group]}"
            rates[name] = max(rates.get(name, 0.0), hz)
    return ", ".join(f"{name} >= {hz:g}" for name, hz in rates.items())


@dataclass
class ArduPilotRoverCommander(Commander):
    """Intents to ArduPilot Rover commands (GUIDED targets, HOLD, the mode taken over from)."""

    HOLD_MODE: ClassVar[int] = RoverMode.HOLD
    DRIVE_MODE: ClassVar[int] = RoverMode.GUIDED
    FEEDBACK_HINT: ClassVar[str] = "ArduPilot: set SRn_EXT_STAT"

    def mode_name(self, mode: int | None) -> str:
        return mode_name(mode)

    def _goto(self, intent: GoTo, core_t: float, now: float) -> None:
        if self._mode_after_queue() != RoverMode.GUIDED:
            self._take_over()
            self._queue(self._set_mode(RoverMode.GUIDED), core_t, now)
            self.speed_set = self.target_set = None  # ArduPilot resets the speed on entering GUIDED
        # Target first: Rover's GUIDED has no speed control until it has a destination (its Stop
        # submode refuses DO_CHANGE_SPEED), so the speed follows the target.
        if intent.target != self.target_set:
            step = self._position_target(intent.target)
            if step is None:
                self.notices.append("no home position yet: cannot send a GUIDED target")
                return
            self._queue(step, core_t, now)
            self.target_set = intent.target
        if intent.speed_mps != self.speed_set:
            self._queue(self._change_speed(intent.speed_mps), core_t, now)
            self.speed_set = intent.speed_mps

    def _hold(self, core_t: float | None, now: float) -> None:
        self._queue(self._set_mode(RoverMode.HOLD), core_t, now)

    def _set_mode(self, mode: int) -> Step:
        return self._command(f"DO_SET_MODE {mode_name(mode)}", mavlink.MAV_CMD_DO_SET_MODE,
                             mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(mode), mode=int(mode))

    def _change_speed(self, speed: float) -> Step:
        return self._command(f"DO_CHANGE_SPEED {speed:g}", mavlink.MAV_CMD_DO_CHANGE_SPEED, GROUND_SPEED, speed, -1.0,
                             speed=speed)

    def _position_target(self, target: Vec2) -> Step | None:
        place = self.to_global(target)
        if place is None:
            return None
        cfg = self.config
        lat, lon = degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg)

        def build(_confirmation: int):
            return mavlink.MAVLink_set_position_target_global_int_message(
                0, cfg.target_system, cfg.target_component, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY,
                lat, lon, 0.0, 0, 0, 0, 0, 0, 0, 0, 0,
            )

        return Step(f"SET_POSITION_TARGET {target[0]:.2f},{target[1]:.2f}", build, target=(lat, lon))



def _commander(config: CommandingConfig, to_global: Callable[[object], Geodetic | None],
               rejected: Counter[str]) -> ArduPilotRoverCommander:
    return ArduPilotRoverCommander(config, to_global=to_global, rejected=rejected)


PROFILE = CommandProfile(
    name="ArduPilot Rover",
    autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_types=ROVER_TYPES,
    commander=_commander,
    mode_name=lambda mode: mode_name(mode),
    stream_groups=STREAM_GROUPS,
    stream_hint=parameter_hint,
    rates_hint="check the port's SRn_ rates",
)


__all__ = ["PROFILE", "ArduPilotRoverCommander", "RoverMode", "guided_target_kind", "mode_name", "parameter_hint"]
