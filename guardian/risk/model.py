"""Total risk r_TOTAL = sum_i w_i r_i (the paper's eq. 1-2), over every threat in view.

Environment factors (distance, sound, approach speed) are kept per threat;
the internal factor (battery) once for the rover. With several threats the
most threatening one counts: r_TOTAL = max over threats of its weighted
environment factors, plus the weighted internal factors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from guardian.config import RiskConfig
from guardian.risk.factors import ApproachSpeedFactor, BatteryFactor, SlopeFactor, distance_score, sound_pressure
from guardian.risk.prediction import ClosingFactor, Kinematics


@dataclass(frozen=True, slots=True)
class RiskAssessment:
    t: float
    total: float
    threat_id: str | None  # the threat that dominates, if any
    contributions: dict[str, float] = field(default_factory=dict)  # w_i * r_i by factor name


class ThreatFactors:
    """The environment factors of one threat."""

    __slots__ = ("factors", "closing", "last_seen_t", "distance_m", "_weighted")

    def __init__(self, config: RiskConfig, start_t: float):
        factors: list[SlopeFactor | ApproachSpeedFactor] = []
        if config.distance.enabled:
            factors.append(SlopeFactor("distance", config.distance, distance_score))
        if config.sound.enabled:
            factors.append(SlopeFactor("sound", config.sound, sound_pressure))
        if config.approach_speed.enabled:
            factors.append(ApproachSpeedFactor(config.approach_speed))
        self.factors = tuple(factors)
        self.closing = ClosingFactor(config.closing) if config.closing.enabled else None
        self.last_seen_t = start_t
        self.distance_m = float("inf")
        # (weighted(), its sum) until a factor samples again: the battery changes every decision, the
        # paper's windows only every period_s, so most assessments would add up the same scores.
        self._weighted: tuple[dict[str, float], float] | None = None

    def observe(self, t: float, distance_m: float, kinematics: Kinematics | None = None) -> bool:
        """Feed every factor; True if any took a sample (the closing factor, when on, takes one every time)."""
        self.last_seen_t = t
        self.distance_m = distance_m
        sampled = False
        for factor in self.factors:
            sampled = factor.observe(t, distance_m) or sampled
        if self.closing is not None:
            self.closing.observe(t, kinematics)
            sampled = True
        if sampled:
            self._weighted = None
        return sampled

    def weighted(self) -> dict[str, float]:
        """w_i * r_i by factor name: the same dict until a factor samples again (read it, do not change it)."""
        return self._parts_and_subtotal()[0]

    def subtotal(self) -> float:
        """The sum of weighted()."""
        return self._parts_and_subtotal()[1]

    def _parts_and_subtotal(self) -> tuple[dict[str, float], float]:
        if self._weighted is None:
            parts = {factor.name: factor.weight * factor.score() for factor in self.factors}
            if self.closing is not None:
                parts[self.closing.name] = self.closing.weight * self.closing.score()
            self._weighted = (parts, sum(parts.values()))
        return self._weighted


class RiskModel:
    def __init__(self, config: RiskConfig, start_t: float = 0.0):
        self.config = config
        self.start_t = start_t
        self.threats: dict[str, ThreatFactors] = {}
        self.battery = BatteryFactor(config.battery) if config.battery.enabled else None
        # Scores change only when a factor samples; until then the last assessment stands.
        self._changed = True
        self._last: RiskAssessment | None = None

    def observe_threat(self, threat_id: str, t: float, distance_m: float, kinematics: Kinematics | None = None) -> None:
        """A threat's distance d(t), and its motion when a track knows it (for the closing factor)."""
        threat = self.threats.get(threat_id)
        if threat is None:
            threat = self.threats[threat_id] = ThreatFactors(self.config, self.start_t)
            self._changed = True
            if len(self.threats) > self.config.max_threats:
                # Full (threats that left the view are kept threat_timeout_s): the one unseen longest goes.
                others = (tid for tid in self.threats if tid != threat_id)
                del self.threats[min(others, key=lambda tid: self.threats[tid].last_seen_t)]
        if threat.observe(t, distance_m, kinematics):
            self._changed = True

    def observe_battery(self, remaining_pct: float) -> None:
        if self.battery is not None and self.battery.observe(remaining_pct):
            self._changed = True

    def forget_stale(self, t: float) -> list[str]:
        """Drop threats unseen for ``threat_timeout_s``; returns their ids."""
        stale = [tid for tid, threat in self.threats.items() if t - threat.last_seen_t > self.config.threat_timeout_s]
        for threat_id in stale:
            del self.threats[threat_id]
            self._changed = True
        return stale

    def forget(self, threat_ids: list[str]) -> None:
        """Drop these threats now (the threat picture let them go: beyond its cap)."""
        for threat_id in threat_ids:
            if self.threats.pop(threat_id, None) is not None:
                self._changed = True

    def assess(self, t: float) -> RiskAssessment:
        last = self._last
        if not self._changed and last is not None:
            return RiskAssessment(t, last.total, last.threat_id, last.contributions)
        self._changed = False
        self._last = self._assess(t)
        return self._last

    def _assess(self, t: float) -> RiskAssessment:
        worst_id, worst, worst_parts = None, 0.0, {}
        for threat_id, threat in self.threats.items():
            parts, subtotal = threat.weighted(), threat.subtotal()
            if worst_id is None or subtotal > worst:
                worst_id, worst, worst_parts = threat_id, subtotal, parts
        contributions = dict(worst_parts)
        if self.battery is not None:
            contributions["battery"] = self.battery.weight * self.battery.score()
        return RiskAssessment(t, worst + contributions.get("battery", 0.0), worst_id, contributions)
