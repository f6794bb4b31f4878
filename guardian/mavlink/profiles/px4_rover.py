"""PX4 rover: its mode numbers, and how guardian commands it.

- mode changes: MAV_CMD_DO_SET_MODE with param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
  (the only base-mode bit PX4 reads), param2 = main mode, param3 = sub mode
  (PX4 ``Commander.cpp``, ``case VEHICLE_CMD_DO_SET_MODE``; MAVSDK
  ``system_impl.cpp::make_command_px4_mode``). PX4 answers ACCEPTED (also for
  the mode it is already in) or TEMPORARILY_REJECTED when the mode cannot run
  now (Hold without a position estimate, Mission without a mission): a refusal,
  which falls back as ``on_failure`` says.
- flee / protean / refuge / evade (GoTo): Hold, then MAV_CMD_DO_REPOSITION as
  COMMAND_INT in MAV_FRAME_GLOBAL_INT, param1 = ground speed, param2 =
  MAV_DO_REPOSITION_FLAGS_CHANGE_MODE. PX4 acks a reposition without that flag
  UNSUPPORTED (PX4 PR #22100, 2023), and main since 2026-02 refuses any frame
  but GLOBAL_INT (PR #26408). The navigator copies the target into Hold's
  setpoint and the rover drives there *in Hold*, then stops within NAV_ACC_RAD
  (``navigator_main.cpp``, the DO_REPOSITION block). A new speed is a new
  reposition: DO_CHANGE_SPEED only applies to the next setpoint the navigator
  builds (``Navigator::set_cruising_speed``), not to a reposition under way.
- thanatosis (Hold): DO_SET_MODE Hold from any other mode; in Hold already (a
  rover driving to a reposition target still shows Hold) a reposition with
  lat/lon/alt/yaw all NaN, PX4's "pause": the target becomes where the rover
  is (``navigator_main.cpp``; QGroundControl issue #5707).
- hand-back: DO_SET_MODE to the mode taken over from. Mission resumes at the
  item it was heading for with DO_SET_MODE AUTO/MISSION; never MISSION_START,
  which restarts the mission at its first item and arms the vehicle
  (``Commander.cpp``). Back to Hold: the NaN reposition, since the mode is Hold
  already and a DO_SET_MODE Hold would not cancel the target.
- the target is confirmed by POSITION_TARGET_GLOBAL_INT (PX4 streams the
  navigator's current setpoint) while the autopilot shows Hold, as GUIDED's is
  on ArduPilot.
- the ``offboard`` option (``daemon.commands.px4.offboard``, off by default): GoTo
  behaviours switch to Offboard instead and stream SET_POSITION_TARGET_GLOBAL_INT
  (:mod:`guardian.mavlink.setpoint_stream`) for as long as guardian owns the
  mode. The first setpoint goes out before the DO_SET_MODE, as PX4 refuses
  Offboard without a recent one (``offboardCheck.cpp``); the stream stops on
  thanatosis, hand-back, a refused Offboard and anyone else's mode change. If
  it stops while PX4 is still in Offboard (guardian's process dies, the link
  drops), PX4 leaves Offboard after COM_OF_LOSS_T and takes COM_OBL_RC_ACT.
  A setpoint is position only with z given: PX4 reads a position only when x,
  y and z are all set (``mavlink_receiver.cpp``,
  ``handle_message_set_position_target_global_int``). It carries no speed: the
  rover's Offboard position control drives at its maximum (``RoverPositionSetpoint``
  cruising_speed defaults to it). Being streamed, a setpoint needs no echo: a
  lost one is replaced a period later.
- missions: PX4 numbers the mission's own items from 0 (home is not an item),
  which guardian's goal (the last waypoint) needs nothing for.
- ``RO_SPEED_LIM`` must be positive: the rover position controller fails its
  check without it and the auto modes (Hold, Mission, Return) do not drive
  (PX4 rover docs; the firmware default is -1).

Sources: PX4-Autopilot ``src/modules/commander/px4_custom_mode.h`` (the
custom_mode layout), ``Commander.cpp``, ``navigator/navigator_main.cpp``,
``mavlink/mavlink_receiver.cpp``, the rover modules (``rover_differential``,
``rover_ackermann``, ``rover_mecanum``); MAVLink common.xml. See docs/px4.md.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import GoTo, Vec2
from guardian.mavlink.commander import Commander, CommandingConfig, CommandRecord, Step
from guardian.mavlink.profiles import CommandProfile
from guardian.mavlink.setpoint_stream import SetpointStream
from guardian.mavlink.units import Geodetic, degE7_from_deg

MAIN_MODE_SHIFT = 16  # px4_custom_mode: bits 0-15 reserved, 16-23 main_mode, 24-31 sub_mode
SUB_MODE_SHIFT = 24


class MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE (px4_custom_mode.h)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO (px4_custom_mode.h); LOITER is what PX4's ground stations call Hold."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


def pack_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode for a main and sub mode: (main << 16) | (sub << 24)."""
    return (int(main) << MAIN_MODE_SHIFT) | (int(sub) << SUB_MODE_SHIFT)


def unpack_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) from HEARTBEAT.custom_mode."""
    return (custom_mode >> MAIN_MODE_SHIFT) & 0xFF, (custom_mode >> SUB_MODE_SHIFT) & 0xFF


class Px4Mode(IntEnum):
    """The PX4 rover modes guardian names, as HEARTBEAT.custom_mode values."""

    MANUAL = pack_custom_mode(MainMode.MANUAL)
    POSITION = pack_custom_mode(MainMode.POSCTL)
    ACRO = pack_custom_mode(MainMode.ACRO)
    OFFBOARD = pack_custom_mode(MainMode.OFFBOARD)
    STABILIZED = pack_custom_mode(MainMode.STABILIZED)
    HOLD = pack_custom_mode(MainMode.AUTO, AutoSubMode.LOITER)
    MISSION = pack_custom_mode(MainMode.AUTO, AutoSubMode.MISSION)
    RTL = pack_custom_mode(MainMode.AUTO, AutoSubMode.RTL)
    LAND = pack_custom_mode(MainMode.AUTO, AutoSubMode.LAND)


def mode_name(mode: int | None) -> str:
    try:
        return Px4Mode(mode).name
    except ValueError:
        if mode is None:
            return "mode None"
        main, sub = unpack_custom_mode(mode)
        return f"PX4 mode {main}/{sub}"


#: MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: PX4 acks a reposition without it UNSUPPORTED.
REPOSITION_CHANGE_MODE = 1
#: COMMAND_INT x / y for "not given" (PX4 mavlink_receiver.cpp reads INT32_MAX as NaN).
NOT_GIVEN_DEGE7 = 2**31 - 1
NAN = float("nan")
#: POSITION_TARGET_TYPEMASK for a position setpoint: velocity, acceleration, yaw and yaw rate ignored; x, y and z
#: used, since PX4 takes a position only with all three (common.xml bit values; 0x0DF8).
SETPOINT_POSITION_ONLY = (1 << 3) | (1 << 4) | (1 << 5) | (1 << 6) | (1 << 7) | (1 << 8) | (1 << 10) | (1 << 11)


#: COM_OBL_RC_ACT, what PX4 does when the offboard signal is lost (commander_params.c): 0 Position, 1 Altitude,
#: 2 Stabilized, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm.
OFFBOARD_LOSS_RETURN = 3


def com_of_loss_t_problem(value: float, setpoint_period_s: float) -> str | None:
    """COM_OF_LOSS_T against guardian's setpoint period: 0 never engages Offboard; under two periods, one lost
    setpoint trips the failsafe."""
    if value <= 0:
        return f"COM_OF_LOSS_T is {value:g}: PX4 never takes the offboard signal as present"
    if value < 2 * setpoint_period_s:
        return (f"COM_OF_LOSS_T is {value:g} s, under two of guardian's setpoint periods ({setpoint_period_s:g} s):"
                " one lost setpoint makes PX4 leave Offboard")
    return None


def com_obl_rc_act_problem(value: float) -> str | None:
    """Return (3) is the one offboard-loss action that drives: home, by its own path, whatever the threat. The
    manual ones (0-2, the default 0) need RC; without it PX4's failsafe framework falls through them to Hold
    (``failsafe/framework.cpp``), which, like Land, Hold, Terminate and Disarm, stops the rover."""
    action = int(value)
    if action == OFFBOARD_LOSS_RETURN:
        return ("COM_OBL_RC_ACT is 3 (Return mode): if guardian's Offboard setpoints stop, PX4 drives the rover"
                " home by itself, threat or not; 5 (Hold) stops it")
    return None


def offboard_parameters(setpoint_period_s: float) -> dict[str, Callable[[float], str | None]]:
    """The settings the offboard option depends on, read as well when it is on."""
    return {"COM_OF_LOSS_T": lambda value: com_of_loss_t_problem(value, setpoint_period_s),
            "COM_OBL_RC_ACT": com_obl_rc_act_problem}


def ro_speed_lim_problem(value: float) -> str | None:
    """RO_SPEED_LIM <= 0 (the firmware default is -1): Hold, Mission and Return do not drive."""
    if value > 0:
        return None
    return f"RO_SPEED_LIM is {value:g}: a PX4 rover does not drive in Hold, Mission or Return until it is > 0"


@dataclass
class Px4RoverCommander(Commander):
    """Intents to PX4 rover commands (Hold + DO_REPOSITION targets, the mode taken over from)."""

    HOLD_MODE: ClassVar[int] = Px4Mode.HOLD
    DRIVE_MODE: ClassVar[int] = Px4Mode.HOLD  # a reposition drives in Hold
    FEEDBACK_HINT: ClassVar[str] = "PX4: POSITION_TARGET_GLOBAL_INT is in the onboard MAVLink mode's streams"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.setpoints = SetpointStream(self.config.setpoint_period_s, self._setpoint)
        if self.config.offboard:
            self.DRIVE_MODE = Px4Mode.OFFBOARD  # the mode a drive is judged in (a refused or unapplied one is retried)

    def mode_name(self, mode: int | None) -> str:
        return mode_name(mode)

    def poll(self, now: float) -> None:
        super().poll(now)
        self.outgoing.extend(self.setpoints.due(now))

    def _released(self) -> None:
        self.setpoints.stop()

    def _goto(self, intent: GoTo, core_t: float, now: float) -> None:
        if self.config.offboard:
            self._goto_offboard(intent, core_t, now)
            return
        if self._mode_after_queue() != Px4Mode.HOLD:
            self._take_over()
            self._queue(self._set_mode(Px4Mode.HOLD), core_t, now)
            self.speed_set = self.target_set = None  # entering Hold drops any earlier target
        # One reposition carries target and speed; a new speed is a new reposition (see the module doc).
        if intent.target != self.target_set or intent.speed_mps != self.speed_set:
            step = self._reposition(intent.target, intent.speed_mps)
            if step is None:
                self.notices.append("no home position yet: cannot send a reposition target")
                return
            self._queue(step, core_t, now)
            self.target_set, self.speed_set = intent.target, intent.speed_mps

    def _goto_offboard(self, intent: GoTo, core_t: float, now: float) -> None:
        place = self.to_global(intent.target)
        if place is None:
            self.notices.append("no home position yet: cannot stream an Offboard setpoint")
            return
        target = degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg)
        if target != self.setpoints.target:
            # No ACK to wait for: the record says when the stream turned towards this target.
            label = f"SET_POSITION_TARGET stream {intent.target[0]:.2f},{intent.target[1]:.2f}"
            self.records.append(CommandRecord(label, now, core_t))
        # The setpoint first: PX4 refuses Offboard until one has arrived (offboardCheck.cpp).
        self.outgoing.extend(self.setpoints.aim(target, now))
        if self._mode_after_queue() != Px4Mode.OFFBOARD:
            self._take_over()
            self._queue(self._set_mode(Px4Mode.OFFBOARD), core_t, now)
        self.target_set, self.speed_set = intent.target, intent.speed_mps

    def _setpoint(self, target: tuple[int, int]):
        cfg = self.config
        # Altitude 0 above home: a rover drives on the ground it started from (and PX4 needs z given).
        return mavlink.MAVLink_set_position_target_global_int_message(
            0, cfg.target_system, cfg.target_component, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            SETPOINT_POSITION_ONLY, target[0], target[1], 0.0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _hold(self, core_t: float | None, now: float) -> None:
        self.setpoints.stop()  # from Offboard: the DO_SET_MODE Hold below ends it
        if self._mode_after_queue() == Px4Mode.HOLD:
            self._queue(self._stop_here(), core_t, now)  # Hold already, maybe driving to a target
        else:
            self._queue(self._set_mode(Px4Mode.HOLD), core_t, now)
        self.speed_set = self.target_set = None

    def _hand_back_steps(self, mode: int) -> list[Step]:
        if mode == Px4Mode.HOLD and self._mode_after_queue() == Px4Mode.HOLD:
            return [self._stop_here()]
        return [self._set_mode(mode)]

    def _set_mode(self, mode: int) -> Step:
        main, sub = unpack_custom_mode(int(mode))
        return self._command(f"DO_SET_MODE {mode_name(mode)}", mavlink.MAV_CMD_DO_SET_MODE,
                             mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(main), float(sub), mode=int(mode))

    def _command_int(self, label: str, command: int, params: tuple[float, float, float, float], x: int, y: int,
                     z: float) -> Step:
        cfg = self.config

        def build(_confirmation: int):  # COMMAND_INT has no confirmation field: a resend is the same message
            return mavlink.MAVLink_command_int_message(
                cfg.target_system, cfg.target_component, mavlink.MAV_FRAME_GLOBAL_INT, command, 0, 0,
                *params, x, y, z)

        return Step(label, build, command_id=command)

    def _reposition(self, target: Vec2, speed: float) -> Step | None:
        place = self.to_global(target)
        if place is None:
            return None
        lat, lon = degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg)
        # z NaN: keep the current altitude (a rover ignores it); yaw NaN: no change.
        step = self._command_int(f"DO_REPOSITION {target[0]:.2f},{target[1]:.2f} at {speed:g}",
                                 mavlink.MAV_CMD_DO_REPOSITION, (float(speed), REPOSITION_CHANGE_MODE, 0.0, NAN),
                                 lat, lon, NAN)
        step.target = (lat, lon)
        return step

    def _stop_here(self) -> Step:
        """The all-NaN reposition: PX4 makes the rover's own position Hold's target."""
        return self._command_int("DO_REPOSITION here", mavlink.MAV_CMD_DO_REPOSITION,
                                 (NAN, REPOSITION_CHANGE_MODE, NAN, NAN), NOT_GIVEN_DEGE7, NOT_GIVEN_DEGE7, NAN)

    def _change_speed(self, speed: float) -> Step:
        # Only reached for a speed step refused before its target arrived; PX4's speed rides in the reposition.
        raise AssertionError("the PX4 profile sends no DO_CHANGE_SPEED")


def _commander(config: CommandingConfig, to_global: Callable[[Vec2], Geodetic | None],
               rejected: Counter[str]) -> Px4RoverCommander:
    return Px4RoverCommander(config, to_global=to_global, rejected=rejected)


PROFILE = CommandProfile(
    name="PX4 rover",
    autopilot=mavlink.MAV_AUTOPILOT_PX4,
    # All three PX4 rover airframes (rc.rover_{differential,ackermann,mecanum}_defaults) set MAV_TYPE 10.
    vehicle_types=frozenset({mavlink.MAV_TYPE_GROUND_ROVER}),
    commander=_commander,
    mode_name=mode_name,
    rates_hint="check the port's MAVLink mode (MAV_n_MODE onboard) and MAV_n_RATE",
    parameters={"RO_SPEED_LIM": ro_speed_lim_problem},
    offboard_parameters=offboard_parameters,
    param_bytewise=True,  # PX4's integer parameters ride bytewise in param_value (AUTOPILOT_VERSION says so)
)


__all__ = ["PROFILE", "AutoSubMode", "MainMode", "Px4Mode", "Px4RoverCommander", "com_obl_rc_act_problem",
           "com_of_loss_t_problem", "mode_name", "offboard_parameters", "pack_custom_mode", "ro_speed_lim_problem",
           "unpack_custom_mode"]
