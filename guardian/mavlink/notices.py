"""One notice per cause per interval, however many packets give cause (sans-I/O: time is an argument).

A flood of refused packets must not become a flood of STATUSTEXT and log
records: the first refusal of a kind is said at once, the ones after it are
counted, and their count is said when the interval has passed, at the next
refusal or at the next ``due(now)``. ``totals`` keeps every count by cause.
"""

from __future__ import annotations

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
