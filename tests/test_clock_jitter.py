"""The clock belief on a jittery link: the rate from the lower envelope of the delays, the band widened by the
observed jitter, and still no single frame moves the clock or makes a reboot."""

from collections import Counter

import numpy as np
import pytest

from guardian.beliefs.clock import MAX_DRIFT, MAX_JITTER_WIDEN_S, ClockBelief, envelope_rate

LATENCY_S, JITTER_S = 0.2, 0.1  # bench/link.py's "latency 200 ms +-100"
PERIOD_S = 0.1  # own positions at 10 Hz


def jittered_stream(seconds: float, rate: float = 1.0, seed: int = 7, boot_at_start: float = 300.0):
    """(boot time, arrival time) of an autopilot's stamps, each delayed 200 ms +-100 ms, in arrival order."""
    rng = np.random.default_rng(seed)
    sent = np.arange(0.0, seconds, PERIOD_S)
    arrivals = sent + LATENCY_S + rng.uniform(-JITTER_S, JITTER_S, sent.size)
    order = np.argsort(arrivals, kind="stable")
    return [(boot_at_start + rate * sent[i], float(arrivals[i])) for i in order]


def test_the_envelope_rate_is_the_clock_s_not_the_jitter_s():
    for rate in (1.0, 10.0, 0.5):
        points = [(arrival, boot) for boot, arrival in jittered_stream(3.0, rate)]
        assert envelope_rate(points) == pytest.approx(rate, rel=0.03)
    assert envelope_rate([(1.0, 5.0)]) is None and envelope_rate([(1.0, 5.0), (1.0, 6.0)]) is None


def test_a_jittered_honest_stream_is_accepted_apart_from_the_reordered_stamps():
    rejected: Counter[str] = Counter()
    clock = ClockBelief(confirm_s=1.0, min_messages=5, rejected=rejected)
    stream = jittered_stream(120.0)
    newest, accepted = float("-inf"), 0
    for boot, arrival in stream:
        in_order = boot > newest
        newest = max(newest, boot)
        t = clock.stamp(boot, arrival)
        assert (t is not None) == in_order, (boot, arrival, dict(rejected))  # only the overtaken ones dropped
        accepted += t is not None
    assert clock.rate == 1.0 and clock.reboots == 0 and clock.offset_s == 0.0
    assert set(rejected) == {"autopilot_clock_went_backwards"} and accepted > 0.8 * len(stream)
    assert 0.03 < clock.jitter_s < MAX_JITTER_WIDEN_S  # RFC 3550's estimate of +-100 ms: about 67 ms


def test_on_a_jittered_link_a_single_forged_stamp_is_still_refused_and_moves_nothing():
    rejected: Counter[str] = Counter()
    clock = ClockBelief(confirm_s=1.0, min_messages=5, rejected=rejected)
    stream = jittered_stream(60.0)
    forged_at = {200, 300, 400}
    for k, (boot, arrival) in enumerate(stream):
        if k in forged_at:
            before = (clock.autopilot_t, clock.offset_s, clock.floor_t + (arrival - clock.floor_at) * clock.rate)
            sent_now = 300.0 + arrival  # the autopilot's clock at this instant
            assert clock.stamp(sent_now + 0.3, arrival) is None  # 0.3 s ahead of the autopilot's clock
            assert clock.stamp(sent_now - 10.0, arrival) is None  # 10 s behind: a "reboot"
            after = (clock.autopilot_t, clock.offset_s, clock.floor_t + (arrival - clock.floor_at) * clock.rate)
            assert after == before
        clock.stamp(boot, arrival)
    assert clock.reboots == 0 and clock.offset_s == 0.0
    assert rejected["autopilot_clock_ahead"] == len(forged_at)
    assert rejected["autopilot_reboot_unconfirmed"] + rejected["autopilot_clock_unconfirmed"] >= len(forged_at)


def test_frames_forged_inside_the_band_cannot_ratchet_the_floor_faster_than_crystal_drift():
    clock = ClockBelief(confirm_s=1.0, min_messages=5)
    for boot, arrival in jittered_stream(10.0):
        clock.stamp(boot, arrival)
    line = lambda now: clock.floor_t + clock.rate * (now - clock.floor_at)  # noqa: E731
    start_at, floor_moved_at = 10.5, clock.floor_at
    start = line(start_at)
    for k in range(200):  # 20 s of frames, each just inside the band above the floor
        now = start_at + 0.1 * k
        clock.stamp(line(now) + clock.tolerance_s + clock.band_widening() - 1e-6, now)
    end = start_at + 20.0
    assert 0.0 < line(end) - (start + 20.0) <= MAX_DRIFT * (end - floor_moved_at) + 1e-9
