"""The paper's four risk factors (section 4.1), one small class each.

Each factor is fed timestamped readings through ``observe`` and asked for its
unweighted score r_i through ``score``. Readings arrive as often as telemetry
does; a factor keeps a sample only when its own period says one is due.
"""

from __future__ import annotations

from collections.abc import Callable

from guardian.config import ApproachSpeedConfig, BatteryFactorConfig, SlopeFactorConfig
from guardian.risk.slope import SlopeWindow

#: Readings closer than this are treated as this close, so 100/d stays finite.
MIN_DISTANCE_M = 0.01


def distance_score(distance_m: float) -> float:
    """s(t) = 100 / d(t), the paper's eq. 4."""
    return 100.0 / max(distance_m, MIN_DISTANCE_M)


def sound_pressure(distance_m: float) -> float:
    """p(t) = 60 / d(t), the paper's eq. 7 (free-field, no reflections or occlusion)."""
    return 60.0 / max(distance_m, MIN_DISTANCE_M)


class SlopeFactor:
    """r = beta * max(0, slope of signal(d) over the window): r_d (eq. 5-6) and r_p (eq. 8).

    With ``startup_jump`` the window starts as the authors' code would have had
    it if the signal read 0 until the first reading: ``startup_zeros`` zeros
    (default all but one slot) ahead of it (see SlopeWindow.prefill_zeros).
    """

    __slots__ = ("name", "weight", "beta", "signal", "window", "awaiting_first", "startup_zeros")

    def __init__(self, name: str, config: SlopeFactorConfig, signal: Callable[[float], float]):
        self.name = name
        self.weight = config.weight
        self.beta = config.beta
        self.signal = signal
        self.window = SlopeWindow(config)
        self.awaiting_first = config.startup_jump
        self.startup_zeros = config.startup_zeros

    def observe(self, t: float, distance_m: float) -> bool:
        """Take a sample if one is due; True if the score may have changed."""
        if self.awaiting_first:
            self.awaiting_first = False
            self.window.prefill_zeros(before=t, count=self.startup_zeros)
        if self.window.due(t):
            self.window.add(t, self.signal(distance_m))
            return True
        return False

    def score(self) -> float:
        return self.beta * max(0.0, self.window.slope)


class ApproachSpeedFactor:
    """r_v = beta_v * max(0, slope of v), v(t) = (d(t2) - d(t1)) / period (eq. 9-10).

    ``speed_sign = "closing"`` takes v = (d(t1) - d(t2)) / period instead, and ``speed_divisor_s``
    divides by that instead of the period (the samples stay ``period_s`` apart). With
    ``startup_jump`` the factor behaves as the authors' code did: the distance
    read 0 until the first real reading, so the first v sample is the jump
    +-d0 / period, preceded in its window by ``startup_zeros`` zero speeds
    (default all but one slot, so the jump closes the window).
    """

    __slots__ = ("name", "weight", "beta", "window", "period_s", "divisor_s", "previous_m", "startup_jump",
                 "startup_zeros", "closing")

    def __init__(self, config: ApproachSpeedConfig):
        self.name = "approach_speed"
        self.weight = config.weight
        self.beta = config.beta
        self.window = SlopeWindow(config)
        self.period_s = config.period_s
        self.divisor_s = config.period_s if config.speed_divisor_s is None else config.speed_divisor_s
        self.previous_m: float | None = None
        self.startup_jump = config.startup_jump
        self.startup_zeros = config.startup_zeros
        self.closing = config.speed_sign == "closing"

    def observe(self, t: float, distance_m: float) -> bool:
        """Take a sample if one is due; True if the score may have changed."""
        if self.previous_m is None and self.startup_jump:
            self._prefill_zero_readings(before=t)
        if not self.window.due(t):
            return False
        if self.previous_m is None:
            self.window.next_due = t + self.period_s  # one distance gives no speed yet
        elif self.closing:
            self.window.add(t, (self.previous_m - distance_m) / self.divisor_s)
        else:
            self.window.add(t, (distance_m - self.previous_m) / self.divisor_s)
        self.previous_m = distance_m
        return True

    def _prefill_zero_readings(self, before: float) -> None:
        # Zero speeds, and the distance still reading 0: the first real
        # reading then becomes the jump (d0 - 0) / period in the window.
        self.window.prefill_zeros(before, self.startup_zeros)
        self.previous_m = 0.0

    def score(self) -> float:
        return self.beta * max(0.0, self.window.slope)


class BatteryFactor:
    """r_b = beta_b * b, b = 100 - remaining % (eq. 11-12: b(t) = 100 - (B_TOTAL - t phi) / 6)."""

    __slots__ = ("name", "weight", "beta", "used_pct")

    def __init__(self, config: BatteryFactorConfig):
        self.name = "battery"
        self.weight = config.weight
        self.beta = config.beta
        self.used_pct = 0.0

    def observe(self, remaining_pct: float) -> bool:
        """Record the charge; True if the score changed."""
        used = 100.0 - min(100.0, max(0.0, remaining_pct))
        changed = used != self.used_pct
        self.used_pct = used
        return changed

    def score(self) -> float:
        return self.beta * self.used_pct
