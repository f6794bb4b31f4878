"""A PX4 rover personality over the simulator's rover engine (sans-I/O): ``guardian sim --firmware px4``.

The engine (sim/autopilot.py) drives the rover in a few internal states,
named after ArduPilot Rover's modes: HOLD (stopped), GUIDED (to a target),
AUTO (the mission), RTL, MANUAL. This module answers MAVLink as a PX4 rover
does and maps PX4's modes onto those states:

| PX4 mode (main/sub) | engine state |
|---|---|
| Hold (4/3), stopped | HOLD |
| Hold (4/3), driving to a DO_REPOSITION target | GUIDED, one waypoint |
| Mission (4/4, or 4/0) | AUTO |
| Return (4/5) | RTL |
| Manual (1/0) | MANUAL |
| Offboard (6/0) | GUIDED, to the last setpoint (sim/px4_offboard.py) |

What it emulates, stated here from PX4's source (not from guardian, whose PX4
profile it checks):

- HEARTBEAT: autopilot 12 (MAV_AUTOPILOT_PX4), type 10 (GROUND_ROVER),
  custom_mode = main << 16 | sub << 24 (``px4_custom_mode.h``), base_mode
  CUSTOM_MODE_ENABLED | AUTO | GUIDED | STABILIZE in the auto modes, MANUAL_INPUT
  in Manual, SAFETY_ARMED when armed (``HEARTBEAT.hpp``, ``control_mode.cpp``).
  Boots in Hold; a mission that ends drops back to Hold.
- DO_SET_MODE with the custom-mode flag (param1 bit 0): param2 main, param3 sub.
  ACCEPTED, also for the mode it is in already (Hold stays Hold: a reposition
  target under way is *not* cancelled, as on PX4); TEMPORARILY_REJECTED for a
  mode it cannot run (Mission without a mission, Offboard without a recent
  setpoint, an unknown main or sub mode) (``Commander.cpp``). Without the flag
  PX4 reads the base mode alone: AUTO_ENABLED is Mission; MANUAL_INPUT_ENABLED
  is Position with GUIDED_ENABLED, Stabilized with STABILIZE_ENABLED, else
  Manual; neither changes nothing and is ACCEPTED (``Commander.cpp``, "use
  base mode"). Position and Stabilized need RC, which this rover has not:
  TEMPORARILY_REJECTED.
- Offboard: sim/px4_offboard.py (setpoints, COM_OF_LOSS_T, COM_OBL_RC_ACT).
- NAV_RETURN_TO_LAUNCH: Return, driving home.
- DO_REPOSITION: param2 must be exactly MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
  (else UNSUPPORTED, PX4 #22100); as COMMAND_INT only an absolute global
  frame, 5 or 0 (else COMMAND_UNSUPPORTED_MAV_FRAME, PX4 #26408); switches to Hold; when armed
  drives to x/y at param1 (<= 0 or NaN: RO_SPEED_LIM), clamped to RO_SPEED_LIM;
  lat/lon not given (INT32_MAX, or NaN in COMMAND_LONG) means "stop here";
  a NaN sent as an int (0x7ff80000) is DENIED (``navigator_main.cpp``,
  ``mavlink_receiver.cpp``).
- MISSION_START: Mission, and it arms (``Commander.cpp``).
- the mission holds only its own items, numbered from 0 (no home item).
- parameters: PX4's names and types (RO_SPEED_LIM, NAV_ACC_RAD, COM_OF_LOSS_T as
  REAL32; COM_OBL_RC_ACT, MAV_SYS_ID as INT32), integers sent bytewise: the
  int32's own bytes in param_value (PX4's ``mavlink_parameters.cpp``).
- AUTOPILOT_VERSION (to REQUEST_MESSAGE and REQUEST_AUTOPILOT_CAPABILITIES)
  with the capabilities ``Mavlink::send_autopilot_capabilities`` sets
  (``mavlink_main.cpp``): MISSION_FLOAT, MISSION_INT, PARAM_FLOAT,
  COMMAND_INT, PARAM_ENCODE_BYTEWISE, FTP, SET_ATTITUDE_TARGET,
  SET_POSITION_TARGET_LOCAL_NED, SET_ACTUATOR_TARGET, FLIGHT_TERMINATION,
  MAVLINK2, MISSION_FENCE, MISSION_RALLY. PX4 does not set
  SET_POSITION_TARGET_GLOBAL_INT although it takes the message, so neither
  does this personality.
- EXTENDED_SYS_STATE at 1 Hz: on the ground, no VTOL state (PX4's
  ``EXTENDED_SYS_STATE.hpp``).
"""

from __future__ import annotations

import math

from guardian.mavlink.units import geodetic_from_ned
from sim.ardupilot_rover import RoverMode as Engine  # the engine's internal states, not PX4's numbers
from sim.autopilot import RoverAutopilot, _Command
from sim.autopilot.base import _Stream
from sim.link import Out, mavlink
from sim.mission import MISSION, RALLY, waypoint
from sim.px4_offboard import Px4Offboard

PX4_AUTOPILOT, GROUND_ROVER = 12, 10
MAIN_MANUAL, MAIN_POSCTL, MAIN_AUTO, MAIN_OFFBOARD = 1, 3, 4, 6
SUB_LOITER, SUB_MISSION, SUB_RTL = 3, 4, 5
CHANGE_MODE = 1  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
NOT_GIVEN = 2**31 - 1  # COMMAND_INT x / y: INT32_MAX means NaN
NAN_AS_INT = 0x7FF80000
MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME = 9
#: COMMAND_INT frames taken for DO_REPOSITION: MAV_FRAME_GLOBAL_INT (5), and MAV_FRAME_GLOBAL (0), which MAVLink
#: now names in its place for COMMAND_INT and which MAVSDK 4.1.0's goto_location sends (seen in a run).
ABSOLUTE_GLOBAL_FRAMES = (0, 5)
AUTO_FLAGS = 4 | 8 | 16  # MAV_MODE_FLAG_AUTO_ENABLED | GUIDED_ENABLED | STABILIZE_ENABLED
# MAV_MODE_FLAG bits DO_SET_MODE's base mode is read by without the custom-mode flag.
MANUAL_INPUT, STABILIZE, GUIDED, AUTO = 64, 16, 8, 4
#: Mavlink::send_autopilot_capabilities (mavlink_main.cpp), flag by flag (MAV_PROTOCOL_CAPABILITY, common.xml).
PX4_CAPABILITIES = 0
for _flag in ("MISSION_FLOAT", "MISSION_INT", "PARAM_FLOAT", "COMMAND_INT", "PARAM_ENCODE_BYTEWISE", "FTP",
              "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED",
              "RESERVED3",  # SET_ACTUATOR_TARGET, which PX4 still sets; common.xml has since reserved the bit
              "FLIGHT_TERMINATION", "MAVLINK2", "MISSION_FENCE", "MISSION_RALLY"):
    PX4_CAPABILITIES |= getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{_flag}")
#: PX4 v1.16.0, an official release (flight_sw_version: major, minor, patch, FIRMWARE_VERSION_TYPE_OFFICIAL 255).
PX4_VERSION = (1 << 24) | (16 << 16) | (0 << 8) | 255
INT32 = 6  # MAV_PARAM_TYPE_INT32


def custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


class Px4RoverAutopilot(Px4Offboard, RoverAutopilot):
    """System 1 as a PX4 rover, the drones beside it as on the ArduPilot personality."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        rover = self.config.rover
        self.params = {
            "RO_SPEED_LIM": rover.max_speed_mps,
            "NAV_ACC_RAD": rover.arrive_radius_m,
            "MPC_XY_CRUISE": rover.cruise_speed_mps,
            "MIS_TAKEOFF_ALT": 2.5,
            "RTL_RETURN_ALT": 30.0,
            "COM_OF_LOSS_T": 1.0,  # commander_params.c defaults
            "COM_OBL_RC_ACT": 0,
            "MAV_SYS_ID": self.sysid,
        }
        self._param_types = {"COM_OBL_RC_ACT": INT32, "MAV_SYS_ID": INT32}
        self._param_bytewise = True
        self._param_limits = {"RO_SPEED_LIM": (-1.0, 100.0), "NAV_ACC_RAD": (0.05, 200.0),
                              "COM_OF_LOSS_T": (0.0, 60.0), "COM_OBL_RC_ACT": (0, 7)}
        self._read_only = {"MAV_SYS_ID"}  # takes effect only after a reboot, which the simulator never does
        self._builders[mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE] = self._extended_sys_state
        interval = 1.0 if self.options.default_streams else 0.0
        self._streams[(self.sysid, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)] = _Stream(
            interval, 0.0, self._extended_sys_state, (self.sysid, self.compid), 1.0)

    def waypoint_radius(self) -> float:
        return self.params["NAV_ACC_RAD"]

    # ------------------------------------------------------------ what it reports

    def px4_mode(self) -> tuple[int, int]:
        """The PX4 (main, sub) mode the engine state shows as."""
        if self.offboard:
            return MAIN_OFFBOARD, 0
        if self.mode == Engine.AUTO:
            return MAIN_AUTO, SUB_MISSION
        if self.mode == Engine.RTL:
            return MAIN_AUTO, SUB_RTL
        if self.mode == Engine.MANUAL:
            return MAIN_MANUAL, 0
        return MAIN_AUTO, SUB_LOITER  # HOLD, and GUIDED (a reposition driving in Hold)

    def _heartbeat(self):
        main, sub = self.px4_mode()
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED if main == MAIN_MANUAL else AUTO_FLAGS
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return mavlink.MAVLink_heartbeat_message(GROUND_ROVER, PX4_AUTOPILOT, base, custom_mode(main, sub), status, 3)

    def _autopilot_version(self):
        return mavlink.MAVLink_autopilot_version_message(
            PX4_CAPABILITIES, PX4_VERSION, PX4_VERSION, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5058345349, [0] * 18)

    def _extended_sys_state(self):
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED,
                                                          mavlink.MAV_LANDED_STATE_ON_GROUND)

    def _set_mode(self, mode: int) -> tuple[bool, list[Out]]:
        self.offboard = False  # every engine state change leaves Offboard; entering it sets this after
        return super()._set_mode(mode)

    def _step(self, out: list[Out]) -> None:
        super()._step(out)
        out.extend(self._check_offboard_signal())

    def default_speed(self, rtl: bool = False) -> float:
        """The mission's speed: the world's cruise speed (as if the delivery mission set it with a
        DO_CHANGE_SPEED item), clamped to RO_SPEED_LIM; Return's: RO_SPEED_LIM itself.

        PX4's navigator gives a rover no cruising speed of its own outside a mission's speed item
        (``Navigator::get_cruising_speed`` is -1), and the rover's auto mode then drives at
        RO_SPEED_LIM (``DifferentialAutoMode.cpp``). A non-positive RO_SPEED_LIM stops the auto
        modes driving, as PX4's rover position control does."""
        cruise = self.config.rover.cruise_speed_mps
        limit = self.params.get("RO_SPEED_LIM")
        if limit is None:  # the engine's own set-up, before this personality's parameters exist
            return cruise
        if limit <= 0:
            return 0.0
        return limit if rtl else min(cruise, limit)

    def _preload_missions(self) -> None:
        """PX4's layout: the mission's own items from 0 (home is not an item), the hideaway as a rally point."""
        goal = self._geodetic(self.scenario.goal)
        refuge = self._geodetic(self.scenario.refuge)
        self.missions.set_items(MISSION, [waypoint(0, goal.lat_deg, goal.lon_deg, 0.0)])
        self.missions.set_items(RALLY, [
            waypoint(0, refuge.lat_deg, refuge.lon_deg, 0.0, mission_type=RALLY, command=mavlink.MAV_CMD_NAV_RALLY_POINT),
        ])

    def _geodetic(self, north_east):
        return geodetic_from_ned(north_east[0], north_east[1], 0.0, self.home)

    # ------------------------------------------------------------ commands

    def _command(self, cmd: _Command, channel, peer) -> tuple[int, list[Out]]:
        c, (p1, p2, p3, _p4) = cmd.command, cmd.params
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            return self._px4_set_mode(p1, p2, p3)
        if c == mavlink.MAV_CMD_DO_REPOSITION:
            return self._px4_reposition(cmd)
        if c == mavlink.MAV_CMD_MISSION_START:
            if not self.mission_present():
                return mavlink.MAV_RESULT_DENIED, []
            self.armed = True  # PX4's MISSION_START arms, and restarts at the item param1 names
            return self._engine(Engine.AUTO)
        if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._engine(Engine.RTL)
        if c == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(p2) and p2 > 0:
                self.speed = min(p2, max(0.0, self.params["RO_SPEED_LIM"]))
            return mavlink.MAV_RESULT_ACCEPTED, []  # the navigator always accepts it
        return super()._command(cmd, channel, peer)

    def _px4_set_mode(self, base_mode: float, main: float, sub: float) -> tuple[int, list[Out]]:
        if not all(math.isfinite(v) for v in (base_mode, main, sub)):
            self.counters.bad_fields += 1
            return mavlink.MAV_RESULT_DENIED, []
        if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._px4_base_mode(int(base_mode))
        main, sub = int(main), int(sub)
        if main == MAIN_OFFBOARD:
            return self._enter_offboard()
        if (main, sub) == (MAIN_AUTO, SUB_LOITER):
            if self.px4_mode() == (MAIN_AUTO, SUB_LOITER):
                return mavlink.MAV_RESULT_ACCEPTED, []  # Hold already: a reposition under way goes on
            return self._engine(Engine.HOLD)
        if main == MAIN_AUTO and sub in (0, SUB_MISSION):
            if not self.mission_present():
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, [
                    self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Mode not available: no valid mission")]
            return self._engine(Engine.AUTO)
        if (main, sub) == (MAIN_AUTO, SUB_RTL):
            return self._engine(Engine.RTL)
        if main == MAIN_MANUAL:
            return self._engine(Engine.MANUAL)
        return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, []  # a mode this personality does not run

    def _px4_base_mode(self, base_mode: int) -> tuple[int, list[Out]]:
        """DO_SET_MODE without the custom-mode flag: the mode PX4 reads from the base mode's flags."""
        if base_mode & AUTO:
            return self._px4_set_mode(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAIN_AUTO, SUB_MISSION)
        if base_mode & MANUAL_INPUT:
            if base_mode & (GUIDED | STABILIZE):
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, []  # Position / Stabilized: no RC here
            return self._engine(Engine.MANUAL)
        return mavlink.MAV_RESULT_ACCEPTED, []  # no mode named: nothing changes

    def _engine(self, state: int) -> tuple[int, list[Out]]:
        ok, out = self._set_mode(state)
        return (mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_TEMPORARILY_REJECTED), out

    def _px4_reposition(self, cmd: _Command) -> tuple[int, list[Out]]:
        speed, flags = cmd.params[0], cmd.params[1]
        if not math.isfinite(flags) or int(flags) != CHANGE_MODE:
            return mavlink.MAV_RESULT_UNSUPPORTED, []
        if cmd.is_int and cmd.frame not in ABSOLUTE_GLOBAL_FRAMES:
            return MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME, []
        if cmd.is_int and (cmd.x, cmd.y) == (NAN_AS_INT, NAN_AS_INT):
            return mavlink.MAV_RESULT_DENIED, []
        given = math.isfinite(cmd.x) and math.isfinite(cmd.y) and not (cmd.is_int and NOT_GIVEN in (cmd.x, cmd.y))
        out: list[Out] = []
        if not given or not self.armed:
            # "Pause": the target becomes where the rover is; disarmed, the navigator ignores the target.
            if self.mode != Engine.HOLD:
                _, out = self._set_mode(Engine.HOLD)
            return mavlink.MAV_RESULT_ACCEPTED, out
        if self.mode != Engine.GUIDED:
            _, out = self._set_mode(Engine.GUIDED)
        limit = max(0.0, self.params["RO_SPEED_LIM"])  # the rover clamps every speed to [0, RO_SPEED_LIM]
        # No speed (MAVSDK's goto_location leaves param1 unset): the navigator's cruising speed is -1
        # for a rover, so it drives at RO_SPEED_LIM (navigator_main.cpp, DO_REPOSITION).
        self.speed = min(speed, limit) if math.isfinite(speed) and speed > 0 else limit
        lat, lon = cmd.x / 1e7, cmd.y / 1e7
        self._guided_wp(self.local(lat, lon), (int(cmd.x), int(cmd.y)) if cmd.is_int else None)
        return mavlink.MAV_RESULT_ACCEPTED, out


__all__ = ["Px4RoverAutopilot", "custom_mode"]
