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

What it emulates, stated here from PX4's source (not from guardian, whose PX4
profile it checks):

- HEARTBEAT: autopilot 12 (MAV_AUTOPILOT_PX4), type 10 (GROUND_ROVER),
  custom_mode = main << 16 | sub << 24 (``px4_custom_mode.h``), base_mode
  CUSTOM_MODE_ENABLED | AUTO | GUIDED | STABILIZE in the auto modes, MANUAL_INPUT
  in Manual, SAFETY_ARMED when armed (``HEARTBEAT.hpp``, ``control_mode.cpp``).
  Boots in Hold; a mission that ends drops back to Hold.
- DO_SET_MODE: param1 bit 0 required, param2 main, param3 sub. ACCEPTED, also
  for the mode it is in already (Hold stays Hold: a reposition target under way
  is *not* cancelled, as on PX4); TEMPORARILY_REJECTED for a mode it cannot run
  (Mission without a mission, an unknown main or sub mode) (``Commander.cpp``).
- DO_REPOSITION: param2 must be exactly MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
  (else UNSUPPORTED, PX4 #22100); as COMMAND_INT only an absolute global
  frame, 5 or 0 (else COMMAND_UNSUPPORTED_MAV_FRAME, PX4 #26408); switches to Hold; when armed
  drives to x/y at param1 (<= 0 or NaN: RO_SPEED_LIM), clamped to RO_SPEED_LIM;
  lat/lon not given (INT32_MAX, or NaN in COMMAND_LONG) means "stop here";
  a NaN sent as an int (0x7ff80000) is DENIED (``navigator_main.cpp``,
  ``mavlink_receiver.cpp``).
- MISSION_START: Mission, and it arms (``Commander.cpp``).
- the mission holds only its own items, numbered from 0 (no home item).
- parameters: PX4's names (RO_SPEED_LIM, NAV_ACC_RAD, COM_OF_LOSS_T, ...), REAL32 ones only.
"""

from __future__ import annotations

import math

from guardian.mavlink.units import geodetic_from_ned
from sim.ardupilot_rover import RoverMode as Engine  # the engine's internal states, not PX4's numbers
from sim.autopilot import RoverAutopilot, _Command
from sim.link import Out, mavlink
from sim.mission import MISSION, RALLY, waypoint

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


def custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


class Px4RoverAutopilot(RoverAutopilot):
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
            "COM_OF_LOSS_T": 1.0,
        }  # REAL32 parameters only: PX4's integer ones (MAV_SYS_ID, NAV_RCL_ACT, ...) are sent bytewise, not emulated
        self._param_limits = {"RO_SPEED_LIM": (-1.0, 100.0), "NAV_ACC_RAD": (0.05, 200.0),
                              "COM_OF_LOSS_T": (0.0, 60.0)}
        self._read_only = set()

    def waypoint_radius(self) -> float:
        return self.params["NAV_ACC_RAD"]

    # ------------------------------------------------------------ what it reports

    def px4_mode(self) -> tuple[int, int]:
        """The PX4 (main, sub) mode the engine state shows as."""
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

    def default_speed(self, rtl: bool = False) -> float:
        """The world's cruise speed (as if the mission set it with a DO_CHANGE_SPEED item), clamped to RO_SPEED_LIM.

        A non-positive RO_SPEED_LIM stops the auto modes driving, as PX4's rover position control does."""
        cruise = self.config.rover.cruise_speed_mps
        limit = self.params.get("RO_SPEED_LIM")
        if limit is None:  # the engine's own set-up, before this personality's parameters exist
            return cruise
        return min(cruise, limit) if limit > 0 else 0.0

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
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, []  # base-mode decoding is not emulated
        main, sub = int(main), int(sub)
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
        self.speed = min(speed, limit) if math.isfinite(speed) and speed > 0 else self.default_speed()
        lat, lon = cmd.x / 1e7, cmd.y / 1e7
        self._guided_wp(self.local(lat, lon), (int(cmd.x), int(cmd.y)) if cmd.is_int else None)
        return mavlink.MAV_RESULT_ACCEPTED, out


__all__ = ["Px4RoverAutopilot", "custom_mode"]
