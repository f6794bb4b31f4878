"""The threat picture is bounded: readings expire, at most risk.max_threats are kept (nearest first), and a
report contradicting a threat's last one is a separate threat. Tracking off (LatestReadings) and on (Tracker)."""

import numpy as np
import pytest

from guardian.config import GuardianConfig, RiskConfig, TrackingConfig
from guardian.core import GuardianCore
from guardian.events import OwnState, ThreatPosition
from guardian.threats import LatestReadings, identity_of

TRACKING = {"tracking": TrackingConfig(enabled=True)}


def core_with(max_threats=32, **sections):
    config = GuardianConfig(risk=RiskConfig(max_threats=max_threats), **sections)
    core = GuardianCore(config, np.random.default_rng(0))
    core.handle(OwnState(0.0, (0.0, 0.0, 0.0), battery_pct=100.0), 0.0)
    return core


@pytest.mark.parametrize("sections", [{}, TRACKING], ids=["latest_readings", "tracking"])
def test_a_threat_no_longer_reported_expires_with_tracking_on_or_off(sections):
    core = core_with(**sections)
    for k in range(10):  # reported for 1 s (tracks confirm after 3 reports), then never again
        core.handle(ThreatPosition(k / 10, "adsb:abcdef", (20.0, 0.0, -5.0), "adsb"), k / 10)
        core.handle(OwnState(k / 10, (0.0, 0.0, 0.0), battery_pct=100.0), k / 10)
    assert "adsb:abcdef" in core.threat_positions
    timeout = core.config.risk.threat_timeout_s
    for t in np.arange(1.0, 1.0 + 3 * timeout, 0.5):
        core.handle(OwnState(float(t), (0.0, 0.0, 0.0), battery_pct=100.0), float(t))
    # Gone from the picture, and then from the risk model: the memory a flood takes is given back.
    assert core.threat_positions == {} and core.risk.threats == {}


@pytest.mark.parametrize("sections", [{}, TRACKING], ids=["latest_readings", "tracking"])
def test_the_cap_keeps_the_nearest_threats_and_counts_the_others(sections):
    core = core_with(max_threats=4, **sections)
    distances = [300.0, 5.0, 80.0, 40.0, 200.0, 10.0, 150.0]
    for k in range(3):
        t = 0.1 * (k + 1)
        for n, d in enumerate(distances):
            core.handle(ThreatPosition(t, f"adsb:{n:06x}", (d, 0.0, -5.0), "adsb"), t)
        core.handle(OwnState(t, (0.0, 0.0, 0.0), battery_pct=100.0), t)
    kept = sorted(distances)[:4]
    assert sorted(p[0] for p in core.threat_positions.values()) == pytest.approx(kept, abs=0.5)
    assert len(core.risk.threats) <= 4 and core.rejected["beyond_max_threats"] > 0


def test_latest_readings_keep_a_far_contradicting_report_apart():
    readings = LatestReadings(timeout_s=5.0, max_speed_mps=50.0)
    readings.update(ThreatPosition(0.0, "mavlink:2", (10.0, 0.0, -5.0), "mavlink"))
    readings.update(ThreatPosition(0.1, "mavlink:2", (900.0, 0.0, -5.0), "mavlink"))  # further than 50 m/s allows
    readings.update(ThreatPosition(0.2, "mavlink:2", (9.8, 0.0, -5.0), "mavlink"))
    positions = readings.positions(0.2)
    assert positions["mavlink:2"] == (9.8, 0.0, -5.0) and len(positions) == 2
    (contender,) = set(positions) - {"mavlink:2"}
    assert identity_of(contender) == "mavlink:2" and positions[contender] == (900.0, 0.0, -5.0)
    # Only the contender stops being reported: it expires, the real one stays.
    for k in range(3, 60):
        readings.update(ThreatPosition(k / 10, "mavlink:2", (10.0 - k / 100, 0.0, -5.0), "mavlink"))
    assert set(readings.positions(5.9)) == {"mavlink:2"} and readings.contenders == {}


def test_a_flood_of_distinct_threats_costs_no_more_than_the_cap():
    """10,000 distinct forged ADS-B addresses: the picture and the risk model never exceed the cap."""
    core = core_with(max_threats=32)
    rng = np.random.default_rng(3)
    largest = 0
    for n in range(10_000):
        t = 0.001 * n
        north, east = rng.uniform(-2000.0, 2000.0, 2)
        core.handle(ThreatPosition(t, f"adsb:{n:06x}", (north, east, -50.0), "adsb"), t)
        if n % 100 == 0:
            core.handle(ThreatPosition(t, "mavlink:2", (8.0, 0.0, -2.0), "mavlink"), t)  # the real drone, near
            core.handle(OwnState(t, (0.0, 0.0, 0.0), battery_pct=100.0), t)
            largest = max(largest, len(core.threats.readings), len(core.risk.threats), len(core.threat_positions))
    assert largest <= 32 and "mavlink:2" in core.threat_positions
    assert core.assessment.threat_id == "mavlink:2"  # the near real one still dominates the risk


def test_a_contender_is_reported_in_collision_as_its_identity():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from guardian.mavlink.collision import collision_source

    assert collision_source("adsb:abc123~2") == collision_source("adsb:abc123") == (
        mavlink.MAV_COLLISION_SRC_ADSB, 0xABC123)
    assert collision_source("mavlink:7~3") == (mavlink.MAV_COLLISION_SRC_MAVLINK_GPS_GLOBAL_INT, 7)
