"""Behaviours as navigation intents (paper section 4.2).

- goal: hand the rover back to its task (drive to the delivery goal at v).
- flee: drive to the delivery goal at the escape speed 2v.
- protean: sub-goals on randomized headings that avoid the pursuer, at 2v
  (protean flight after Araiza-Illan et al. 2012).
- refuge: drive to the nearest hideaway at 2v.
- thanatosis: hold still.
- autotomy: release the parcel (once), then flee.
- evade (not in the paper): race the threats to the goal or a hideaway, else steer by
  heading bands (guardian/evasion), at behaviours.evade.speed_mps.
Randomness comes from the generator passed in, never from a global.
"""

from __future__ import annotations

import math

import numpy as np

from guardian.config import BehaviourConfig
from guardian.evasion import EvadePlanner, ThreatEstimate
from guardian.events import Behaviour, GoTo, Hold, Intent, ReleaseParcel, ResumeTask, Vec2
from guardian.geometry import angle_between, bearing, nearest, offset


class BehaviourPlanner:
    """Turns the trigger's behaviour into intents; keeps protean sub-goals and the parcel state."""

    def __init__(self, config: BehaviourConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.subgoal: Vec2 | None = None
        self.subgoal_t = -math.inf
        self.parcel_released = False
        self.protean_entries = 0  # how often protean flight was (re-)triggered
        self.last_behaviour = Behaviour.GOAL
        self.evade = EvadePlanner(config.evade, config.evade_speed_mps)

    def plan(
        self,
        behaviour: Behaviour,
        t: float,
        rover: Vec2,
        threat: Vec2 | None,
        goal: Vec2 | None,
        refuges: tuple[Vec2, ...],
        heading: float = 0.0,
        threats: tuple[ThreatEstimate, ...] = (),
    ) -> list[Intent]:
        """Intents for ``behaviour``. ``threat`` is the most threatening one; evade alone also uses
        the rover's ``heading`` and every threat in ``threats``."""
        escape = self.config.escape_speed_mps
        if behaviour is Behaviour.PROTEAN and self.last_behaviour is not Behaviour.PROTEAN:
            self.protean_entries += 1
        self.last_behaviour = behaviour
        if behaviour is not Behaviour.PROTEAN:
            self.subgoal = None
        if behaviour is Behaviour.EVADE:
            return self.evade.plan(t, rover, heading, goal, refuges, threats)
        self.evade.reset()
        if behaviour is Behaviour.GOAL:
            return [ResumeTask()]
        if behaviour is Behaviour.THANATOSIS:
            return [Hold()]
        if behaviour is Behaviour.PROTEAN:
            protean = self.config.protean
            if protean.speed_doubling:
                escape *= 2 ** min(self.protean_entries - 1, protean.max_doublings)
            return [GoTo(self._protean_subgoal(t, rover, threat, goal), escape, behaviour)]
        if behaviour is Behaviour.REFUGE:
            hideaway = self._refuge(rover, threat, refuges)
            if hideaway is not None:
                return [GoTo(hideaway, escape, behaviour)]
            # No hideaway known, or none safe to reach: fleeing is the closest thing to hiding.
        intents: list[Intent] = []
        if behaviour is Behaviour.AUTOTOMY and self.config.autotomy_allowed and not self.parcel_released:
            self.parcel_released = True
            intents.append(ReleaseParcel())
        intents.append(GoTo(self._escape_target(rover, threat, goal), escape, behaviour))
        return intents

    def _refuge(self, rover: Vec2, threat: Vec2 | None, refuges: tuple[Vec2, ...]) -> Vec2 | None:
        if self.config.refuge_choice == "nearest" or threat is None:
            return nearest(rover, refuges)
        cone = math.radians(self.config.protean.avoid_cone_deg)
        safe = tuple(
            place for place in refuges
            if math.dist(rover, place) < math.dist(threat, place)
            and angle_between(bearing(rover, place), bearing(rover, threat)) >= cone
        )
        return nearest(rover, safe)

    def _escape_target(self, rover: Vec2, threat: Vec2 | None, goal: Vec2 | None) -> Vec2:
        if goal is not None:
            return goal
        away = bearing(threat, rover) if threat is not None else 0.0
        return offset(rover, away, self.config.protean.step_m)

    def _protean_subgoal(self, t: float, rover: Vec2, threat: Vec2 | None, goal: Vec2 | None) -> Vec2:
        protean = self.config.protean
        reached = self.subgoal is not None and math.dist(rover, self.subgoal) <= protean.arrive_m
        if self.subgoal is None or reached or t - self.subgoal_t >= protean.replan_s:
            self.subgoal = offset(rover, self._protean_heading(rover, threat, goal), protean.step_m)
            self.subgoal_t = t
        return self.subgoal

    def _protean_heading(self, rover: Vec2, threat: Vec2 | None, goal: Vec2 | None) -> float:
        protean = self.config.protean
        threat_bearing = bearing(rover, threat) if threat is not None else None
        if goal is not None:
            base = bearing(rover, goal)
        else:
            base = threat_bearing + math.pi if threat_bearing is not None else 0.0
        spread = math.radians(protean.max_deviation_deg)
        cone = math.radians(protean.avoid_cone_deg)
        for _ in range(8):
            heading = base + self.rng.uniform(-spread, spread)
            if threat_bearing is None or angle_between(heading, threat_bearing) >= cone:
                return heading
        # Every draw pointed at the pursuer: run straight away from it.
        return threat_bearing + math.pi
