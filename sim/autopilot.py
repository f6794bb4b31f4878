"""An ArduPilot-Rover-like autopilot over the simulated world, and the drones beside it (sans-I/O).

``RoverAutopilot.handle(message, now, channel)`` takes one decoded MAVLink
message (a pymavlink message object, or a :class:`sim.link.LinkError` for what
could not be decoded) and returns the messages to send; ``advance_to(now)``
moves simulated time on: it steps the world every ``dt`` and emits the
telemetry streams that fall due. Time is always an argument; nothing here
reads a clock or does any I/O. The endpoint (``sim/endpoint.py``) is the
only shell around it.

What it emulates (ArduPilot Rover 4.x, from ``Rover/GCS_Mavlink.cpp``,
``Rover/mode*.cpp`` and ``libraries/GCS_MAVLink/GCS_Common.cpp``):

- system 1 component 1, HEARTBEAT with MAV_TYPE_GROUND_ROVER,
  MAV_AUTOPILOT_ARDUPILOTMEGA, the custom-mode flag and the Rover mode number;
- default streams (no request needed; ``default_streams=False``: HEARTBEAT
  only, as a port with SRn_* = 0) and SET_MESSAGE_INTERVAL /
  REQUEST_DATA_STREAM / REQUEST_MESSAGE;
- COMMAND_LONG and COMMAND_INT, each answered with one COMMAND_ACK carrying
  the result ArduPilot gives (ACCEPTED, DENIED, FAILED, UNSUPPORTED);
- modes MANUAL, HOLD, AUTO, RTL, GUIDED with Rover's entry rules (AUTO needs a
  mission; entering AUTO or GUIDED resets the speed to WP_SPEED; RTL is not
  armable) and position targets obeyed only in GUIDED with Rover's type-mask
  rules;
- the mission protocol for missions, fences and rally points;
- parameters CRUISE_SPEED, WP_SPEED, WP_RADIUS, RTL_SPEED, GUID_TIMEOUT,
  SYSID_THISMAV; a MAVFTP open answered with a NAK so ground stations fall
  back to the parameter protocol at once.

Each drone of the world is a system of its own (2, 3, ...; sim/drone.py says
what it sends and when).

The world runs in three phases. Before the encounter the rover can be driven
(the drones wait where the scenario put them); the encounter starts the first
time the rover is armed in AUTO (``autostart`` does that at t = 0, as in the
paper), from wherever the rover then is; when it ends (goal, capture or time
limit) the rover is put in HOLD, the drones land, and the autopilot keeps
answering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from guardian.mavlink.units import (
    Geodetic,
    cm_from_m,
    deg_from_degE7,
    degE7_from_deg,
    geodetic_from_ned,
    heading_cdeg_from_rad,
    mm_from_m,
    ned_from_geodetic,
    valid_lat_lon,
)
from sim import ardupilot_rover as ardupilot  # the oracle's own copy of the firmware's numbers
from sim import drone as drone_msgs
from sim.ardupilot_rover import RoverMode
from sim.link import SIGNING_REFUSALS, LinkError, Out, mavlink
from sim.mission import GLOBAL_FRAMES, MISSION, RALLY, Item, MissionProtocol, waypoint
from sim.scenarios import Scenario
from sim.vehicles import DroneState, RoverControl, RoverState, step_rover, wrap
from sim.world import Observation, World, WorldState

#: ArduPilot SITL's default home (CMAC, Canberra): lat, lon (deg), altitude AMSL (m).
SITL_HOME = Geodetic(-35.363261, 149.165230, 584.0)

SUPPORTED_MODES = (RoverMode.MANUAL, RoverMode.HOLD, RoverMode.AUTO, RoverMode.RTL, RoverMode.GUIDED)
AUTOPILOT_MODES = (RoverMode.AUTO, RoverMode.RTL, RoverMode.GUIDED)  # MAV_MODE_FLAG_GUIDED_ENABLED
FIRMWARE_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL  # Rover 4.5.7
SPEED_MIN = 0.05  # AR_WPNAV_SPEED_MIN: DO_CHANGE_SPEED below this fails
MIN_INTERVAL_S = 0.02  # the fastest any stream goes (50 Hz)
UINT16_MAX = 0xFFFF
GOAL_SNAP_M = 0.02  # degE7 quantisation is under 1.2 cm anywhere; see _nav_point
SIGNING_REPORT_S = 1.0  # at most one signing STATUSTEXT per simulated second

#: Telemetry sent without being asked (Hz), as ArduPilot's SRx_* stream defaults do.
DEFAULT_RATES_HZ: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 2.0,
    # Sent only while the mode has a destination (GUIDED with a target, AUTO, RTL), as Rover's
    # GCS_MAVLINK_Rover::send_position_target_global_int; in the extended-status stream, like SYS_STATUS.
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT: 2.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 0.0,
}
#: REQUEST_DATA_STREAM groups (MAV_DATA_STREAM) -> the messages ArduPilot puts in them.
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
        mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT),
    mavlink.MAV_DATA_STREAM_POSITION: (
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA2: (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,),
}

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
_NAV_COMMANDS = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME,
                 mavlink.MAV_CMD_NAV_LOITER_TURNS)
_LOCATION_COMMANDS = frozenset({mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_DO_SET_HOME,
                                mavlink.MAV_CMD_DO_SET_ROI, mavlink.MAV_CMD_DO_SET_ROI_LOCATION})
_LOCAL_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                 mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
_MODE_NUMBERS = frozenset(int(m) for m in RoverMode)
_FTP_NAK, _FTP_ACK = 129, 128
_FTP_ERR_FILE_NOT_FOUND, _FTP_ERR_INVALID_SESSION = 10, 4


@dataclass(frozen=True)
class SimOptions:
    home: Geodetic = SITL_HOME
    autostart: bool = False  # armed and in AUTO at t = 0, as in the paper
    drone_position: bool = True  # each drone's own GLOBAL_POSITION_INT (systems 2, 3, ...)
    remote_id: bool = False  # the drones broadcast OPEN_DRONE_ID_BASIC_ID / _LOCATION
    obstacle: bool = False  # the rover's sensor reports the drones as OBSTACLE_DISTANCE_3D
    drone_position_hz: float = 10.0
    # Stream DEFAULT_RATES_HZ without being asked; off: HEARTBEAT only until a client asks,
    # as an ArduPilot port whose SRn_* rates are 0 (often a companion computer's).
    default_streams: bool = True
    remote_id_hz: float = 1.0
    obstacle_hz: float = 10.0


@dataclass(frozen=True)
class _Command:
    """COMMAND_LONG and COMMAND_INT in one shape (x, y in degE7 for location commands)."""

    command: int
    params: tuple[float, float, float, float]
    x: float
    y: float
    z: float
    frame: int
    is_int: bool


@dataclass
class _Stream:
    interval: float  # seconds; 0 = off
    next_due: float = 0.0
    build: Callable[[], object | list | None] = lambda: None  # a list: several messages at once
    src: tuple[int, int] = (1, 1)
    default: float = 0.0


@dataclass
class _Guided:
    submode: str = "stop"  # stop | wp | heading
    target: tuple[float, float] | None = None
    target_degE7: tuple[int, int] | None = None  # the target as sent, when sent as lat/lon (Rover keeps the Location)
    heading: float = 0.0
    speed: float = 0.0
    updated: float = 0.0


@dataclass
class _MissionRun:
    seq: int = 0
    state: int = mavlink.MISSION_STATE_NOT_STARTED
    target: tuple[float, float] | None = None
    revision: int = -1


@dataclass
class Counters:
    """What the autopilot saw that it could not or would not use; every refusal is counted."""

    rx_messages: int = 0
    garbage: int = 0  # runs of bytes that are not MAVLink
    bad_frames: int = 0  # corrupted or truncated frames (bad CRC or length)
    unknown_msg_ids: int = 0
    unsigned_rejected: int = 0
    bad_signature: int = 0
    not_for_us: int = 0  # addressed to another system or component
    ignored: int = 0  # decoded fine, nothing to do with it
    bad_fields: int = 0  # NaN / out-of-range values (lat/lon, mode numbers, speeds...)
    ignored_not_guided: int = 0  # position targets outside GUIDED
    ignored_target: int = 0  # position targets with a frame or type mask GUIDED does not obey
    commands: int = 0
    ack: dict[str, int] = field(default_factory=dict)  # COMMAND_ACK results sent, by name

    def as_dict(self) -> dict:
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.__dict__.items()}


class RoverAutopilot:
    """System 1 (the rover's autopilot) and systems 2, 3, ... (the drones) over one world."""

    sysid, compid = 1, 1

    def __init__(self, world: World, scenario: Scenario, rng: np.random.Generator, options: SimOptions = SimOptions()):
        self.world = world
        self.config = world.config
        self.scenario = scenario
        self.rng = rng
        # Sensor readings outside the encounter draw from their own stream, so they never
        # shift the world's random sequence (an autostarted encounter replays the campaign's).
        self._sensor_rng = rng.spawn(1)[0]
        self.options = options
        self.home = options.home
        self.dt = self.config.dt_s
        self.now = 0.0
        self._steps = 0
        self.counters = Counters()

        self.phase = "pre"  # pre | encounter | post
        self.encounter_start: float | None = None
        self.outcome: dict | None = None
        self._state: WorldState | None = None
        self._observation: Observation | None = None
        self._free = RoverState(scenario.rover[0], scenario.rover[1], scenario.rover_heading_rad)
        self._free_parcel: tuple[float, float] | None = None
        self._landed_drones: tuple[DroneState, ...] = ()
        self._prev_heading = scenario.rover_heading_rad
        self._yaw_rate = 0.0
        self._battery = 100.0

        rover = self.config.rover
        self.params: dict[str, float] = {
            "CRUISE_SPEED": rover.cruise_speed_mps,
            "WP_SPEED": rover.cruise_speed_mps,
            "WP_RADIUS": rover.arrive_radius_m,
            "RTL_SPEED": 0.0,
            "GUID_TIMEOUT": 3.0,
            "SYSID_THISMAV": float(self.sysid),
        }
        self._param_limits = {"CRUISE_SPEED": (0.0, 100.0), "WP_SPEED": (0.0, 100.0), "WP_RADIUS": (0.0, 1000.0),
                              "RTL_SPEED": (0.0, 100.0), "GUID_TIMEOUT": (0.1, 5.0)}
        self._read_only = {"SYSID_THISMAV"}

        self.armed = False
        self.mode = RoverMode.HOLD
        self.speed = self.default_speed()
        self._guided = _Guided()
        self._run = _MissionRun()
        self._release_pending = False
        self._last_signing_report = -math.inf
        self.missions = MissionProtocol(self.sysid, self.compid)
        self._preload_missions()
        self._streams = self._make_streams()
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_MODE": self._on_set_mode,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_position_target_global,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target_local,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
        }
        for name in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                     "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK"):
            self._handlers[name] = self._on_mission
        if options.autostart:
            self.armed = True
            self._set_mode(RoverMode.AUTO)

    # ================================================================ public

    def advance_to(self, now: float) -> list[Out]:
        """Run the world and the streams up to simulated time ``now`` (seconds since boot)."""
        out: list[Out] = []
        streams = self._streams.values()
        while True:
            t_step = (self._steps + 1) * self.dt
            t_stream = min((s.next_due for s in streams if s.interval > 0), default=math.inf)
            t = min(t_step, t_stream)
            if t > now + 1e-9:
                break
            self.now = max(self.now, t)
            if t_step <= t + 1e-12:
                self._steps += 1
                self._step(out)
            for stream in streams:
                if stream.interval > 0 and stream.next_due <= self.now + 1e-9:
                    built = stream.build()
                    out.extend(Out(msg, stream.src) for msg in (built if isinstance(built, list) else [built])
                               if msg is not None)
                    stream.next_due += stream.interval
                    if stream.next_due <= self.now:  # fell behind (rate raised): do not burst
                        stream.next_due = self.now + stream.interval
        self.now = max(self.now, now)
        out.extend(self.missions.poll(self.now))
        return out

    def next_event(self) -> float:
        """The simulated time at which ``advance_to`` next has something to do (a world step or a stream)."""
        t_stream = min((s.next_due for s in self._streams.values() if s.interval > 0), default=math.inf)
        return min((self._steps + 1) * self.dt, t_stream)

    def handle(self, item, now: float, channel: int | None = None) -> list[Out]:
        """One decoded message (or link error) received on ``channel`` at simulated time ``now``."""
        out = self.advance_to(now)
        if isinstance(item, LinkError):
            out.extend(self._on_link_error(item))
            return out
        self.counters.rx_messages += 1
        target = getattr(item, "target_system", None)
        if target is not None and target not in (0, self.sysid):
            self.counters.not_for_us += 1
            return out
        handler = self._handlers.get(item.get_type())
        if handler is None:
            self.counters.ignored += 1
            return out
        out.extend(handler(item, channel))
        return out

    def greeting(self) -> list[Out]:
        """What a new channel gets first: the rover's HEARTBEAT, so clients find the autopilot before the drone."""
        return [Out(self._heartbeat(), (self.sysid, self.compid))]

    @property
    def rover(self) -> RoverState:
        return self._state.rover if self._state is not None and self.phase == "encounter" else self._free

    @property
    def drones(self) -> tuple[DroneState, ...]:
        """Every drone, drone 0 first: the world's in the encounter, waiting before it, landed after it."""
        if self.phase == "encounter" and self._state is not None:
            return self._state.drones
        if self.phase == "post" and self._landed_drones:
            return self._landed_drones
        return drone_msgs.waiting_drones(self.world.drone_configs, self.scenario)

    @property
    def drone(self) -> DroneState:
        return self.drones[0]

    @property
    def parcel_released(self) -> bool:
        return not self.rover.has_parcel

    @property
    def world_state(self) -> WorldState | None:
        return self._state

    def default_speed(self, rtl: bool = False) -> float:
        """Mode::get_speed_default: RTL_SPEED for RTL when set, else WP_SPEED, else CRUISE_SPEED."""
        if rtl and self.params["RTL_SPEED"] > 0:
            return self.params["RTL_SPEED"]
        return self.params["WP_SPEED"] if self.params["WP_SPEED"] > 0 else self.params["CRUISE_SPEED"]

    def waypoint_radius(self) -> float:
        """How near a waypoint counts as reached: WP_RADIUS (a personality names its own parameter)."""
        return self.params["WP_RADIUS"]

    def local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n, e, _ = ned_from_geodetic(Geodetic(lat_deg, lon_deg, self.home.alt_m), self.home)
        return n, e

    # ================================================================ world

    def _step(self, out: list[Out]) -> None:
        if self.phase == "pre" and self.armed and self.mode == RoverMode.AUTO:
            self._start_encounter()
        control = self._control()
        self._release_pending = False
        if self.phase == "encounter":
            step = self.world.step(self._state, control, self.rng, self.dt)
            self._state, self._observation = step.state, step.observation
            self._battery = step.observation.battery_pct
            if step.terminated or step.truncated:
                out.extend(self._end_encounter())
        else:
            rover = self._free
            if control.release_parcel and rover.has_parcel:
                rover = replace(rover, has_parcel=False)
                self._free_parcel = (rover.n, rover.e)
            target, speed = self._free_goal(control)
            self._free = step_rover(rover, target, speed, self.config.rover, self.dt)
        heading = self.rover.heading
        self._yaw_rate = wrap(heading - self._prev_heading) / self.dt
        self._prev_heading = heading
        out.extend(self._navigate())

    def _start_encounter(self) -> None:
        rover = self._free
        scenario = replace(self.scenario, rover=(rover.n, rover.e), rover_heading_rad=rover.heading)
        state, observation = self.world.initial(scenario, self.rng)
        if not rover.has_parcel:
            state = replace(state, rover=replace(state.rover, has_parcel=False), parcel=self._free_parcel)
        self._state, self._observation = state, observation
        self.scenario = scenario
        self.phase = "encounter"
        self.encounter_start = self.now - self.dt  # the world's t = 0 is the start of this step

    def _end_encounter(self) -> list[Out]:
        state = self._state
        rover = state.rover
        self.phase = "post"
        self._free = replace(rover, speed=0.0)
        self._free_parcel = state.parcel
        self._landed_drones = tuple(DroneState(d.n, d.e, 0.0, d.heading, "landed") for d in state.drones)
        # The nearest drone's, as the campaign reports it.
        final = min(math.sqrt((rover.n - d.n) ** 2 + (rover.e - d.e) ** 2 + d.altitude**2) for d in state.drones)
        self.outcome = {
            "outcome": state.outcome,
            "t_s": round(state.t, 6),
            "started_at_s": round(self.encounter_start or 0.0, 6),
            "final_distance_m": round(final, 6),
            "min_distance_m": round(state.min_distance_m, 6),
            "parcel_released": not rover.has_parcel,
            "parcel_taken": state.parcel_taken,
            "mode": self.config.mode,
            "rover": [round(rover.n, 6), round(rover.e, 6)],
            "goal": list(self.scenario.goal),
        }
        self._set_mode(RoverMode.HOLD)
        return [self._statustext(mavlink.MAV_SEVERITY_NOTICE, f"Encounter over: {state.outcome} at {state.t:.1f} s")]

    def _control(self) -> RoverControl:
        release = self._release_pending
        if not self.armed:
            return RoverControl("hold", release_parcel=release)
        if self.mode == RoverMode.AUTO and self._run.target is not None:
            return RoverControl("auto", self._run.target, self.speed, release)
        if self.mode == RoverMode.GUIDED:
            guided = self._guided
            if guided.submode == "wp" and guided.target is not None:
                return RoverControl("guided", guided.target, self.speed, release)
            if guided.submode == "heading":
                if self.now - guided.updated > self.params.get("GUID_TIMEOUT", 3.0):
                    guided.submode = "stop"
                elif guided.speed > 0:
                    rover = self.rover
                    far = (rover.n + 1e4 * math.cos(guided.heading), rover.e + 1e4 * math.sin(guided.heading))
                    return RoverControl("guided", far, guided.speed, release)
        if self.mode == RoverMode.RTL:
            return RoverControl("guided", (0.0, 0.0), self.speed, release)
        return RoverControl("hold", release_parcel=release)

    def _free_goal(self, control: RoverControl) -> tuple[tuple[float, float] | None, float]:
        rover = self.config.rover
        if control.mode == "hold" or control.target is None:
            return None, 0.0
        speed = rover.cruise_speed_mps if control.speed_mps is None else control.speed_mps
        return control.target, min(speed, rover.max_speed_mps)

    # ================================================================ missions (AUTO)

    def _preload_missions(self) -> None:
        """The delivery goal as the AUTO mission (ArduPilot layout: home at seq 0) and the hideaway as a rally point."""
        home, goal = self.home, geodetic_from_ned(self.scenario.goal[0], self.scenario.goal[1], 0.0, self.home)
        refuge = geodetic_from_ned(self.scenario.refuge[0], self.scenario.refuge[1], 0.0, self.home)
        self.missions.set_items(MISSION, [
            waypoint(0, home.lat_deg, home.lon_deg, home.alt_m, frame=mavlink.MAV_FRAME_GLOBAL),
            waypoint(1, goal.lat_deg, goal.lon_deg, 0.0),
        ])
        self.missions.set_items(RALLY, [
            waypoint(0, refuge.lat_deg, refuge.lon_deg, 0.0, mission_type=RALLY, command=mavlink.MAV_CMD_NAV_RALLY_POINT),
        ])

    @staticmethod
    def first_item(items: list[Item]) -> int:
        """Where AUTO starts: ArduPilot keeps home in slot 0 (a waypoint in MAV_FRAME_GLOBAL, absolute
        altitude); MAVSDK puts its first real waypoint there (relative altitude). Skip only the former."""
        if items and items[0].command == mavlink.MAV_CMD_NAV_WAYPOINT and items[0].frame in (
                mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            return 1
        return 0

    def mission_present(self) -> bool:
        return len(self.missions.items(MISSION)) > self.first_item(self.missions.items(MISSION))

    def _start_mission(self) -> list[Out]:
        items = self.missions.items(MISSION)
        run = self._run
        if run.revision != self.missions.revision[MISSION] or run.state in (
                mavlink.MISSION_STATE_NOT_STARTED, mavlink.MISSION_STATE_COMPLETE) or run.seq >= len(items):
            run.seq = self.first_item(items)
        run.revision = self.missions.revision[MISSION]
        return self._run_from(run.seq)

    def _run_from(self, seq: int) -> list[Out]:
        """Execute DO items from ``seq`` up to the next NAV item, which becomes the target."""
        items, run, out = self.missions.items(MISSION), self._run, []
        while seq < len(items):
            item = items[seq]
            if item.command in _NAV_COMMANDS:
                run.seq, run.target, run.state = seq, self._nav_point(item), mavlink.MISSION_STATE_ACTIVE
                return out
            if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                run.seq, run.target, run.state = seq, (0.0, 0.0), mavlink.MISSION_STATE_ACTIVE
                return out
            if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and item.param2 >= SPEED_MIN:
                self.speed = item.param2
            elif item.command == mavlink.MAV_CMD_DO_GRIPPER and int(item.param2) == mavlink.GRIPPER_ACTION_RELEASE:
                self._release_pending = True
            seq += 1
        run.seq, run.target, run.state = max(0, len(items) - 1), None, mavlink.MISSION_STATE_COMPLETE
        out.append(self._statustext(mavlink.MAV_SEVERITY_INFO, "Mission Complete"))
        return out

    def _nav_point(self, item: Item) -> tuple[float, float]:
        """A waypoint in local metres. degE7 carries a position to within a centimetre; a waypoint that
        quantises the delivery goal is taken as the goal itself, so that a mission to the goal ends the
        encounter exactly where the campaign's rover ends it (the world judges the goal to 0.2 m)."""
        point = self.local(*item.lat_lon_deg)
        goal = self.scenario.goal
        return goal if math.dist(point, goal) < GOAL_SNAP_M else point

    def _navigate(self) -> list[Out]:
        run = self._run
        if self.mode != RoverMode.AUTO or run.target is None:
            return []
        if run.revision != self.missions.revision[MISSION]:  # a new mission while running: start it over
            run.state = mavlink.MISSION_STATE_NOT_STARTED
            return self._start_mission()
        rover = self.rover
        radius = max(self.waypoint_radius(), self.config.rover.arrive_radius_m)
        if math.hypot(rover.n - run.target[0], rover.e - run.target[1]) > radius:
            return []
        out = [Out(mavlink.MAVLink_mission_item_reached_message(run.seq), (self.sysid, self.compid))]
        out.extend(self._run_from(run.seq + 1))
        return out

    # ================================================================ modes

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

    # ================================================================ commands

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

    def _set_mission_current(self, seq: float) -> int:
        items = self.missions.items(MISSION)
        if not math.isfinite(seq) or not 0 <= int(seq) < len(items):
            return mavlink.MAV_RESULT_FAILED
        self._run.seq = int(seq)
        self._run.revision = self.missions.revision[MISSION]
        if self.mode == RoverMode.AUTO:
            self._run_from(self._run.seq)
        else:
            self._run.state = mavlink.MISSION_STATE_PAUSED
        return mavlink.MAV_RESULT_ACCEPTED

    def _on_mission_set_current(self, msg, channel) -> list[Out]:
        self._set_mission_current(float(msg.seq))
        return []

    def _on_set_mode(self, msg, channel) -> list[Out]:
        """The SET_MODE message: answered, as ArduPilot does, with a COMMAND_ACK for 'command' 11."""
        result, out = self._do_set_mode(float(msg.base_mode), float(msg.custom_mode))
        ack = mavlink.MAVLink_command_ack_message(mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                                  msg.get_srcSystem(), msg.get_srcComponent())
        return [Out(ack, (self.sysid, self.compid), channel), *out]

    def _on_heartbeat(self, msg, channel) -> list[Out]:
        return []

    # ================================================================ GUIDED targets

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
            lat, lon = deg_from_degE7(msg.lat_int), deg_from_degE7(msg.lon_int)
            if not valid_lat_lon(lat, lon):
                self.counters.bad_fields += 1
                return []
            position = self.local(lat, lon)
        if not (math.isfinite(msg.vx) and math.isfinite(msg.vy)):
            self.counters.bad_fields += 1
            return []
        self._guided_target(kind, position, msg.vx, msg.vy, (msg.lat_int, msg.lon_int))
        return []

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

    # ================================================================ mission protocol

    def _on_mission(self, msg, channel) -> list[Out]:
        kind = msg.get_type()
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.mission_type == MISSION and msg.current in (2, 3):
            return self._guided_mission_item(msg, channel)
        return self.missions.handle(msg, self.now, channel)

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

    # ================================================================ parameters

    def _param_value(self, name: str) -> object:
        names = list(self.params)
        return mavlink.MAVLink_param_value_message(
            name.encode(), float(np.float32(self.params[name])), mavlink.MAV_PARAM_TYPE_REAL32, len(names),
            names.index(name))

    def _on_param_request_list(self, msg, channel) -> list[Out]:
        return [Out(self._param_value(name), (self.sysid, self.compid), channel) for name in self.params]

    def _on_param_request_read(self, msg, channel) -> list[Out]:
        names = list(self.params)
        name = msg.param_id if msg.param_index < 0 else (names[msg.param_index] if msg.param_index < len(names) else None)
        if name not in self.params:
            self.counters.ignored += 1
            return []  # ArduPilot does not answer for a parameter it does not have
        return [Out(self._param_value(name), (self.sysid, self.compid), channel)]

    def _on_param_set(self, msg, channel) -> list[Out]:
        name, value = msg.param_id, msg.param_value
        if name not in self.params:
            self.counters.ignored += 1
            return []
        if not math.isfinite(value):
            self.counters.bad_fields += 1
            return []  # GCS_Param: NaN and inf are dropped without an answer
        low, high = self._param_limits.get(name, (-math.inf, math.inf))
        if name in self._read_only or not low <= value <= high:
            self.counters.bad_fields += name not in self._read_only
        else:
            self.params[name] = float(value)
        return [Out(self._param_value(name), (self.sysid, self.compid), None)]  # every GCS sees parameter changes

    # ================================================================ streams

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

    # ================================================================ message builders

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

    # ================================================================ robustness

    def _on_link_error(self, error: LinkError) -> list[Out]:
        counters = self.counters
        if error.kind == "garbage":
            counters.garbage += 1
        elif error.kind == "bad_frame":
            counters.bad_frames += 1
        elif error.kind == "unknown_msg_id":
            counters.unknown_msg_ids += 1
        elif error.kind in SIGNING_REFUSALS:  # unsigned, or badly signed, replayed, stale...: refused
            if error.kind == "unsigned":
                counters.unsigned_rejected += 1
            else:
                counters.bad_signature += 1
            if self.now - self._last_signing_report >= SIGNING_REPORT_S:
                self._last_signing_report = self.now
                return [self._statustext(
                    mavlink.MAV_SEVERITY_WARNING,
                    f"Signing: rejected {counters.unsigned_rejected} unsigned, {counters.bad_signature} bad")]
        return []

    def _on_ftp(self, msg, channel) -> list[Out]:
        """MAVFTP: no files here. Opens get FileNotFound so ground stations use the parameter protocol at once."""
        payload = bytes(msg.payload)
        if len(payload) < 12:
            self.counters.bad_fields += 1
            return []
        seq, session, opcode = payload[0] | payload[1] << 8, payload[2], payload[3]
        if opcode in (1, 2):  # TerminateSession, ResetSessions: nothing to close, fine
            reply_op, size, data = _FTP_ACK, 0, b""
        else:
            error = _FTP_ERR_INVALID_SESSION if opcode in (5, 7, 12, 15) else _FTP_ERR_FILE_NOT_FOUND
            reply_op, size, data = _FTP_NAK, 1, bytes([error])
        header = bytes([(seq + 1) & 0xFF, ((seq + 1) >> 8) & 0xFF, session, reply_op, size, opcode, 0, 0, 0, 0, 0, 0])
        body = (header + data).ljust(251, b"\0")
        reply = mavlink.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), list(body))
        return [Out(reply, (self.sysid, self.compid), channel)]
