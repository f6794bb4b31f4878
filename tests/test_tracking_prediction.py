"""CPA, time to capture and the closing factor against hand-computed straight-line cases."""

import math

import pytest

from guardian.config import ClosingFactorConfig, RiskConfig
from guardian.risk import ClosingFactor, Kinematics, RiskModel
from guardian.tracking.prediction import closest_approach, predict_encounter, time_to_capture


def test_closest_approach_of_straight_lines():
    # 10 m north, closing at (-1, 1) m/s: t* = -(r.v)/|v|^2 = 10/2 = 5 s, then at (5, 5): 5 sqrt 2 m
    t, miss = closest_approach((10.0, 0.0), (-1.0, 1.0))
    assert t == pytest.approx(5.0) and miss == pytest.approx(5.0 * math.sqrt(2.0))
    assert closest_approach((10.0, 0.0), (-2.0, 0.0)) == pytest.approx((5.0, 0.0))  # head on
    assert closest_approach((10.0, 0.0), (1.0, 0.0)) == (0.0, 10.0)  # opening: closest is now
    assert closest_approach((3.0, 4.0), (0.0, 0.0)) == (0.0, 5.0)  # no relative motion


@pytest.mark.parametrize(
    "threat, speed, rover, rover_velocity, radius, expected",
    [
        ((10.0, 0.0), 2.0, (0.0, 0.0), (0.0, 0.0), 0.5, 9.5 / 2.0),  # rover still: (d - c) / s
        ((10.0, 0.0), 2.0, (0.0, 0.0), (-1.0, 0.0), 0.5, 9.5 / 1.0),  # rover flees straight away at 1 m/s
        ((10.0, 0.0), 1.0, (0.0, 0.0), (1.0, 0.0), 0.5, 9.5 / 2.0),  # equal speeds, rover drives at it
        ((10.0, 0.0), 2.0, (0.0, 0.0), (0.0, 1.0), 0.0, 10.0 / math.sqrt(3.0)),  # 100 + t^2 = 4 t^2
        ((10.0, 0.0), 0.0, (0.0, 0.0), (1.0, 0.0), 0.5, 9.5),  # a hovering threat the rover drives into
        ((10.0, 0.0), 1.0, (0.0, 0.0), (-2.0, 0.0), 0.5, math.inf),  # the rover outruns it
        ((10.0, 0.0), 0.0, (0.0, 0.0), (0.0, 1.0), 0.5, math.inf),  # a hovering threat, passing wide
        ((0.3, 0.0), 1.0, (0.0, 0.0), (0.0, 0.0), 0.5, 0.0),  # already within the radius
    ],
)
def test_time_to_capture_of_straight_lines(threat, speed, rover, rover_velocity, radius, expected):
    assert time_to_capture(threat, speed, rover, rover_velocity, radius) == pytest.approx(expected)


def test_predict_encounter_judges_capture_horizontally_by_default():
    # The drone 1.7 m up, 4 m north, flying south at 1 m/s at a still rover.
    flat = predict_encounter((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (4.0, 0.0, -1.7), (-1.0, 0.0, 0.0), 0.5)
    assert flat.time_to_cpa_s == pytest.approx(4.0) and flat.miss_distance_m == pytest.approx(0.0)
    assert flat.time_to_capture_s == pytest.approx(3.5)
    tall = predict_encounter((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (4.0, 0.0, -1.7), (-1.0, 0.0, 0.0), 0.5, False)
    assert tall.miss_distance_m == pytest.approx(1.7)


def kinematics(threat_north, threat_velocity_north):
    return Kinematics((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (threat_north, 0.0, -1.7), (threat_velocity_north, 0.0, 0.0))


def test_closing_factor_ramps_with_time_to_capture():
    factor = ClosingFactor(ClosingFactorConfig(enabled=True, horizon_s=10.0, capture_radius_m=0.5, beta=2.0))
    factor.observe(0.0, kinematics(4.0, -1.0))  # capture in 3.5 s
    assert factor.score() == pytest.approx(2.0 * (1.0 - 3.5 / 10.0))
    factor.observe(0.1, kinematics(40.0, -1.0))  # 39.5 s: beyond the horizon
    assert factor.score() == 0.0
    factor.observe(0.2, None)  # no velocity known (raw readings): no prediction, no risk
    assert factor.score() == 0.0


def test_closing_factor_cpa_model_needs_a_near_miss():
    factor = ClosingFactor(ClosingFactorConfig(enabled=True, model="cpa", horizon_s=10.0, capture_radius_m=0.5))
    factor.observe(0.0, kinematics(4.0, -1.0))  # straight at the rover: CPA in 4 s, miss 0
    assert factor.score() == pytest.approx(0.6)
    passing = Kinematics((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (4.0, 3.0, -1.7), (-1.0, 0.0, 0.0))
    factor.observe(0.1, passing)  # passes 3 m wide
    assert factor.score() == 0.0


def test_the_closing_factor_is_off_by_default_and_adds_to_the_total_when_on():
    off = RiskModel(RiskConfig())
    off.observe_threat("drone", 1.0, 4.0, kinematics(4.0, -1.0))
    assert "closing" not in off.assess(1.0).contributions
    on = RiskModel(RiskConfig(closing=ClosingFactorConfig(enabled=True)))
    on.observe_threat("drone", 1.0, 4.0, kinematics(4.0, -1.0))
    assessment = on.assess(1.0)
    assert assessment.contributions["closing"] == pytest.approx(25.0 * (1.0 - 3.5 / 10.0))
    assert assessment.total == pytest.approx(sum(assessment.contributions.values()))
