"""What every room of the simulated autopilot shares: its constants, options and small state records."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from guardian.mavlink.units import Geodetic
from sim.ardupilot_rover import RoverMode
from sim.link import mavlink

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
