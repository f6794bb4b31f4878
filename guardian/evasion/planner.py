"""EvadePlanner: the decision of behaviour ``evade``, and the little state it keeps between decisions.

Each decision takes the first of these that applies (the project's issue 11):

0. Stay: inside a hideaway (within ``refuge_radius_m``) while any threat is within
   ``refuge_stay_m``: Hold.
1. Race to the goal: if the rover, turning in place and then driving at the evade speed,
   passes every point of the straight path to the delivery goal at least ``race_margin_s``
   before any threat could get there (guardian/evasion/race.py), it drives on to the goal.
2. Hideaway: else the nearest hideaway it wins the race to, the same way
   (guardian/evasion/refuge.py: its dominance region, bounded by the Apollonius circle).
3. Heading bands: else the safe candidate heading nearest the goal's bearing, or with no
   goal, the one keeping the largest predicted separation (guardian/evasion/bands.py, after
   DAIDALUS track bands); target ``leg_m`` along it, or the goal itself when it lies on that
   heading short of the leg's end. If no heading is safe: the goal, then the nearest
   hideaway, if the rover still gets there first (a lead short of the margin but not
   negative); else the heading with the largest separation (ties: the latest capture).
4. Held choice: a choice is kept for ``replan_s`` while it stays safe (re-checked every
   decision: one race or one heading's rollout); after that it gives way to a new one that
   is strictly preferred (the goal, a hideaway), clearly safer (by ``switch_margin_m``), or
   a safe heading nearer the goal's bearing that clears the safe separation by
   ``switch_margin_m``; when it becomes unsafe it gives way at once. A race being run stays
   "safe" while its lead is above race_margin_s - race_hysteresis_s (a Schmitt trigger: won
   at the margin, lost only well below it), unless a threat can reach the rover before its
   turn in place ends, which no hysteresis excuses. Hysteresis keeps the rover from dithering
   at a band's edge or round the race margin: every change of course is a turn in place,
   standing still. Between two unsafe headings the fresh one is taken when it is clearly
   safer, or predicted caught later, or out of the threat's reach sooner, by ``check_s``.

Everything is a function of the arguments and of the choice held; no clock, no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from guardian.config import EvadeConfig
from guardian.evasion.bands import (
    candidate_headings, choose_heading, first_time_below, predicted_separations, time_within,
)
from guardian.evasion.models import RoverModel, ThreatArrays, ThreatEstimate, ThreatModel, threat_arrays, wrap_angle
from guardian.evasion.race import race
from guardian.evasion.refuge import any_threat_within, occupied_refuge
from guardian.events import Behaviour, GoTo, Hold, Intent, Vec2
from guardian.geometry import bearing, nearest, offset

#: Why the last choice was made, as recorded in the decision log.
REASONS = ("race_goal", "refuge", "refuge_stay", "band", "no_safe_band")
BAND_REASONS = frozenset({"band", "no_safe_band"})


@dataclass(frozen=True, slots=True)
class EvadeChoice:
    reason: str  # one of REASONS
    target: Vec2  # where the rover is sent (refuge_stay: the hideaway it holds in)
    heading: float  # its course: the band's heading, or the bearing to the target when chosen
    safe: bool  # race won by the margin, or separation >= safe_separation_m
    t: float  # when it was chosen, or last confirmed after replan_s
    index: int | None = None  # band: which candidate heading
    separation_m: float | None = None  # band: predicted minimum separation (inf: no threat)
    lead_s: float | None = None  # race: the rover's smallest lead over any threat (inf: no threat)
    # band, when no heading is safe: predicted time to capture (inf: none) and time within the capture radius
    capture_s: float | None = None
    exposure_s: float | None = None


class EvadePlanner:
    """Intents for behaviour ``evade``; ``last_reason`` says why the last one was chosen."""

    def __init__(self, config: EvadeConfig, speed_mps: float):
        self.config = config
        self.speed_mps = speed_mps
        self.rover = RoverModel(speed_mps, config.turn_rate_radps, config.heading_tolerance_rad)
        self.threat_model = ThreatModel(config.threat_speed_mps, config.threat_turn_rate_radps, config.capture_radius_m)
        self.headings = candidate_headings(config.headings)
        self.choice: EvadeChoice | None = None
        self.last_reason: str | None = None
        self._bands: np.ndarray | None = None  # every heading's separation profile, when this decision computed it
        self.checked_t = -math.inf  # when the choice in force was last computed or re-checked ...
        self.checked_count = -1  # ... and against how many threats

    def reset(self) -> None:
        """Evade has ended: the next time it starts, it starts afresh."""
        self.choice, self.last_reason = None, None
        self.checked_t, self.checked_count = -math.inf, -1

    def plan(
        self, t: float, rover: Vec2, heading: float, goal: Vec2 | None, refuges: Sequence[Vec2],
        threats: Sequence[ThreatEstimate], force_replan: bool = False,
    ) -> list[Intent]:
        """One decision. ``force_replan`` ignores the hold time (the benchmark computes the bands every call)."""
        self._bands = None
        shelters = tuple(refuges) if self.config.refuges_shelter else ()
        choice = self._decide(t, rover, heading, goal, shelters, threats, force_replan)
        self.choice, self.last_reason = choice, choice.reason
        if choice.reason == "refuge_stay":
            return [Hold(Behaviour.EVADE)]
        return [GoTo(choice.target, self.speed_mps, Behaviour.EVADE)]

    def describe(self) -> dict:
        """The choice in force as a JSON-ready dict, for the core's decision record."""
        choice = self.choice
        if choice is None:
            return {"reason": None}
        return {
            "reason": choice.reason,
            "target": list(choice.target),
            "heading_rad": choice.heading,
            "safe": choice.safe,
            "separation_m": _finite_or_none(choice.separation_m),
            "lead_s": _finite_or_none(choice.lead_s),
            "since_t": choice.t,
        }

    # ------------------------------------------------------------ the decision

    def _decide(self, t, rover, heading, goal, refuges, estimates: Sequence[ThreatEstimate],
                force_replan) -> EvadeChoice:
        config = self.config
        # The threats as arrays only once a prediction needs them: most decisions keep a choice
        # checked a moment ago, and building the arrays would cost more than the rest of them.
        threats: ThreatArrays | None = None
        inside = occupied_refuge(rover, refuges, config.refuge_radius_m)
        if inside is not None:
            threats = threat_arrays(estimates, self.threat_model)
            if any_threat_within(rover, threats, config.refuge_stay_m):
                return EvadeChoice("refuge_stay", inside, heading, True, t)
        count = len(estimates)
        held = self.choice if self._still_applies(self.choice, goal, refuges) else None
        # An unsafe choice (no safe heading) is not held: it is weighed against a fresh one every time.
        if held is not None and held.safe and not force_replan and t - held.t < config.replan_s:
            if t - self.checked_t < config.check_s and count == self.checked_count:
                return held  # checked a moment ago, against as many threats as now
            if threats is None:
                threats = threat_arrays(estimates, self.threat_model)
            self.checked_t, self.checked_count = t, threats.count
            held_now = self._reassess(held, rover, heading, threats)
            if held_now.safe:
                return held_now
        if threats is None:
            threats = threat_arrays(estimates, self.threat_model)
        self.checked_t, self.checked_count = t, threats.count
        fresh = self._fresh(t, rover, heading, goal, refuges, threats)
        if held is None or fresh.reason not in BAND_REASONS:
            return fresh  # nothing held, or a race to the goal or a hideaway: preferred to any heading
        return self._held_or_fresh(self._reassess(held, rover, heading, threats), fresh, t, rover, goal)

    def _fresh(self, t, rover, heading, goal, refuges, threats: ThreatArrays) -> EvadeChoice:
        config = self.config
        goal_race = None if goal is None else self._race(rover, heading, goal, threats)
        if goal_race is not None and goal_race.won:
            return EvadeChoice("race_goal", goal, bearing(rover, goal), True, t, lead_s=goal_race.lead_s)
        races = {refuge: self._race(rover, heading, refuge, threats) for refuge in refuges}
        hideaway = nearest(rover, [refuge for refuge, result in races.items() if result.won])
        if hideaway is not None:
            return EvadeChoice("refuge", hideaway, bearing(rover, hideaway), True, t, lead_s=races[hideaway].lead_s)
        profile = self._bands = self._profile(rover, heading, self.headings, threats)
        separations = profile.min(axis=0)
        # Only when no heading is safe can separations tie (all captured, at 0): then the latest capture
        # decides, then the shortest time within reach.
        any_safe = bool((separations >= config.safe_separation_m).any())
        captures = exposures = None
        if not any_safe:
            captures = first_time_below(profile, config.capture_radius_m, config.step_s)
            exposures = time_within(profile, config.capture_radius_m, config.step_s)
        preferred = None if goal is None else bearing(rover, goal)
        pick = choose_heading(
            self.headings, separations, config.safe_separation_m, preferred, heading, captures, exposures
        )
        if not pick.safe:
            # No heading keeps its separation: a place the rover still gets to first, if short of the
            # margin, beats a heading predicted to be caught (the goal first, then the nearest hideaway).
            if goal_race is not None and goal_race.lead_s >= 0.0:
                return EvadeChoice("race_goal", goal, bearing(rover, goal), False, t, lead_s=goal_race.lead_s)
            hideaway = nearest(rover, [refuge for refuge, result in races.items() if result.lead_s >= 0.0])
            if hideaway is not None:
                return EvadeChoice("refuge", hideaway, bearing(rover, hideaway), False, t,
                                   lead_s=races[hideaway].lead_s)
        target = offset(rover, pick.heading, config.leg_m)
        if goal is not None and math.dist(rover, goal) <= config.leg_m:
            # The goal lies on this heading (the candidate nearest its bearing) and short of the leg's end:
            # stop there rather than drive past the delivery.
            if abs(wrap_angle(pick.heading - preferred)) <= math.pi / config.headings + 1e-9:
                target = goal
        return EvadeChoice(
            "band" if pick.safe else "no_safe_band", target, pick.heading,
            pick.safe, t, index=pick.index, separation_m=pick.separation_m,
            capture_s=None if captures is None else float(captures[pick.index]),
            exposure_s=None if exposures is None else float(exposures[pick.index]),
        )

    def _held_or_fresh(self, held: EvadeChoice, fresh: EvadeChoice, t, rover, goal) -> EvadeChoice:
        """After replan_s, or once the held choice is unsafe, with a heading as the fresh choice:
        which of the two to follow (the hysteresis)."""
        switch = self.config.switch_margin_m
        if held.reason not in BAND_REASONS:
            # A race that still holds would have been the fresh choice; one that is lost gives way.
            return fresh if not held.safe else self._confirm(held, t, rover, goal)
        if fresh.index == held.index:
            return self._confirm(held, t, rover, goal)
        if not held.safe:
            if fresh.safe or fresh.separation_m >= held.separation_m + switch or _escapes_sooner(fresh, held,
                                                                                               self.config.check_s):
                return fresh
            return self._confirm(held, t, rover, goal)  # nothing safe: no dithering between unsafe headings
        if fresh.separation_m >= held.separation_m + switch:
            return fresh
        if goal is not None and fresh.safe and fresh.separation_m >= self.config.safe_separation_m + switch:
            towards_goal = bearing(rover, goal)
            if abs(wrap_angle(fresh.heading - towards_goal)) < abs(wrap_angle(held.heading - towards_goal)):
                return fresh
        return self._confirm(held, t, rover, goal)

    def _confirm(self, held: EvadeChoice, t: float, rover: Vec2, goal: Vec2 | None) -> EvadeChoice:
        """Keep the held choice for another replan_s; a band's leg moves on before the rover gets to its end."""
        leg = self.config.leg_m
        if held.reason in BAND_REASONS and held.target != goal and math.dist(rover, held.target) < leg / 2:
            return replace(held, t=t, target=offset(rover, held.heading, leg))
        return replace(held, t=t)

    def _reassess(self, held: EvadeChoice, rover, heading, threats: ThreatArrays) -> EvadeChoice:
        """The held choice judged on the present positions."""
        if held.reason not in BAND_REASONS:
            result = self._race(rover, heading, held.target, threats)
            # race_hysteresis_s beyond the margin keeps a race the model predicts lost by a little, as
            # the model is cautious about the path ahead; but not one lost where the rover stands: a
            # threat that reaches it before its turn in place ends catches it turning (a rover that
            # was held still, as the paper's for its first 13 s, then turns towards a goal behind it).
            keeps = (result.lead_s >= self.config.race_margin_s - self.config.race_hysteresis_s
                     and result.start_lead_s >= 0.0)
            return replace(held, safe=keeps, lead_s=result.lead_s)
        config = self.config
        if self._bands is not None:
            profile = self._bands[:, held.index : held.index + 1]
        else:
            profile = self._profile(rover, heading, np.array([held.heading]), threats)
        separation = float(profile.min())
        safe = separation >= config.safe_separation_m
        capture = exposure = None
        if not safe:
            capture = float(first_time_below(profile, config.capture_radius_m, config.step_s)[0])
            exposure = float(time_within(profile, config.capture_radius_m, config.step_s)[0])
        return replace(held, reason="band" if safe else "no_safe_band", safe=safe, separation_m=separation,
                       capture_s=capture, exposure_s=exposure)

    @staticmethod
    def _still_applies(held: EvadeChoice | None, goal: Vec2 | None, refuges: tuple[Vec2, ...]) -> bool:
        """False when the held choice's place has gone: a new goal, a hideaway no longer listed, a stay ended."""
        if held is None or held.reason == "refuge_stay":
            return False
        if held.reason == "race_goal":
            return held.target == goal
        if held.reason == "refuge":
            return held.target in refuges
        return True

    def _race(self, rover, heading, target, threats: ThreatArrays):
        config = self.config
        return race(rover, heading, target, threats, self.rover, self.threat_model, config.race_margin_s,
                    config.race_sample_m)

    def _profile(self, rover, heading, headings: np.ndarray, threats: ThreatArrays) -> np.ndarray:
        """Each heading's predicted separation at each step, (steps, headings)."""
        config = self.config
        return predicted_separations(rover, heading, headings, threats, self.rover, self.threat_model,
                                     config.horizon_s, config.step_s, config.leg_m)


def _escapes_sooner(fresh: EvadeChoice, held: EvadeChoice, by_s: float) -> bool:
    """Between two unsafe headings: the fresh one is predicted caught later, or out of reach sooner, by ``by_s``.

    Without this a heading chosen while the rover could not move (held still, as the paper's
    rover for its first 13 s) is kept when it finally can, though the threat now sits beside it
    and another heading leaves its reach at once.
    """
    if None in (fresh.capture_s, held.capture_s, fresh.exposure_s, held.exposure_s):
        return False
    if math.isfinite(held.capture_s) and fresh.capture_s >= held.capture_s + by_s:
        return True
    return fresh.capture_s >= held.capture_s and fresh.exposure_s + by_s <= held.exposure_s


def _finite_or_none(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


__all__ = ["BAND_REASONS", "REASONS", "EvadeChoice", "EvadePlanner"]
