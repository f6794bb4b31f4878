"""Modes and commands as ArduPilot Rover takes them: COMMAND_LONG / COMMAND_INT, SET_MODE, GUIDED targets.

A mixin of :class:`sim.autopilot.RoverAutopilot`; the results are Rover's (``Rover/GCS_Mavlink.cpp``,
``Rover/mode*.cpp``). A personality for another firmware overrides what differs (sim/px4_rover.py).
"""

from __future__ import annotations

import math

from guardian.mavlink.units import deg_from_degE7, valid_lat_lon
from sim import ardupilot_rover as ardupilot  # the oracle's own copy of the firmware's numbers
from sim.ardupilot_rover import RoverMode
from sim.link import Out, mavlink
from sim.mission import GLOBAL_FRAMES, MISSION, Item
from sim.autopilot.base import (
    SUPPORTED_MODES,
    SPEED_MIN,
    _LOCATION_COMMANDS,
    _LOCAL_FRAMES,
    _MODE_NUMBERS,
    _Command,
    _Guided,
)


class CommandHandling:
    """Modes, commands and GUIDED targets, answered as ArduPilot Rover answers them."""

    def _set_mode(self, mode: int) -> tuple[bool, list[Out]]:
        """Rover::set_mode: False (and why, in STATUSTEXT) when the mode cannot be entered."""
        if mode not in _MODE_NUMBERS:
            self.counters.bad_fields += 1
            return False, [self._statustext(mavlink.MAV_SEVERITY_WARNING, f"No such mode {mode}")]
        mode = RoverMode(mode)
        if mode == self.mode:
            return True, []  # already there: nothing re-initialised, as ArduPilot
        if mode not in SUPPORTED_MODES:
            return False, [self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Mode {mode.name} not in simulator")]
        out: list[Out] = []
        if mode == RoverMode.AUTO:
            if not self.mission_present():
                return False, [self._statustext(mavlink.MAV_SEVERITY_NOTICE, "No Mission. Can't set AUTO.")]
            self.mode = mode
            self.speed = self.default_speed()
            out.extend(self._start_mission())
            return True, out
        if self.mode == RoverMode.AUTO and self._run.state == mavlink.MISSION_STATE_ACTIVE:
            self._run.state = mavlink.MISSION_STATE_PAUSED
        self.mode = mode
        if mode == RoverMode.GUIDED:
            self._guided = _Guided()  # ModeGuided::_enter: stop, and wp_nav.init() resets the speed
            self.speed = self.default_speed()
        elif mode == RoverMode.RTL:
            self.speed = self.default_speed(rtl=True)
        return True, out

    def _set_desired_speed(self, speed: float) -> bool:
        """Mode::set_desired_speed as each Rover mode implements it."""
        if speed < SPEED_MIN:
            return False
        if self.mode == RoverMode.GUIDED and self._guided.submode != "wp":
            return False  # Stop: no speed control; HeadingAndSpeed: speed comes from the message
        if self.mode not in (RoverMode.AUTO, RoverMode.GUIDED, RoverMode.RTL):
            return False
        self.speed = speed
        return True

    def _on_command(self, msg, channel) -> list[Out]:
        if msg.target_component not in (0, self.compid):
            self.counters.not_for_us += 1
            return []
        if msg.get_type() == "COMMAND_INT":
            cmd = _Command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4),
                           float(msg.x), float(msg.y), msg.z, msg.frame, True)
        else:
            scale = 1e7 if msg.command in _LOCATION_COMMANDS else 1.0
            x = msg.param5 * scale if math.isfinite(msg.param5) else math.nan
            y = msg.param6 * scale if math.isfinite(msg.param6) else math.nan
            cmd = _Command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4), x, y, msg.param7,
                           mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, False)
        self.counters.commands += 1
        result, extra = self._command(cmd, channel, (msg.get_srcSystem(), msg.get_srcComponent()))
        name = mavlink.enums["MAV_RESULT"][result].name if result in mavlink.enums["MAV_RESULT"] else str(result)
        self.counters.ack[name] = self.counters.ack.get(name, 0) + 1
        ack = mavlink.MAVLink_command_ack_message(cmd.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        return [Out(ack, (self.sysid, self.compid), channel), *extra]

    def _command(self, cmd: _Command, channel, peer) -> tuple[int, list[Out]]:
        c, (p1, p2, p3, p4) = cmd.command, cmd.params
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p1, p2)
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            return self._do_set_mode(p1, p2)
        if c == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if not math.isfinite(p2):
                self.counters.bad_fields += 1
                return mavlink.MAV_RESULT_DENIED, []
            return (mavlink.MAV_RESULT_ACCEPTED if self._set_desired_speed(p2) else mavlink.MAV_RESULT_FAILED), []
        if c == mavlink.MAV_CMD_DO_REPOSITION:
            return self._do_reposition(cmd)
        if c == mavlink.MAV_CMD_DO_GRIPPER:
            return self._do_gripper(p2)
        if c == mavlink.MAV_CMD_MISSION_START:
            ok, out = self._set_mode(RoverMode.AUTO)
            return (mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED), out
        if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ok, out = self._set_mode(RoverMode.RTL)
            return (mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED), out
        if c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_message_interval(p1, p2), []
        if c == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            return self._get_message_interval(p1, channel, peer)
        if c == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(p1, channel)
        if c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return mavlink.MAV_RESULT_ACCEPTED, [Out(self._autopilot_version(), (self.sysid, self.compid), channel)]
        if c == mavlink.MAV_CMD_GET_HOME_POSITION:
            return mavlink.MAV_RESULT_ACCEPTED, [Out(self._home_position(), (self.sysid, self.compid), channel)]
        if c == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self._set_mission_current(p1), []
        return mavlink.MAV_RESULT_UNSUPPORTED, []

    def _arm_disarm(self, p1: float, p2: float) -> tuple[int, list[Out]]:
        if p1 == 1.0:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED, []
            if self.mode == RoverMode.RTL and p2 != ardupilot.FORCE_ARM_MAGIC:
                return mavlink.MAV_RESULT_FAILED, [self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")]
            self.armed = True
            return mavlink.MAV_RESULT_ACCEPTED, []
        if p1 == 0.0:
            self.armed = False
            return mavlink.MAV_RESULT_ACCEPTED, []
        self.counters.bad_fields += 1
        return mavlink.MAV_RESULT_UNSUPPORTED, []

    def _do_set_mode(self, base_mode: float, custom_mode: float) -> tuple[int, list[Out]]:
        if not (math.isfinite(base_mode) and math.isfinite(custom_mode)) or custom_mode < 0 or custom_mode > 2**32:
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED, []
        if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_DENIED, []  # _set_mode_common: only custom modes
        ok, out = self._set_mode(int(custom_mode))
        return (mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED), out

    def _do_reposition(self, cmd: _Command) -> tuple[int, list[Out]]:
        """GCS_MAVLINK_Rover::handle_command_int_do_reposition, step by step."""
        p1, p2 = cmd.params[0], cmd.params[1]
        change_mode = math.isfinite(p2) and int(p2) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if self.mode != RoverMode.GUIDED and not change_mode:
            return mavlink.MAV_RESULT_DENIED, []
        if not (math.isfinite(cmd.x) and math.isfinite(cmd.y)):
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED, []
        lat, lon = deg_from_degE7(cmd.x), deg_from_degE7(cmd.y)
        if not valid_lat_lon(lat, lon) or (cmd.x == 0 and cmd.y == 0):
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED, []
        if cmd.frame not in GLOBAL_FRAMES or not math.isfinite(cmd.z):
            return mavlink.MAV_RESULT_DENIED, []
        out: list[Out] = []
        if self.mode != RoverMode.GUIDED:
            ok, out = self._set_mode(RoverMode.GUIDED)
            if not ok:
                return mavlink.MAV_RESULT_FAILED, out
        if math.isfinite(p1) and p1 > 0 and not self._set_desired_speed(p1):
            return mavlink.MAV_RESULT_FAILED, out  # as ArduPilot: the speed is set before the target
        self._guided_wp(self.local(lat, lon))
        return mavlink.MAV_RESULT_ACCEPTED, out

    def _do_gripper(self, action: float) -> tuple[int, list[Out]]:
        if not math.isfinite(action):
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_FAILED, []
        if int(action) == mavlink.GRIPPER_ACTION_RELEASE:
            if self.rover.has_parcel:
                self._release_pending = True
            return mavlink.MAV_RESULT_ACCEPTED, [self._statustext(mavlink.MAV_SEVERITY_INFO, "Gripper Released")]
        if int(action) == mavlink.GRIPPER_ACTION_GRAB:
            return mavlink.MAV_RESULT_ACCEPTED, [self._statustext(mavlink.MAV_SEVERITY_INFO, "Gripper Grabbed")]
        return mavlink.MAV_RESULT_FAILED, []

    def _on_set_mode(self, msg, channel) -> list[Out]:
        """The SET_MODE message: answered, as ArduPilot does, with a COMMAND_ACK for 'command' 11."""
        result, out = self._do_set_mode(float(msg.base_mode), float(msg.custom_mode))
        ack = mavlink.MAVLink_command_ack_message(mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                                  msg.get_srcSystem(), msg.get_srcComponent())
        return [Out(ack, (self.sysid, self.compid), channel), *out]

    def _on_heartbeat(self, msg, channel) -> list[Out]:
        return []

    def _guided_wp(self, target: tuple[float, float], target_degE7: tuple[int, int] | None = None) -> None:
        self._guided = _Guided("wp", target, target_degE7, updated=self.now)

    def _guided_target(self, kind: str, position: tuple[float, float] | None, vn: float, ve: float,
                       position_degE7: tuple[int, int] | None = None) -> None:
        if kind == "position" and position is not None:
            self._guided_wp(position, position_degE7)
        elif kind == "velocity":
            speed = min(math.hypot(vn, ve), self.default_speed())
            self._guided = _Guided("heading", None, heading=math.atan2(ve, vn), speed=speed, updated=self.now)
        else:  # yaw / yaw-rate / velocity+yaw(-rate): turning on the spot or in arcs is beyond the kinematic model
            self.counters.ignored_target += 1

    def _target_kind(self, msg, frames) -> str | None:
        """Rover's gate for SET_POSITION_TARGET_*: GUIDED only, supported frames only, obeyed type masks only."""
        if self.mode != RoverMode.GUIDED:
            self.counters.ignored_not_guided += 1
            return None
        kind = ardupilot.guided_target_kind(msg.type_mask)
        if msg.coordinate_frame not in frames or kind == "none":
            self.counters.ignored_target += 1
            return None
        return kind

    def _on_position_target_global(self, msg, channel) -> list[Out]:
        kind = self._target_kind(msg, GLOBAL_FRAMES)
        if kind is None:
            return []
        position = None
        if kind == "position":
            position = self._global_target_point(msg)
            if position is None:
                return []
        if not (math.isfinite(msg.vx) and math.isfinite(msg.vy)):
            self.counters.bad_fields += 1
            return []
        self._guided_target(kind, position, msg.vx, msg.vy, (msg.lat_int, msg.lon_int))
        return []

    def _global_target_point(self, msg) -> tuple[float, float] | None:
        """The local point a SET_POSITION_TARGET_GLOBAL_INT names; None for a bad latitude or longitude (counted)."""
        lat, lon = deg_from_degE7(msg.lat_int), deg_from_degE7(msg.lon_int)
        if not valid_lat_lon(lat, lon):
            self.counters.bad_fields += 1
            return None
        return self.local(lat, lon)

    def _on_position_target_local(self, msg, channel) -> list[Out]:
        kind = self._target_kind(msg, _LOCAL_FRAMES)
        if kind is None:
            return []
        values = (msg.x, msg.y) if kind == "position" else (msg.vx, msg.vy)
        if not all(math.isfinite(v) for v in values):
            self.counters.bad_fields += 1
            return []
        rover, frame = self.rover, msg.coordinate_frame
        c, s = math.cos(rover.heading), math.sin(rover.heading)
        position = None
        if kind == "position":
            dx, dy = msg.x, msg.y
            if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
                dx, dy = c * msg.x - s * msg.y, s * msg.x + c * msg.y
            position = (dx, dy) if frame == mavlink.MAV_FRAME_LOCAL_NED else (rover.n + dx, rover.e + dy)
        vn, ve = msg.vx, msg.vy
        if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
            vn, ve = c * msg.vx - s * msg.vy, s * msg.vx + c * msg.vy
        self._guided_target(kind, position, vn, ve)
        return []

    def _guided_mission_item(self, msg, channel) -> list[Out]:
        """A MISSION_ITEM with current=2 is a GUIDED 'fly to' (MAVProxy's guided command); 3 changes altitude."""
        item = Item.from_int_msg(msg) if msg.get_type() == "MISSION_ITEM_INT" else Item.from_float_msg(msg)
        result = mavlink.MAV_MISSION_ACCEPTED
        if msg.current == 2:
            lat, lon = item.lat_lon_deg
            if not valid_lat_lon(lat, lon):
                self.counters.bad_fields += 1
                result = mavlink.MAV_MISSION_INVALID_PARAM5_X
            elif self.mode != RoverMode.GUIDED:
                self.counters.ignored_not_guided += 1
                result = mavlink.MAV_MISSION_ERROR
            else:
                self._guided_wp(self.local(lat, lon))
        ack = mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result, MISSION)
        return [Out(ack, (self.sysid, self.compid), channel)]
