"""Telemetry: the streams and their rates (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM, REQUEST_MESSAGE), and the
messages they carry, built from the engine's state.

A mixin of :class:`sim.autopilot.RoverAutopilot`.
"""

from __future__ import annotations

import math
from typing import Callable

from guardian.mavlink.units import cm_from_m, degE7_from_deg, geodetic_from_ned, heading_cdeg_from_rad, mm_from_m
from sim import ardupilot_rover as ardupilot  # the oracle's own copy of the firmware's numbers
from sim import drone as drone_msgs
from sim.ardupilot_rover import RoverMode
from sim.link import Out, mavlink
from sim.mission import MISSION
from sim.vehicles import wrap
from sim.autopilot.base import (
    AUTOPILOT_MODES,
    FIRMWARE_VERSION,
    MIN_INTERVAL_S,
    UINT16_MAX,
    DEFAULT_RATES_HZ,
    DATA_STREAMS,
    _SENSORS,
    _CAPABILITIES,
    _Stream,
)


class StreamScheduler:
    """The telemetry streams, their rates, and the messages they carry."""

    def _make_streams(self) -> dict[tuple[int, int], _Stream]:
        me, options = (self.sysid, self.compid), self.options
        builders: dict[int, Callable[[], object | None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._local_position,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: self._battery_status,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT: self._position_target,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
        }
        self._builders = builders | {mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version}
        streams = {}
        for msg_id, hz in DEFAULT_RATES_HZ.items():
            streamed = options.default_streams or msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT
            interval = 1.0 / hz if hz > 0 and streamed else 0.0
            streams[(self.sysid, msg_id)] = _Stream(interval, 0.0, builders[msg_id], me, interval)
        for drone_stream in drone_msgs.drone_streams(self):
            interval = 1.0 / drone_stream.hz if drone_stream.hz > 0 else 0.0
            streams[drone_stream.key] = _Stream(interval, 0.0, drone_stream.build, drone_stream.src, interval)
        return streams

    def obstacle_positions(self) -> list[tuple[float, float, float]]:
        """Where the rover's obstacle sensor sees the drones now (local NED)."""
        observation = self._observation if self.phase == "encounter" else None
        return drone_msgs.obstacle_positions(observation, self.drones, self.rover, self.config.sensing,
                                             self._sensor_rng)

    def _set_message_interval(self, msg_id: float, interval_us: float) -> int:
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)):
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED
        stream = self._streams.get((self.sysid, int(msg_id)))
        if stream is None:
            return mavlink.MAV_RESULT_FAILED  # "No ap_message for mavlink id"
        if interval_us == 0:
            interval = stream.default
        elif interval_us < 0:
            interval = 0.0  # -1: stop sending
        else:
            interval = min(60.0, max(MIN_INTERVAL_S, interval_us * 1e-6))
        self._set_interval(stream, interval)
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_interval(self, stream: _Stream, interval: float) -> None:
        if interval > 0 and (stream.interval <= 0 or stream.next_due > self.now + interval):
            stream.next_due = self.now + interval
        stream.interval = interval

    def _get_message_interval(self, msg_id: float, channel, peer) -> tuple[int, list[Out]]:
        if not (math.isfinite(msg_id) and 0 <= msg_id <= UINT16_MAX):  # MESSAGE_INTERVAL.message_id is a uint16
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED, []
        stream = self._streams.get((self.sysid, int(msg_id)))
        interval_us = 0 if stream is None else (int(stream.interval * 1e6) if stream.interval > 0 else -1)
        reply = Out(mavlink.MAVLink_message_interval_message(int(msg_id), interval_us), (self.sysid, self.compid), channel)
        return (mavlink.MAV_RESULT_FAILED if stream is None else mavlink.MAV_RESULT_ACCEPTED), [reply]

    def _request_message(self, msg_id: float, channel) -> tuple[int, list[Out]]:
        if not math.isfinite(msg_id):
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED, []
        build = self._builders.get(int(msg_id))
        if build is None:
            return mavlink.MAV_RESULT_FAILED, []
        message = build()  # None: nothing to report now (POSITION_TARGET_GLOBAL_INT with no destination)
        return mavlink.MAV_RESULT_ACCEPTED, [] if message is None else [Out(message, (self.sysid, self.compid), channel)]

    def _on_request_data_stream(self, msg, channel) -> list[Out]:
        groups = list(DATA_STREAMS) if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL else [msg.req_stream_id]
        rate = msg.req_message_rate if msg.start_stop else 0
        for group in groups:
            for msg_id in DATA_STREAMS.get(group, ()):
                self._set_interval(self._streams[(self.sysid, msg_id)], min(60.0, max(MIN_INTERVAL_S, 1.0 / rate)) if rate > 0 else 0.0)
        return []

    def _ms(self) -> int:
        return int(round(self.now * 1000.0)) & 0xFFFFFFFF

    def _heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode in AUTOPILOT_MODES:
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.mode == RoverMode.MANUAL:
            base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_STANDBY if self.mode == RoverMode.HOLD else mavlink.MAV_STATE_ACTIVE
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                 base, int(self.mode), status, 3)

    def _velocity(self) -> tuple[float, float]:
        rover = self.rover
        return rover.speed * math.cos(rover.heading), rover.speed * math.sin(rover.heading)

    def _global_position(self):
        rover = self.rover
        here = geodetic_from_ned(rover.n, rover.e, 0.0, self.home)
        vn, ve = self._velocity()
        return mavlink.MAVLink_global_position_int_message(
            self._ms(), degE7_from_deg(here.lat_deg), degE7_from_deg(here.lon_deg), mm_from_m(here.alt_m), 0,
            cm_from_m(vn), cm_from_m(ve), 0, heading_cdeg_from_rad(rover.heading))

    def _local_position(self):
        rover = self.rover
        vn, ve = self._velocity()
        return mavlink.MAVLink_local_position_ned_message(self._ms(), rover.n, rover.e, 0.0, vn, ve, 0.0)

    def _attitude(self):
        return mavlink.MAVLink_attitude_message(self._ms(), 0.0, 0.0, wrap(self.rover.heading), 0.0, 0.0, self._yaw_rate)

    def _battery_volts(self) -> float:
        return 14.0 + 2.8 * self._battery / 100.0  # a 4S LiPo, 16.8 V full

    def _sys_status(self):
        errors = min(65535, self.counters.bad_frames + self.counters.garbage)
        return mavlink.MAVLink_sys_status_message(
            _SENSORS, _SENSORS, _SENSORS, 200, int(self._battery_volts() * 1000), self._current_ca(),
            int(round(self._battery)), 0, errors, 0, 0, 0, 0)

    def _current_ca(self) -> int:
        return 500 if self.rover.speed > 0 else 100  # 5 A driving, 1 A idle (centiamps)

    def _battery_status(self):
        voltages = [int(self._battery_volts() * 1000)] + [65535] * 9
        return mavlink.MAVLink_battery_status_message(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, voltages, self._current_ca(),
            -1, -1, int(round(self._battery)), 0, mavlink.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)

    def _gps_raw(self):
        rover = self.rover
        here = geodetic_from_ned(rover.n, rover.e, 0.0, self.home)
        cog = heading_cdeg_from_rad(rover.heading) if rover.speed > 0 else 65535
        return mavlink.MAVLink_gps_raw_int_message(
            int(round(self.now * 1e6)), mavlink.GPS_FIX_TYPE_3D_FIX, degE7_from_deg(here.lat_deg), degE7_from_deg(here.lon_deg),
            mm_from_m(here.alt_m), 80, 120, cm_from_m(rover.speed), cog, 14, mm_from_m(here.alt_m), 300, 500, 100, 0, 0)

    def _home_position(self):
        home = self.home
        return mavlink.MAVLink_home_position_message(
            degE7_from_deg(home.lat_deg), degE7_from_deg(home.lon_deg), mm_from_m(home.alt_m), 0.0, 0.0, 0.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(round(self.now * 1e6)))

    def _mission_current(self):
        items = self.missions.items(MISSION)
        state = self._run.state if self.mission_present() else mavlink.MISSION_STATE_NO_MISSION
        return mavlink.MAVLink_mission_current_message(
            self._run.seq, len(items), state, 1 if self.mode == RoverMode.AUTO else 0)

    def _desired_location(self) -> tuple[int, int] | None:
        """Mode::get_desired_location: where the mode is driving to (degE7), or None (HOLD, MANUAL, no target)."""
        if self.mode == RoverMode.GUIDED and self._guided.submode == "wp" and self._guided.target is not None:
            if self._guided.target_degE7 is not None:
                return self._guided.target_degE7
            local = self._guided.target
        elif self.mode == RoverMode.AUTO and self._run.target is not None:
            local = self._run.target
        elif self.mode == RoverMode.RTL:
            local = (0.0, 0.0)
        else:
            return None
        place = geodetic_from_ned(local[0], local[1], 0.0, self.home)
        return degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg)

    def _position_target(self):
        target = self._desired_location()
        if target is None:
            return None
        # Rover's type mask: position only (velocity, acceleration, yaw and yaw rate ignored, top bits set).
        mask = ardupilot.POSITION_ONLY | 0xF000
        return mavlink.MAVLink_position_target_global_int_message(
            self._ms(), mavlink.MAV_FRAME_GLOBAL, mask, target[0], target[1], self.home.alt_m, 0, 0, 0, 0, 0, 0, 0, 0)

    def _vfr_hud(self):
        rover = self.rover
        return mavlink.MAVLink_vfr_hud_message(rover.speed, rover.speed, heading_cdeg_from_rad(rover.heading) // 100,
                                               50 if rover.speed > 0 else 0, self.home.alt_m, 0.0)

    def _autopilot_version(self):
        return mavlink.MAVLink_autopilot_version_message(
            _CAPABILITIES, FIRMWARE_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5741, 0x6775617264, [0] * 18)

    def _statustext(self, severity: int, text: str) -> Out:
        return Out(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]), (self.sysid, self.compid))
