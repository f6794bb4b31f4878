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

The class is cut into rooms: ``engine`` (phases, stepping, dispatch),
``commands`` (modes and commands), ``missions`` (the AUTO runner),
``streams`` (telemetry and its rates), ``params`` (parameters, MAVFTP), with
``base`` holding what they share. Everything importers used from the single
module before is re-exported here.
"""

from sim.autopilot.base import (
    SITL_HOME,
    SUPPORTED_MODES,
    AUTOPILOT_MODES,
    FIRMWARE_VERSION,
    SPEED_MIN,
    MIN_INTERVAL_S,
    UINT16_MAX,
    GOAL_SNAP_M,
    SIGNING_REPORT_S,
    DEFAULT_RATES_HZ,
    DATA_STREAMS,
    _SENSORS,
    _CAPABILITIES,
    _NAV_COMMANDS,
    _LOCATION_COMMANDS,
    _LOCAL_FRAMES,
    _MODE_NUMBERS,
    _FTP_NAK,
    _FTP_ACK,
    _FTP_ERR_FILE_NOT_FOUND,
    _FTP_ERR_INVALID_SESSION,
    SimOptions,
    _Command,
    _Stream,
    _Guided,
    _MissionRun,
    Counters,
)
from sim.autopilot.engine import RoverAutopilot

__all__ = ["SITL_HOME", "SUPPORTED_MODES", "AUTOPILOT_MODES", "FIRMWARE_VERSION", "SPEED_MIN", "MIN_INTERVAL_S", "UINT16_MAX", "GOAL_SNAP_M", "SIGNING_REPORT_S", "DEFAULT_RATES_HZ", "DATA_STREAMS", "_SENSORS", "_CAPABILITIES", "_NAV_COMMANDS", "_LOCATION_COMMANDS", "_LOCAL_FRAMES", "_MODE_NUMBERS", "_FTP_NAK", "_FTP_ACK", "_FTP_ERR_FILE_NOT_FOUND", "_FTP_ERR_INVALID_SESSION", "SimOptions", "_Command", "_Stream", "_Guided", "_MissionRun", "Counters", "RoverAutopilot"]
