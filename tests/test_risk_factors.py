"""The paper's four factors against numbers worked by hand (section 4.1)."""

import pytest

from guardian.config import ApproachSpeedConfig, BatteryFactorConfig, RiskConfig, SlopeFactorConfig
from guardian.risk import ApproachSpeedFactor, BatteryFactor, RiskModel, SlopeFactor, ols_slope, printed_slope
from guardian.risk.factors import distance_score, sound_pressure


def feed(factor, readings):
    for t, d in readings:
        factor.observe(t, d)


def test_ols_slope_of_a_line_is_its_gradient():
    assert ols_slope([1, 2, 3, 4, 5], [2, 4, 6, 8, 10]) == pytest.approx(2.0)


def test_printed_slope_divides_by_the_spread_of_the_values():
    # eq. 5 as printed: sum((v - 6)(t - 3)) / sum((v - 6)^2) = 20 / 40
    assert printed_slope([1, 2, 3, 4, 5], [2, 4, 6, 8, 10]) == pytest.approx(0.5)


def test_flat_signal_has_zero_slope_under_both_formulas():
    assert ols_slope([1, 2, 3], [4, 4, 4]) == 0.0
    assert printed_slope([1, 2, 3], [4, 4, 4]) == 0.0


def test_distance_factor_of_an_approaching_drone():
    # d = 10, 9, 8, 7, 6 m at t = 0..4 s -> s = 100/d = 10, 11.111, 12.5, 14.286, 16.667
    # OLS slope = (-2*10 - 11.111 + 14.286 + 2*16.667) / 10 = 1.65079 per s; r_d = slope / 14
    factor = SlopeFactor("distance", SlopeFactorConfig(beta=1 / 14), distance_score)
    feed(factor, [(t, 10.0 - t) for t in range(5)])
    assert factor.window.slope == pytest.approx(1.650794, rel=1e-5)
    assert factor.score() == pytest.approx(0.117914, rel=1e-5)


def test_sound_factor_is_sixty_percent_of_the_distance_slope():
    # p = 60/d is 0.6 s, so its slope is 0.6 * 1.650794; r_p = slope / 8
    factor = SlopeFactor("sound", SlopeFactorConfig(beta=1 / 8), sound_pressure)
    feed(factor, [(t, 10.0 - t) for t in range(5)])
    assert factor.score() == pytest.approx(0.6 * 1.650794 / 8, rel=1e-5)


def test_receding_drone_scores_zero():
    factor = SlopeFactor("distance", SlopeFactorConfig(beta=1 / 14), distance_score)
    feed(factor, [(t, 6.0 + t) for t in range(5)])
    assert factor.window.slope < 0
    assert factor.score() == 0.0


def test_samples_are_taken_once_per_period_whatever_the_reading_rate():
    factor = SlopeFactor("distance", SlopeFactorConfig(beta=1.0), distance_score)
    feed(factor, [(k / 10, 10.0) for k in range(45)])  # 10 Hz for 4.4 s
    assert list(factor.window.times) == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0])


def test_sliding_window_refreshes_every_sample_block_window_every_n():
    sliding = SlopeFactor("distance", SlopeFactorConfig(beta=1.0, window="sliding"), lambda d: d)
    block = SlopeFactor("distance", SlopeFactorConfig(beta=1.0, window="block"), lambda d: d)
    values = [0, 1, 2, 3, 4, 4, 4]  # rising for five samples, then flat
    for t, v in enumerate(values):
        sliding.observe(t, v)
        block.observe(t, v)
    # sliding: last five are 2, 3, 4, 4, 4 -> slope 0.5; block: still holds the first block's 1.0
    assert sliding.window.slope == pytest.approx(0.5)
    assert block.window.slope == pytest.approx(1.0)


def test_approach_speed_of_a_decelerating_approach():
    # d every 2 s: 20, 15, 11, 8, 6, 5 -> v = (d2 - d1)/2 = -2.5, -2, -1.5, -1, -0.5 (rising by 0.25 per s)
    factor = ApproachSpeedFactor(ApproachSpeedConfig())
    feed(factor, zip([0, 2, 4, 6, 8, 10], [20, 15, 11, 8, 6, 5]))
    assert list(factor.window.values) == pytest.approx([-2.5, -2.0, -1.5, -1.0, -0.5])
    assert factor.window.slope == pytest.approx(0.25)
    assert factor.score() == pytest.approx(0.25 * 0.25)  # beta_v = 1/4


def test_approach_speed_per_sample_axis_doubles_a_two_second_slope():
    factor = ApproachSpeedFactor(ApproachSpeedConfig(time_axis="sample_index"))
    feed(factor, zip([0, 2, 4, 6, 8, 10], [20, 15, 11, 8, 6, 5]))
    assert factor.window.slope == pytest.approx(0.5)


def test_accelerating_approach_scores_zero_as_the_paper_defines_it():
    factor = ApproachSpeedFactor(ApproachSpeedConfig())
    feed(factor, zip([0, 2, 4, 6, 8, 10], [30, 29, 27, 24, 20, 15]))
    assert factor.window.slope < 0
    assert factor.score() == 0.0


def test_startup_jump_puts_the_first_reading_last_in_a_window_of_zeros():
    # Window [0, 0, 0, 0, (10 - 0)/2]: per-sample slope = 2 * 5 / 10 = 1 -> r_v = 0.25, i.e. 25 * 0.25 = 0.625 d0.
    factor = ApproachSpeedFactor(ApproachSpeedConfig(startup_jump=True, time_axis="sample_index", window="block"))
    factor.observe(7.0, 10.0)
    assert list(factor.window.values) == [] and factor.window.slope == pytest.approx(1.0)
    assert factor.weight * factor.score() == pytest.approx(0.625 * 10.0)


def test_startup_zeros_put_the_first_reading_inside_the_window_not_last():
    # First reading at t = 7 s, d = 10, 9, 8 m. Default: [0, 0, 0, 0, 10] closes at once, slope 2 per s.
    # Two zeros: [0, 0, 10, 11.111, 12.5] at t = 5..9 closes 2 s later; slope (11.111 + 2 * 12.5) / 10.
    readings = [(7.0, 10.0), (8.0, 9.0), (9.0, 8.0)]
    last = SlopeFactor("distance", SlopeFactorConfig(startup_jump=True, window="block"), distance_score)
    inside = SlopeFactor("distance", SlopeFactorConfig(startup_jump=True, startup_zeros=2, window="block"),
                         distance_score)
    slopes = []
    for t, d in readings:
        last.observe(t, d)
        inside.observe(t, d)
        slopes.append((last.window.slope, inside.window.slope))
    assert slopes[0] == pytest.approx((2.0, 0.0))
    assert slopes[1][1] == 0.0  # the block is not complete before t = 9 s
    assert slopes[2][1] == pytest.approx((100 / 9 + 2 * 12.5) / 10)


def test_a_closing_speed_jump_that_opens_the_window_scores_like_the_authors_logs():
    # First reading at t = 3 s, 15 m, then closing 1 m per 2 s: v = (0 - 15)/2, then 0.5, 0.5, 0.5, 0.5.
    # Per-sample slope (2 * 7.5 + 1.0) / 10 = 1.6 -> 25 * r_v = 25 * 0.25 * 1.6 = 10 = 0.625 d0 + 1.25 v,
    # in effect from the fifth sample (t = 11 s, 8 s after the first reading).
    config = dict(startup_jump=True, startup_zeros=0, time_axis="sample_index", window="block")
    closing = ApproachSpeedFactor(ApproachSpeedConfig(**config, speed_sign="closing"))
    receding = ApproachSpeedFactor(ApproachSpeedConfig(**config))
    scores = []
    for t, d in zip([3, 5, 7, 9, 11], [15, 14, 13, 12, 11]):
        closing.observe(float(t), float(d))
        receding.observe(float(t), float(d))
        scores.append(closing.weight * closing.score())
    assert scores == pytest.approx([0.0, 0.0, 0.0, 0.0, 0.625 * 15 + 1.25 * 0.5])
    assert receding.window.slope == pytest.approx(-1.6) and receding.score() == 0.0  # the printed sign: none


def test_speed_sampled_every_2_4_s_but_divided_by_2_s_holds_the_jump_12_s_at_full_size():
    # The drone first read at t = 2 s, 15 m away, closing at 0.5 m/s; a reading every 0.1 s. The jump's
    # window [-d0 / divisor, v, v, v, v] scores 0.625 d0 * (2 / divisor) + 1.25 v * (2 / divisor) from its
    # fifth sample (t = 2 + 4 period) until the next block, of steady speeds, replaces it (t = 2 + 9 period).
    config = dict(startup_jump=True, startup_zeros=0, time_axis="sample_index", window="block",
                  speed_sign="closing")
    factors = {
        "2 s": ApproachSpeedFactor(ApproachSpeedConfig(**config)),
        "2.4 s, v / 2 s": ApproachSpeedFactor(ApproachSpeedConfig(**config, period_s=2.4, speed_divisor_s=2.0)),
        "2.4 s, v / 2.4 s": ApproachSpeedFactor(ApproachSpeedConfig(**config, period_s=2.4)),
    }
    scored: dict[str, list[tuple[float, float]]] = {name: [] for name in factors}
    for k in range(20, 300):
        t = k / 10
        for name, factor in factors.items():
            factor.observe(t, 15.0 - 0.5 * (t - 2.0))
            if factor.score() > 1e-9:  # a steady speed's slope is 0 up to rounding
                scored[name].append((t, factor.weight * factor.score()))
    spans = {name: (rows[0][0], rows[-1][0]) for name, rows in scored.items()}
    assert spans == {"2 s": (10.0, 19.9), "2.4 s, v / 2 s": (11.6, 23.5), "2.4 s, v / 2.4 s": (11.6, 23.5)}
    # Same 2 s divisor: the jump at full size, v = 1.2 m per sample / 2 s = 0.6 m/s.
    def values(name: str) -> tuple[float, float]:
        return min(v for _, v in scored[name]), max(v for _, v in scored[name])

    assert values("2.4 s, v / 2 s") == pytest.approx((0.625 * 15 + 1.25 * 0.6,) * 2)
    assert values("2 s") == pytest.approx((0.625 * 15 + 1.25 * 0.5,) * 2)
    # Divided by the true spacing, the jump shrinks by 2 / 2.4.
    assert values("2.4 s, v / 2.4 s") == pytest.approx(((0.625 * 15 + 1.25 * 0.6) * 2 / 2.4,) * 2)


def test_speed_divisor_must_be_positive():
    with pytest.raises(ValueError, match="speed_divisor_s"):
        ApproachSpeedConfig(speed_divisor_s=0.0)


def test_startup_zeros_must_leave_the_first_reading_a_slot():
    with pytest.raises(ValueError, match="startup_zeros"):
        SlopeFactorConfig(startup_zeros=5)


def test_no_startup_jump_means_no_speed_until_two_readings():
    factor = ApproachSpeedFactor(ApproachSpeedConfig())
    factor.observe(7.0, 10.0)
    assert len(factor.window.values) == 0 and factor.score() == 0.0


def test_battery_factor_scores_the_used_charge():
    factor = BatteryFactor(BatteryFactorConfig())
    factor.observe(75.0)  # b = 100 - 75 = 25 -> r_b = 25 / 100
    assert factor.score() == pytest.approx(0.25)
    factor.observe(130.0)  # a reading above 100 % is clamped, not negative risk
    assert factor.score() == 0.0


def test_total_is_the_weighted_sum_for_the_worst_threat():
    model = RiskModel(RiskConfig())
    model.observe_battery(76.0)  # r_b = 0.24 -> 25 * 0.24 = 6
    for t in range(5):
        model.observe_threat("near", float(t), 10.0 - t)
        model.observe_threat("far", float(t), 30.0)
    assessment = model.assess(4.0)
    near = 25 * (1.650794 / 14 + 0.6 * 1.650794 / 8)
    assert assessment.threat_id == "near"
    assert assessment.contributions["battery"] == pytest.approx(6.0)
    assert assessment.total == pytest.approx(near + 6.0, rel=1e-5)


def test_stale_threats_are_forgotten():
    model = RiskModel(RiskConfig(threat_timeout_s=5.0))
    model.observe_threat("drone", 0.0, 10.0)
    assert model.forget_stale(4.0) == []
    assert model.forget_stale(5.5) == ["drone"]
    assert model.assess(5.5).threat_id is None
