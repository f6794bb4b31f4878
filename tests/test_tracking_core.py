"""GuardianCore with tracking: the paper's factors read distance from tracks; detections are placed and associated."""

import math
from pathlib import Path

import numpy as np
import pytest

from guardian.config import GuardianConfig, TrackingConfig, load_config
from guardian.core import GuardianCore
from guardian.events import MissionGoal, OwnState, ThreatDetection, ThreatPosition
from guardian.threats import LatestReadings
from guardian.tracking import Tracker
from sim.campaign import load_campaign, run_encounter

ROOT = Path(__file__).resolve().parents[1]
TRACKING = GuardianConfig(tracking=TrackingConfig(enabled=True))


def core_with(config):
    core = GuardianCore(config, np.random.default_rng(0))
    core.handle(MissionGoal(0.0, (-4.0, 0.0)), 0.0)
    return core


def test_tracking_is_off_by_default_and_in_every_paper_preset():
    assert isinstance(core_with(GuardianConfig()).threats, LatestReadings)
    for preset in ("paper-2017.toml", "paper-as-printed.toml"):
        config, _ = load_config(ROOT / "config" / preset)
        assert not config.tracking.enabled and not config.risk.closing.enabled
    assert isinstance(core_with(TRACKING).threats, Tracker)


def test_the_risk_model_reads_distance_from_the_track():
    core = core_with(TRACKING)
    rng = np.random.default_rng(1)
    for k in range(26):  # 5 s at 5 Hz: a drone hovering 6 m north, 1.7 m up, read with 0.5 m noise
        t = k * 0.2
        core.handle(ThreatPosition(t, "drone", tuple(np.array([6.0, 0.0, -1.7]) + rng.normal(0, 0.5, 3)), "sim"), t)
        core.handle(OwnState(t, (0.0, 0.0, 0.0), battery_pct=100.0), t)
    factors = core.risk.threats["drone"]
    assert factors.distance_m == pytest.approx(math.hypot(6.0, 1.7), abs=0.5)
    assert factors.distance_m == pytest.approx(math.dist((0, 0, 0), core.threats.positions(5.0)["drone"]))


def test_detections_are_placed_with_the_rovers_pose_and_tracked():
    core = core_with(TRACKING)
    core.handle(OwnState(0.0, (1.0, 2.0, 0.0), heading_rad=math.pi / 2), 0.0)  # facing east
    for k in range(5):  # something 3 m ahead (east) and 1.5 m up, seen by a body-fixed sensor
        t = k * 0.2
        core.handle(ThreatDetection(t, (3.0, 0.0, -1.5), "body_frd"), t)
        core.handle(OwnState(t, (1.0, 2.0, 0.0), heading_rad=math.pi / 2), t)
    (track_id, position), = core.threats.positions(0.8).items()
    assert track_id.startswith("track:") and position == pytest.approx((1.0, 5.0, -1.5), abs=1e-6)
    assert track_id in core.risk.threats


def test_detections_need_tracking_and_an_own_state():
    raw = core_with(GuardianConfig())
    raw.handle(ThreatDetection(0.0, (3.0, 0.0, 0.0)), 0.0)
    tracked = core_with(TRACKING)
    tracked.handle(ThreatDetection(0.0, (3.0, 0.0, 0.0)), 0.0)
    tracked.handle(OwnState(0.0, (0.0, 0.0, 0.0)), 0.0)
    tracked.handle(ThreatDetection(0.1, (math.nan, 0.0, 0.0)), 0.1)
    assert raw.rejected == {"detection_without_tracking": 1}
    assert tracked.rejected == {"detection_before_own_state": 1, "detection_not_finite_or_out_of_range": 1}


def test_the_closing_factor_sees_a_drone_flying_at_the_rover():
    config = GuardianConfig(tracking=TrackingConfig(enabled=True), risk={"closing": {"enabled": True}})
    core = core_with(config)
    for k in range(21):  # 4 s at 5 Hz, the drone 10 m north closing at 1 m/s
        t = k * 0.2
        core.handle(ThreatPosition(t, "drone", (10.0 - t, 0.0, -1.7), "sim"), t)
        core.handle(OwnState(t, (0.0, 0.0, 0.0), battery_pct=100.0), t)
    # at t = 4 s: 6 m away, capture radius 0.5 m: about 5.5 s to go, horizon 10 s
    assert core.assessment.contributions["closing"] == pytest.approx(25.0 * (1.0 - 5.5 / 10.0), abs=1.5)


def test_a_noisy_encounter_runs_with_tracking():
    campaign = load_campaign(ROOT / "config/campaigns/paper-noisy.toml", sets=1, variant="tracked")
    assert campaign.guardian.tracking.enabled and campaign.world.sensing.latency_s == 0.2
    result = run_encounter(campaign, 0, "persistent", "B")
    assert result.outcome in ("goal", "captured", "timeout") and result.end_time_s > 5.0
    again = run_encounter(campaign, 0, "persistent", "B")
    assert again == result  # seeded: the same encounter twice


def test_the_closing_factor_judged_on_a_rover_standing_still_with_a_threat_speed_floor():
    from guardian.tracking.prediction import predict_encounter

    # A hovering drone 10.5 m off: on its own velocity it never arrives; at a 1 m/s floor it needs
    # (10.5 - 0.5) / 1 = 10 s to be where the rover is.
    hovering = predict_encounter((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (10.5, 0.0, -1.7), (0.0, 0.0, 0.0), 0.5)
    assert hovering.time_to_capture_s == math.inf
    floored = predict_encounter((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (10.5, 0.0, -1.7), (0.0, 0.0, 0.0), 0.5,
                                min_threat_speed_mps=1.0)
    assert floored.time_to_capture_s == pytest.approx(10.0)
    # A rover fleeing at 2 m/s from a 1 m/s drone 10.5 m behind: "current" sees no capture at all;
    # "still" sees, at t = 4 s with the gap at 14.5 m, the 14 s the drone needs to be where the rover
    # is now, so the risk stays while the drone is near.
    scores = {}
    for motion in ("current", "still"):
        config = GuardianConfig(tracking=TrackingConfig(enabled=True), risk={"closing": {
            "enabled": True, "horizon_s": 25.0, "weight": 100.0, "rover_motion": motion,
            "min_threat_speed_mps": 1.0}})
        core = core_with(config)
        for k in range(21):
            t = k * 0.2
            core.handle(ThreatPosition(t, "drone", (-10.5 + 2.0 * t - 1.0 * t, 0.0, -1.7), "sim"), t)
            core.handle(OwnState(t, (2.0 * t, 0.0, 0.0), (2.0, 0.0, 0.0), battery_pct=100.0), t)
        scores[motion] = core.assessment.contributions["closing"]
    assert scores["current"] == 0.0
    assert scores["still"] == pytest.approx(100.0 * (1.0 - 14.0 / 25.0), abs=3.0)
