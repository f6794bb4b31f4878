"""COLLISION (247) reports: what guardian tells ground stations about each threat in view."""

from __future__ import annotations

import math
import zlib

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.events import Behaviour
from guardian.threats import identity_of
from guardian.tracking.prediction import predict_encounter

MAX_REPORTED_S = 3600.0  # COLLISION.time_to_minimum_delta is a float; keep "never" finite for ground stations
MOVING_RESPONSES = frozenset({Behaviour.FLEE, Behaviour.PROTEAN, Behaviour.REFUGE, Behaviour.AUTOTOMY, Behaviour.EVADE})


def collision_source(threat_id: str) -> tuple[int, int]:
    """COLLISION's (src, id) for a threat: MAVLink system ids and ICAO addresses as numbers, others hashed."""
    # A contender (a report contradicting its threat's track, guardian/threats.py) reports as its identity.
    kind, _, key = identity_of(threat_id).partition(":")
    if kind == "adsb":
        return mavlink.MAV_COLLISION_SRC_ADSB, int(key, 16) if key else 0
    if kind == "mavlink" and key.isdigit():
        return mavlink.MAV_COLLISION_SRC_MAVLINK_GPS_GLOBAL_INT, int(key)
    return mavlink.MAV_COLLISION_SRC_MAVLINK_GPS_GLOBAL_INT, zlib.crc32(threat_id.encode())


def riskiest(core, limit: int) -> list[tuple[str, float]]:
    """The ``limit`` threats in view with the highest risk, the nearest first among equals, with their risk."""
    own = core.own.position
    ranked = []
    for threat_id, position in core.threat_positions.items():
        factors = core.risk.threats.get(threat_id)
        risk = sum(factors.weighted().values()) if factors is not None else 0.0
        ranked.append((-risk, math.dist(own, position), threat_id))
    ranked.sort()
    return [(threat_id, -negative_risk) for negative_risk, _, threat_id in ranked[:limit]]


def collision_reports(core, config: GuardianConfig) -> list:
    """One COLLISION per threat in view (the riskiest ``collision_max_threats`` of them): its level, and when and
    how close it will pass if nothing changes."""
    own = core.own
    velocities = core.threats.velocities(core.decided_t)
    flee = config.trigger.thresholds.flee
    capture = config.risk.closing.capture_radius_m
    reports = []
    for threat_id, risk in riskiest(core, config.daemon.link.collision_max_threats):
        position = core.threat_positions[threat_id]
        prediction = predict_encounter(own.position, own.velocity, position,
                                       velocities.get(threat_id, (0.0, 0.0, 0.0)), capture)
        level = (mavlink.MAV_COLLISION_THREAT_LEVEL_HIGH if flee is not None and risk >= flee
                 else mavlink.MAV_COLLISION_THREAT_LEVEL_LOW if risk > 0.0
                 else mavlink.MAV_COLLISION_THREAT_LEVEL_NONE)
        action = (mavlink.MAV_COLLISION_ACTION_MOVE_HORIZONTALLY if core.behaviour in MOVING_RESPONSES
                  else mavlink.MAV_COLLISION_ACTION_HOVER if core.behaviour == Behaviour.THANATOSIS
                  else mavlink.MAV_COLLISION_ACTION_REPORT)
        source, number = collision_source(threat_id)
        reports.append(mavlink.MAVLink_collision_message(
            source, number, action, level, min(prediction.time_to_cpa_s, MAX_REPORTED_S),
            abs(position[2] - own.position[2]), prediction.miss_distance_m))
    return reports


__all__ = ["collision_reports", "collision_source"]
