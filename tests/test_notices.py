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
