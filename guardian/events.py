"""What goes into the decision core and what comes out of it.

Events carry their own timestamp ``t`` (seconds on the autopilot's clock, or
simulated time); intents are navigation requests phrased the way an autopilot
adapter needs them (a target position and a speed, a hold, a gripper release),
never motor commands. Positions are local NED metres relative to home.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

Vec3 = tuple[float, float, float]
Vec2 = tuple[float, float]


class Behaviour(StrEnum):
    """The rover's task plus the self-preservation responses of the paper's Table 1."""

    GOAL = "goal"
    FLEE = "flee"
    PROTEAN = "protean"
    REFUGE = "refuge"
    THANATOSIS = "thanatosis"
    AUTOTOMY = "autotomy"
    # Not in the paper: a predictive escape (guardian/evasion): race the threats to the goal or a
    # hideaway, else steer by heading bands. Enabled only when listed in trigger.enabled.
    EVADE = "evade"


RESPONSES: tuple[Behaviour, ...] = tuple(b for b in Behaviour if b is not Behaviour.GOAL)


# ---------------------------------------------------------------- events in


@dataclass(frozen=True, slots=True)
class OwnState:
    """The rover's own telemetry. Decisions are taken when one arrives."""

    t: float
    position: Vec3
    velocity: Vec3 = (0.0, 0.0, 0.0)
    heading_rad: float = 0.0
    battery_pct: float | None = None


@dataclass(frozen=True, slots=True)
class ThreatPosition:
    """A located threat with a known identity (system id, ICAO address, Remote ID).

    ``source`` picks the measurement noise the tracker assumes; a message that
    states its own accuracy overrides it with ``sigma_m`` (horizontal) and
    ``vertical_sigma_m`` (1-sigma, metres). ``velocity`` (NED m/s), when the
    source reports one, seeds a new track. Builders from MAVLink messages:
    guardian/tracking/measurements.py.
    """

    t: float
    threat_id: str
    position: Vec3
    source: str = "truth"
    velocity: Vec3 | None = None
    sigma_m: float | None = None
    vertical_sigma_m: float | None = None


DetectionFrame = Literal["body_frd", "local_offset_ned", "local_ned"]


@dataclass(frozen=True, slots=True)
class ThreatDetection:
    """Something detected with no identity (OBSTACLE_DISTANCE_3D); the tracker associates it.

    ``offset`` is in ``frame``: ``body_frd`` forward-right-down from the rover,
    ``local_offset_ned`` north-east-down from the rover, ``local_ned`` the local
    frame itself. The core places it with its latest own state.
    """

    t: float
    offset: Vec3
    frame: DetectionFrame = "body_frd"
    source: str = "obstacle"
    sensor_id: int | None = None  # the sensor's own obstacle id, for logs only
    sigma_m: float | None = None


@dataclass(frozen=True, slots=True)
class MissionGoal:
    """The delivery goal, from the autopilot's mission or the configuration."""

    t: float
    position: Vec2


@dataclass(frozen=True, slots=True)
class Refuges:
    """Hideaway locations (rally points), nearest first is chosen at run time."""

    t: float
    positions: tuple[Vec2, ...]


@dataclass(frozen=True, slots=True)
class Tick:
    """Time passes with no new telemetry; lets the core age out stale threats."""

    t: float


Event = OwnState | ThreatPosition | ThreatDetection | MissionGoal | Refuges | Tick


# --------------------------------------------------------------- intents out


@dataclass(frozen=True, slots=True)
class ResumeTask:
    """Hand the rover back to its own task (the mode taken over from, e.g. a mission)."""

    behaviour: Behaviour = Behaviour.GOAL


@dataclass(frozen=True, slots=True)
class GoTo:
    """Drive to ``target`` (north, east) at ``speed_mps`` (how, the command profile says: guardian/mavlink/profiles/)."""

    target: Vec2
    speed_mps: float
    behaviour: Behaviour


@dataclass(frozen=True, slots=True)
class Hold:
    """Stop and stay still (the firmware's Hold)."""

    behaviour: Behaviour = Behaviour.THANATOSIS


@dataclass(frozen=True, slots=True)
class ReleaseParcel:
    """Drop the payload (DO_GRIPPER release). Sent at most once."""

    behaviour: Behaviour = Behaviour.AUTOTOMY


NavigationIntent = ResumeTask | GoTo | Hold
Intent = NavigationIntent | ReleaseParcel
