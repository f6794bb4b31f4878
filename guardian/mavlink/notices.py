"""One notice per cause per interval, however many packets give cause (sans-I/O: time is an argument).

Also the service's budget for every STATUSTEXT it sends (``NoticeBudget``): whatever the cause of a flood
of notices, the radio carries a bounded number of them, and the rest are said as one summary.

A flood of refused packets must not become a flood of STATUSTEXT and log
records: the first refusal of a kind is said at once, the ones after it are
counted, and their count is said when the interval has passed, at the next
refusal or at the next ``due(now)``. ``totals`` keeps every count by cause.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass

DEFAULT_INTERVAL_S = 5.0


@dataclass
class _Cause:
    said_at: float
    unsaid: int = 0  # counted since said_at


class NoticeLimiter:
    def __init__(self, interval_s: float = DEFAULT_INTERVAL_S):
        if not interval_s > 0:
            raise ValueError(f"a notice interval must be positive, not {interval_s}")
        self.interval_s = interval_s
        self.totals: Counter[str] = Counter()
        self._causes: dict[str, _Cause] = {}
        self._unsaid: set[str] = set()  # causes counted since they were last said

    def count(self, cause: str, now: float, n: int = 1) -> str | None:
        """Count ``n`` occurrences of ``cause``; the notice to give now, if one is due."""
        if n <= 0:
            return None
        self.totals[cause] += n
        state = self._causes.get(cause)
        if state is None:
            self._causes[cause] = _Cause(now)
            return f"{cause}: {n}"
        state.unsaid += n
        self._unsaid.add(cause)
        return self._say(cause, state, now)

    def due(self, now: float) -> list[str]:
        """Notices for causes counted but not said, whose interval has passed."""
        if not self._unsaid:
            return []  # the common case, asked at every packet
        notices = []
        for cause in sorted(self._unsaid):
            notice = self._say(cause, self._causes[cause], now)
            if notice is not None:
                notices.append(notice)
        return notices

    def _say(self, cause: str, state: _Cause, now: float) -> str | None:
        elapsed = now - state.said_at
        if elapsed < self.interval_s and elapsed >= 0:  # a clock that went back (replay of a bad log) says at once
            return None
        notice = f"{cause}: {state.unsaid} more in {max(elapsed, 0.0):.0f} s ({self.totals[cause]} in all)"
        state.said_at, state.unsaid = now, 0
        self._unsaid.discard(cause)
        return notice


class TokenBucket:
    """``burst`` at once, then one more every ``period_s``: a rate limit on the clock given (sans-I/O)."""

    __slots__ = ("burst", "period_s", "tokens", "at")

    def __init__(self, burst: float, period_s: float, now: float | None = None):
        self.burst, self.period_s = burst, period_s
        self.tokens, self.at = float(burst), now

    def take(self, now: float) -> bool:
        self._refill(now)
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False

    def has(self, now: float) -> bool:
        self._refill(now)
        return self.tokens >= 1.0

    def _refill(self, now: float) -> None:
        if self.at is not None and now > self.at:
            self.tokens = min(self.burst, self.tokens + (now - self.at) / self.period_s)
        if self.at is None or now > self.at:
            self.at = now  # a clock that went back (a bad log replayed) refills nothing


#: Per cause: three at once (a behaviour changing back and forth is said), then one per cause period.
CAUSE_BURST = 3
#: In all: ten at once, then one a second, for critical notices and for the others apart, so a flood of
#: warnings never holds back "degraded". A STATUSTEXT is 63 bytes: a 57,600 baud radio's budget survives.
TOTAL_BURST, TOTAL_PERIOD_S = 10, 1.0
#: Causes tracked one by one; beyond, they share one budget (memory stays bounded whatever the texts).
MAX_CAUSES = 64
_CAUSE_END = re.compile(r"[\d:(]")


def notice_cause(text: str) -> str:
    """What a notice is about: its text up to the first digit, colon or parenthesis ("battery 50 % -> 0 %"
    and "battery 40 % -> 0 %" are one cause; "evade (risk 31.2, threat ...)" is "evade")."""
    return _CAUSE_END.split(text, maxsplit=1)[0].strip()


class NoticeBudget:
    """Which notices go out as STATUSTEXT under a flood of them; the others are counted, and said as one summary.

    ``allow(text, severity, now)`` says whether a notice may go out now; ``summary(now)`` the one line
    for those held back, once the budget allows it.
    """

    def __init__(self, cause_period_s: float = DEFAULT_INTERVAL_S):
        self.cause_period_s = cause_period_s
        self.causes: dict[str, TokenBucket] = {}
        self.totals = {critical: TokenBucket(TOTAL_BURST, TOTAL_PERIOD_S) for critical in (True, False)}
        self.held_back: Counter[str] = Counter()  # by cause, since the last summary
        self._since: float | None = None

    def allow(self, text: str, severity: str, now: float) -> bool:
        cause = notice_cause(text)
        bucket = self.causes.get(cause)
        if bucket is None:
            if len(self.causes) >= MAX_CAUSES:
                cause = "other"
                bucket = self.causes.get(cause)
            if bucket is None:
                bucket = self.causes[cause] = TokenBucket(CAUSE_BURST, self.cause_period_s)
        total = self.totals[severity == "critical"]
        if bucket.has(now) and total.has(now):
            bucket.take(now)
            total.take(now)
            return True
        self.held_back[cause] += 1
        if self._since is None:
            self._since = now
        return False

    def summary(self, now: float) -> str | None:
        """The line for the notices held back, when the budget for one more has come back."""
        if not self.held_back or not self.totals[False].take(now):
            return None
        worst = ", ".join(f"{cause} x{n}" for cause, n in self.held_back.most_common(3))
        line = f"{sum(self.held_back.values())} notices held back in {max(now - self._since, 0.0):.0f} s: {worst}"
        self.held_back.clear()
        self._since = None
        return line
