"""The track manager: convergence, deletion, M-of-N, association, and refusing bad input without touching a filter."""

import math

import numpy as np
import pytest

from guardian.config import TrackingConfig
from guardian.events import ThreatPosition
from guardian.tracking import Tracker

CONFIG = TrackingConfig(enabled=True)


def cv_target(t):
    """A drone at 2 m/s north-east, 5 m up."""
    return np.array([10.0 + 1.6 * t, -5.0 + 1.2 * t, -5.0]), np.array([1.6, 1.2, 0.0])


def feed_identified(tracker, rng, until, sigma=0.5, rate=5.0, start=0.0, target=cv_target):
    for k in range(int(round((until - start) * rate)) + 1):
        t = start + k / rate
        z = target(t)[0] + rng.normal(0.0, sigma, 3)
        tracker.update(ThreatPosition(t, "mavlink:7", tuple(z), "sim"))


QUIET = TrackingConfig(enabled=True, manoeuvre="none", acceleration_sigma_mps2=0.1)


@pytest.mark.parametrize(
    "config, position_rms_m, velocity_rms_mps",
    [
        # Tuned for steady flight: well inside the raw 0.87 m (0.5 m sigma per axis, 3D).
        (QUIET, 0.40, 0.15),
        # The defaults, tuned for manoeuvring drones, trade some steadiness for agility.
        (CONFIG, 0.60, 0.70),
    ],
)
def test_a_constant_velocity_target_converges(config, position_rms_m, velocity_rms_mps):
    """5 Hz, 0.5 m sigma: the 3D RMS error over 10-20 s is within the stated tolerance, for 10 seeds."""
    for seed in range(10):
        tracker, rng = Tracker(config), np.random.default_rng(seed)
        position_errors, velocity_errors = [], []
        for k in range(101):
            t = k / 5
            position, velocity = cv_target(t)
            tracker.update(ThreatPosition(t, "mavlink:7", tuple(position + rng.normal(0.0, 0.5, 3)), "sim"))
            if t >= 10.0:
                # A quiet filter may lose the target at first: the readings then go to a contender track.
                x = tracker.latest("mavlink:7").filter.x
                position_errors.append(np.sum((x[:3] - position) ** 2))
                velocity_errors.append(np.sum((x[3:] - velocity) ** 2))
        assert math.sqrt(np.mean(position_errors)) < position_rms_m
        assert math.sqrt(np.mean(velocity_errors)) < velocity_rms_mps
    # positions(t) extrapolates at constant velocity without touching the filter
    track = tracker.latest("mavlink:7")
    ahead = tracker.positions(21.0)[track.track_id]
    assert np.linalg.norm(np.subtract(ahead, cv_target(21.0)[0])) < position_rms_m + velocity_rms_mps
    assert track.t == 20.0


def test_confirmation_needs_m_of_n():
    tracker = Tracker(CONFIG)  # 3 of 5
    tracker.update(ThreatPosition(0.0, "d", (1.0, 1.0, 0.0), "sim"))
    tracker.update(ThreatPosition(0.2, "d", (1.0, 1.0, 0.0), "sim"))
    assert tracker.positions(0.2) == {}  # two hits: tentative, invisible to the risk model
    tracker.update(ThreatPosition(0.4, "d", (1.0, 1.0, 0.0), "sim"))
    assert set(tracker.positions(0.4)) == {"d"} and tracker.events["confirmed"] == 1


def test_a_gap_longer_than_the_deletion_time_deletes_the_track():
    tracker = Tracker(CONFIG)
    feed_identified(tracker, np.random.default_rng(0), until=4.0)
    assert "mavlink:7" in tracker.positions(4.0 + 4.9)  # 4.9 s without an update: kept
    assert tracker.positions(4.0 + 5.01) == {}  # more than deletion_time_s = 5 s: gone
    assert tracker.events["deleted_stale"] == 1 and "mavlink:7" not in tracker.tracks
    feed_identified(tracker, np.random.default_rng(1), until=12.0, start=10.0)  # it comes back: a new track
    assert tracker.events["initiated"] == 2 and "mavlink:7" in tracker.positions(12.0)


def test_a_track_too_uncertain_is_deleted():
    tracker = Tracker(CONFIG.model_copy(update={"max_position_sigma_m": 2.0, "confirm_m": 1}))
    tracker.update(ThreatPosition(0.0, "adsb:abc", (100.0, 0.0, -50.0), "adsb"))  # ADS-B: 15 m sigma
    assert tracker.positions(0.0) == {} and tracker.events["deleted_covariance"] == 1


@pytest.mark.parametrize(
    "position, t, reason",
    [
        ((math.nan, 0.0, 0.0), 2.0, "not_finite"),
        ((0.0, math.inf, 0.0), 2.0, "not_finite"),
        ((1.0, 1.0, 1.0), math.nan, "not_finite"),
        ((1_000_000.0, 0.0, 0.0), 2.0, "out_of_range"),  # 1000 km away
        ((10.0, 5.0, -5.0), 1.0, "negative_time_step"),  # older than the track's last update
        ((10.0, 5.0, -5.0), 1.6, "duplicate"),  # the same time again
    ],
)
def test_bad_readings_are_refused_with_a_counted_reason_and_touch_no_filter(position, t, reason):
    tracker = Tracker(CONFIG)
    feed_identified(tracker, np.random.default_rng(0), until=1.6)
    track = tracker.tracks["mavlink:7"]
    x, p, track_t, updated = track.filter.x.copy(), track.filter.P.copy(), track.t, track.last_update_t
    tracker.update(ThreatPosition(t, "mavlink:7", position, "sim"))
    assert tracker.rejected == {reason: 1}
    assert tracker.tracks["mavlink:7"] is track
    np.testing.assert_array_equal(track.filter.x, x)
    np.testing.assert_array_equal(track.filter.P, p)
    assert (track.t, track.last_update_t) == (track_t, updated)


def test_bad_sigma_and_bad_detections_are_refused_too():
    tracker = Tracker(CONFIG)
    tracker.update(ThreatPosition(0.0, "d", (1.0, 1.0, 0.0), "sim", sigma_m=-1.0))
    tracker.detect(0.0, (math.inf, 0.0, 0.0))
    tracker.detect(0.0, (0.0, 0.0, 2e7))
    assert tracker.rejected == {"bad_sigma": 1, "not_finite": 1, "out_of_range": 1} and tracker.tracks == {}


def test_an_identified_outlier_is_a_separate_threat_and_never_moves_the_track():
    """A far report with a known identity (a forgery, a glitch) is kept apart: the near track stays where it is."""
    tracker = Tracker(CONFIG)
    feed_identified(tracker, np.random.default_rng(0), until=4.0)
    before = tracker.tracks["mavlink:7"]
    tracker.update(ThreatPosition(4.2, "mavlink:7", (500.0, 500.0, -5.0), "sim"))
    assert tracker.events["contradicted"] == 1 and tracker.tracks["mavlink:7"] is before
    assert np.linalg.norm(before.filter.x[:3] - cv_target(4.2)[0]) < 1.0  # the glitch did not pull it
    assert set(tracker.positions(4.2)) == {"mavlink:7"}  # one far report is not a confirmed threat
    for k in (4.4, 4.6):
        tracker.update(ThreatPosition(k, "mavlink:7", (500.0, 500.0, -5.0), "sim"))
    positions = tracker.positions(4.6)
    assert set(positions) == {"mavlink:7", "mavlink:7~2"} and tracker.tracks["mavlink:7"] is before
    assert positions["mavlink:7~2"] == pytest.approx((500.0, 500.0, -5.0))


def test_the_contender_whose_reports_stop_is_deleted_and_the_other_kept():
    tracker = Tracker(CONFIG)
    feed_identified(tracker, np.random.default_rng(0), until=4.0)
    for k in (4.2, 4.4, 4.6):
        tracker.update(ThreatPosition(k, "mavlink:7", (500.0, 500.0, -5.0), "sim"))
    feed_identified(tracker, np.random.default_rng(1), start=4.8, until=4.8 + CONFIG.deletion_time_s + 1.0)
    assert set(tracker.positions(4.8 + CONFIG.deletion_time_s + 1.0)) == {"mavlink:7"}
    assert tracker.events["deleted_stale"] == 1 and tracker.contenders == {}


def test_the_cap_keeps_the_nearest_tracks():
    tracker = Tracker(CONFIG, max_threats=3)
    tracker.centre = (0.0, 0.0, 0.0)
    for k, distance in enumerate([50.0, 10.0, 40.0, 5.0, 30.0]):
        tracker.update(ThreatPosition(0.0, f"adsb:{k:06x}", (distance, 0.0, 0.0), "adsb"))
    assert sorted(tracker.tracks) == ["adsb:000001", "adsb:000003", "adsb:000004"]
    assert sorted(tracker.take_dropped()) == ["adsb:000000", "adsb:000002"] and tracker.dropped == []


def test_two_crossing_anonymous_targets_keep_their_identities():
    """Two drones crossing at right angles through the same point at the same moment, 0.3 m noise, 5 Hz."""
    rng = np.random.default_rng(11)
    tracker = Tracker(CONFIG)

    def truth(t):  # one flies east, one north; both pass (0, 0, -5) at t = 5 s
        return np.array([0.0, 2.0 * (t - 5.0), -5.0]), np.array([2.0 * (t - 5.0), 0.0, -5.0])

    names = {}
    for k in range(51):
        t = k * 0.2
        for target in rng.permutation(2):  # arrival order carries no identity
            tracker.detect(t, tuple(truth(t)[target] + rng.normal(0.0, 0.3, 3)), "obstacle", 0.3)
        estimates = tracker.positions(t)
        for track_id, p in estimates.items():
            nearest = int(np.argmin([np.linalg.norm(np.subtract(p, q)) for q in truth(t)]))
            if abs(t - 5.0) > 0.5:  # at the crossing itself both are at the same place
                assert names.setdefault(track_id, nearest) == nearest, f"{track_id} swapped at t = {t}"
    assert len(names) == 2 and sorted(names.values()) == [0, 1]
    assert tracker.events["confirmed"] == 2


def test_clutter_alone_confirms_nothing():
    """One false alarm per second for a minute, uniform within 30 m, at 5 Hz scans: no confirmed track."""
    rng = np.random.default_rng(4)
    tracker = Tracker(CONFIG)
    for k in range(300):
        t = k * 0.2
        for _ in range(rng.poisson(0.2)):
            tracker.detect(t, (rng.uniform(-30, 30), rng.uniform(-30, 30), -rng.uniform(0, 15)), "obstacle", 0.5)
        assert tracker.positions(t) == {}
    # every clutter track was dropped unconfirmed, or is still tentative at the end
    assert tracker.events["confirmed"] == 0
    assert tracker.events["deleted_unconfirmed"] + len(tracker.tracks) == tracker.events["initiated"] > 30


def test_anonymous_scans_out_of_order_or_repeated_are_dropped():
    tracker = Tracker(CONFIG)
    for k in range(5):
        tracker.detect(k * 0.2, (5.0, 5.0, -2.0))
    tracker.positions(0.8)
    track = next(iter(tracker.tracks.values()))
    x = track.filter.x.copy()
    tracker.detect(0.4, (9.0, 9.0, -2.0))  # a scan older than the last
    tracker.detect(0.8, (9.0, 9.0, -2.0))  # the last scan's time again
    tracker.positions(1.0)
    assert tracker.rejected == {"negative_time_step": 1, "duplicate": 1}
    np.testing.assert_array_equal(track.filter.x, x) and len(tracker.tracks) == 1


def test_forget_drops_tracks():
    tracker = Tracker(CONFIG)
    feed_identified(tracker, np.random.default_rng(0), until=1.0)
    tracker.forget(["mavlink:7", "nobody"])
    assert tracker.tracks == {} and tracker.positions(1.0) == {} and tracker.velocities(1.0) == {}


def test_silent_scans_of_a_known_period_count_as_misses():
    """An obstacle sensor reports nothing when it sees nothing: its learnt 0.2 s period fills the gaps."""
    tracker = Tracker(CONFIG.model_copy(update={"tentative_max_age_s": 100.0}))  # isolate the scan counting
    tracker.detect(0.0, (0.0, 0.0, -2.0))
    tracker.detect(0.2, (20.0, 0.0, -2.0))  # another place: the period is now known, 0.2 s
    tracker.detect(1.0, (0.0, 0.0, -2.0))  # back at the first after 3 silent scans and this one
    tracker.positions(1.0)
    first = [tr for tr in tracker.tracks.values() if tr.filter.x[0] < 10.0]
    # 1 hit at 0.0, a miss at 0.2, 3 silent misses, a hit at 1.0: 2 hits in 6 chances, cannot reach 3 of 5
    assert first == [] and tracker.events["deleted_unconfirmed"] >= 1


def test_an_anonymous_track_unconfirmed_for_too_long_is_dropped():
    tracker = Tracker(CONFIG)  # tentative_max_age_s = 1.5
    tracker.detect(0.0, (0.0, 0.0, -2.0))  # no period known yet: no silent scans to count
    tracker.positions(1.4)
    assert len(tracker.tracks) == 1
    tracker.positions(1.6)
    assert tracker.tracks == {} and tracker.events["deleted_unconfirmed"] == 1


def landed(_t):
    """A drone on the ground, 12 m from home."""
    return np.array([12.0, 3.0, 0.0]), np.zeros(3)


def hovering(_t):
    """A drone holding 2 m up."""
    return np.array([12.0, 3.0, -2.0]), np.zeros(3)


def test_still_chi2_reports_a_landed_drone_read_through_noise_as_still():
    """0.5 m noise at 5 Hz: the filter's velocity of a drone on the ground wanders (often over 0.3 m/s);
    with still_chi2 it reads zero whenever it is not significant and the track is on the ground, and
    never otherwise."""
    plain, still = CONFIG, CONFIG.model_copy(update={"still_chi2": 7.81})
    wander, zeros = [], 0
    for seed in range(5):
        trackers = Tracker(plain), Tracker(still)
        for tracker in trackers:
            rng = np.random.default_rng(seed)  # the same readings for both
            for k in range(101):
                t = k / 5
                tracker.update(ThreatPosition(t, "mavlink:7", tuple(landed(t)[0] + rng.normal(0.0, 0.5, 3)), "sim"))
                if tracker is trackers[1] and t >= 5.0:
                    track = tracker.latest("mavlink:7")
                    reported = tracker.velocities(t)[track.track_id]
                    moving_or_up = track.velocity_nis() >= 7.81 or track.height_m() > still.still_max_height_m
                    assert reported == (track.velocity if moving_or_up else (0.0, 0.0, 0.0))
                    zeros += reported == (0.0, 0.0, 0.0)
                if tracker is trackers[0] and t >= 5.0:
                    wander.append(math.hypot(*tracker.velocities(t)[tracker.latest("mavlink:7").track_id][:2]))
    assert max(wander) > 0.3  # what the closing factor would read as a drone on the move
    assert zeros >= 0.9 * 5 * 76  # at P = 0.95 nearly every decision reads still


def test_still_chi2_leaves_moving_and_airborne_tracks_their_velocity():
    still = CONFIG.model_copy(update={"still_chi2": 7.81})
    for target in (cv_target, hovering):  # moving at 2 m/s; holding 2 m up (the start of a chase must show)
        tracker, rng = Tracker(still), np.random.default_rng(3)
        feed_identified(tracker, rng, until=10.0, target=target)
        track = tracker.latest("mavlink:7")
        assert tracker.velocities(10.0)[track.track_id] == track.velocity
    assert math.hypot(*track.velocity[:2]) > 0.0
    with pytest.raises(ValueError):
        TrackingConfig(still_chi2=0.0)
