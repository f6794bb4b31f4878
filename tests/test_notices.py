"""guardian/mavlink/notices.py: the first of a cause said at once, the rest counted and said once an interval."""

import pytest

from guardian.mavlink.notices import NoticeLimiter


def test_one_notice_per_cause_per_interval_with_the_counts():
    limiter = NoticeLimiter(interval_s=5.0)
    assert limiter.count("bad_signature", 0.0) == "bad_signature: 1"
    assert [limiter.count("bad_signature", 0.001 * k) for k in range(1, 1000)] == [None] * 999
    assert limiter.count("unsigned", 1.0) == "unsigned: 1"  # another cause has its own interval
    assert limiter.due(4.9) == []
    assert limiter.due(5.0) == ["bad_signature: 999 more in 5 s (1000 in all)"]
    assert limiter.due(6.0) == []  # nothing unsaid
    assert limiter.count("bad_signature", 12.0, n=3) == "bad_signature: 3 more in 7 s (1003 in all)"
    assert limiter.totals == {"bad_signature": 1003, "unsigned": 1}


def test_a_clock_that_went_back_says_at_once_rather_than_never():
    limiter = NoticeLimiter(interval_s=5.0)
    limiter.count("replay", 100.0)
    assert limiter.count("replay", 3.0) == "replay: 1 more in 0 s (2 in all)"


def test_the_interval_must_be_positive():
    with pytest.raises(ValueError, match="positive"):
        NoticeLimiter(interval_s=0)


def test_the_notice_budget_holds_back_a_flood_but_never_a_critical_notice_for_warnings():
    from guardian.mavlink.notices import CAUSE_BURST, NoticeBudget, notice_cause

    assert notice_cause("battery 50 % -> 0 %, held") == notice_cause("battery 40 % -> 3 %, held") == "battery"
    assert notice_cause("evade (risk 31.2, threat adsb:abc123)") == "evade"
    budget = NoticeBudget(cause_period_s=5.0)
    allowed = [budget.allow(f"autopilot link refused thing {k}", "warning", 0.0) for k in range(1000)]
    assert sum(allowed) == CAUSE_BURST  # one cause: its burst, the rest held back
    assert budget.allow("degraded: own-state telemetry stale", "critical", 0.0)  # a budget of its own
    assert budget.summary(0.0) == f"{1000 - CAUSE_BURST} notices held back in 0 s: autopilot link refused thing x997"
    assert budget.summary(0.0) is None  # said once
    assert budget.allow("autopilot link refused thing", "warning", 5.0)  # one more per cause period
