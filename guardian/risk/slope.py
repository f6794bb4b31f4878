"""Slopes of a sampled signal over a window of n samples (the paper's eq. 5, and the slopes inside eq. 8 and 10)."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from guardian.config import WindowConfig


def _spreads(times: Sequence[float], values: Sequence[float]) -> tuple[float, float, float]:
    """(sum (t-mu_t)(v-mu_v), sum (t-mu_t)^2, sum (v-mu_v)^2) over the window."""
    n = len(times)
    mean_t = sum(times) / n
    mean_v = sum(values) / n
    co = sum((t - mean_t) * (v - mean_v) for t, v in zip(times, values))
    return co, sum((t - mean_t) ** 2 for t in times), sum((v - mean_v) ** 2 for v in values)


def ols_slope(times: Sequence[float], values: Sequence[float]) -> float:
    """Least-squares slope of values against times: sum((t-mu_t)(v-mu_v)) / sum((t-mu_t)^2).

    This is what the authors' code computed (docs/paper-model.md, "What the authors' code actually computed");
    zero when the times do not spread.
    """
    co, spread_t, _ = _spreads(times, values)
    return co / spread_t if spread_t else 0.0


def printed_slope(times: Sequence[float], values: Sequence[float]) -> float:
    """The paper's eq. 5 as printed: sum((s-mu_s)(t-mu_t)) / sum((s-mu_s)^2); zero for a flat signal."""
    co, _, spread_v = _spreads(times, values)
    return co / spread_v if spread_v else 0.0


class SlopeWindow:
    """Samples a signal every ``period_s`` and holds the slope of its latest window.

    ``sliding``: the slope of the last n samples, refreshed at every sample.
    ``block``: non-overlapping blocks of n samples; the slope changes only when a
    block completes (the authors' code, where each term updated every 5-6 s).
    Until the first window is full the slope is 0.
    """

    __slots__ = ("samples", "period_s", "block", "slope_of", "index_axis", "times", "values", "next_due", "slope")

    def __init__(self, config: WindowConfig):
        self.samples = config.samples
        self.period_s = config.period_s
        self.block = config.window == "block"
        self.slope_of = ols_slope if config.slope == "ols" else printed_slope
        self.index_axis = config.time_axis == "sample_index"
        self.times: deque[float] = deque(maxlen=self.samples)
        self.values: deque[float] = deque(maxlen=self.samples)
        self.next_due: float | None = None
        self.slope = 0.0

    def due(self, t: float) -> bool:
        return self.next_due is None or t >= self.next_due - 1e-9

    def prefill_zeros(self, before: float, count: int | None = None) -> None:
        """Put ``count`` zero samples (None: all but the last slot) one period apart, ending a period before ``before``.

        This is the window the authors' code had when the first real reading
        arrived: the reading was 0 until then. With every slot but one filled the
        first real sample lands last in a full window (docs/paper-model.md, "What the authors' code actually computed");
        with fewer, further along in it.
        """
        for k in range(self.samples - 1 if count is None else count, 0, -1):
            self.add(before - k * self.period_s, 0.0)
        self.next_due = before

    def add(self, t: float, value: float) -> None:
        """Record a sample taken at ``t`` and schedule the next one a period later."""
        self.times.append(t)
        self.values.append(value)
        self.next_due = t + self.period_s if self.next_due is None else max(self.next_due + self.period_s, t)
        if len(self.values) < self.samples:
            return
        times = range(1, self.samples + 1) if self.index_axis else self.times
        self.slope = self.slope_of(times, self.values)
        if self.block:
            self.times.clear()
            self.values.clear()
