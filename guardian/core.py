"""GuardianCore: events in, intents out. No I/O, no clock, no global randomness.

``handle(event, now)`` is the whole interface. The daemon calls it with the
autopilot's clock, the campaign with simulated time, replay with log time;
the same events in the same order give the same intents.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import TYPE_CHECKING

import numpy as np

from guardian.behaviours import BehaviourPlanner
from guardian.config import GuardianConfig
from guardian.evasion import ThreatEstimate
from guardian.events import (
    Behaviour,
    Event,
    GoTo,
    Intent,
    MissionGoal,
    OwnState,
    Refuges,
    ReleaseParcel,
    ThreatDetection,
    ThreatPosition,
    Tick,
    Vec2,
    Vec3,
)
from guardian.risk import Kinematics, RiskAssessment, RiskModel
from guardian.threats import LatestReadings
from guardian.tracking.measurements import detection_position
from guardian.trigger import DONE, END, State, Trigger

if TYPE_CHECKING:
    from guardian.tracking.tracker import Tracker

#: Positions further than this from home are not a rover's or a nearby threat's (a corrupt value).
MAX_RANGE_M = 100_000.0


def plausible(values: tuple[float, ...]) -> bool:
    # abs(nan) <= x is False and abs(inf) <= x is False, so one comparison per value covers both.
    for v in values:
        if not abs(v) <= MAX_RANGE_M:
            return False
    return True


class GuardianCore:
    def __init__(self, config: GuardianConfig, rng: np.random.Generator, start_t: float = 0.0):
        self.config = config
        self.risk = RiskModel(config.risk, start_t)
        self.trigger = Trigger(config.trigger)
        self.planner = BehaviourPlanner(config.behaviours, rng)
        # Where the threats are: Kalman-filtered tracks, or (the paper's perfect sensing) the latest readings.
        risk = config.risk
        self.threats: Tracker | LatestReadings = LatestReadings(
            risk.threat_timeout_s, risk.max_threats, risk.max_threat_speed_mps, config.tracking.sigma_for)
        if config.tracking.enabled:
            from guardian.tracking.tracker import Tracker  # filterpy and scipy load only when tracking is on

            self.threats = Tracker(config.tracking, risk.max_threats)
        self.own: OwnState | None = None
        self.goal: Vec2 | None = None
        self.refuges: tuple[Vec2, ...] = ()
        self.assessment = RiskAssessment(start_t, 0.0, None, {})
        self.navigation: Intent | None = None  # the navigation intent last sent
        self.threat_positions: dict[str, Vec3] = {}  # as the last decision saw them
        self.decided_t = start_t  # time of the last decision
        self.evades = Behaviour.EVADE in config.trigger.enabled
        # The closing factor and evade's predictions need the threats' velocities; the paper's four factors do not.
        self.uses_motion = config.risk.closing.enabled or self.evades
        self.rejected: Counter[str] = Counter()  # why inputs were refused, by reason

    @property
    def behaviour(self) -> State:
        return self.trigger.state

    def handle(self, event: Event, now: float) -> list[Intent]:
        if isinstance(event, OwnState):
            if not (plausible(event.position) and plausible(event.velocity) and math.isfinite(event.heading_rad)):
                self.rejected["own_state_not_finite_or_out_of_range"] += 1
                return []
            self.own = event
            self.threats.centre = event.position  # the cap on threats keeps the nearest to it
            if event.battery_pct is not None:
                if math.isfinite(event.battery_pct):
                    self.risk.observe_battery(event.battery_pct)
                else:
                    self.rejected["battery_not_finite"] += 1
            return self._decide(now)
        if isinstance(event, ThreatPosition):
            if not plausible(event.position):
                self.rejected["threat_not_finite_or_out_of_range"] += 1
                return []
            self.threats.update(event)
            self._forget_dropped()
            return []
        if isinstance(event, ThreatDetection):
            if isinstance(self.threats, LatestReadings):
                self.rejected["detection_without_tracking"] += 1  # anonymous: nothing to associate it with
            elif self.own is None:
                self.rejected["detection_before_own_state"] += 1  # relative to a rover not yet located
            elif not plausible(event.offset):
                self.rejected["detection_not_finite_or_out_of_range"] += 1
            else:
                position = detection_position(event, self.own.position, self.own.heading_rad)
                self.threats.detect(event.t, position, event.source, event.sigma_m)
                self._forget_dropped()
            return []
        if isinstance(event, MissionGoal):
            self.goal = event.position
            return []
        if isinstance(event, Refuges):
            self.refuges = event.positions
            return []
        if isinstance(event, Tick):
            return self._decide(now) if self.own is not None else []
        raise TypeError(f"not a guardian event: {event!r}")

    def end(self, now: float) -> None:
        """The encounter is over: the trigger takes no further decisions."""
        if self.trigger.state is not DONE:
            self.trigger.send(END, now, self.assessment.total)

    def _decide(self, now: float) -> list[Intent]:
        if self.trigger.state is DONE or self.own is None:
            return []
        self.threats.forget(self.risk.forget_stale(now))
        own = self.own.position
        positions = self.threat_positions = self.threats.positions(now)
        self._forget_dropped()
        self.decided_t = now
        # Only the closing factor and evade need motion; skip the work for the paper's four.
        velocities = self.threats.velocities(now) if self.uses_motion else {}
        for threat_id, position in positions.items():
            velocity = velocities.get(threat_id)
            motion = None if velocity is None else Kinematics(own, self.own.velocity, position, velocity)
            self.risk.observe_threat(threat_id, now, _distance(own, position), motion)
        self.assessment = self.risk.assess(now)
        behaviour = self.trigger.update(now, self.assessment.total)
        threat = positions.get(self.assessment.threat_id) if self.assessment.threat_id else None
        # evade weighs every threat, not only the one that dominates the risk; the others use only that one.
        threats = () if behaviour is not Behaviour.EVADE else tuple(
            ThreatEstimate(position[:2], None if (velocity := velocities.get(threat_id)) is None else velocity[:2])
            for threat_id, position in positions.items()
        )
        intents = self.planner.plan(
            behaviour, now, own[:2], threat[:2] if threat else None, self.goal, self.refuges,
            heading=self.own.heading_rad, threats=threats,
        )
        return self._changed(intents)

    def _forget_dropped(self) -> None:
        """Threats the cap dropped leave the risk model at once, so it holds no more than the picture does."""
        if not self.threats.dropped:
            return  # the usual case, twice a telemetry cycle: nothing to take
        dropped = self.threats.take_dropped()
        if dropped:
            self.rejected["beyond_max_threats"] += len(dropped)
            self.risk.forget(dropped)

    def record(self, now: float, intents: list[Intent]) -> dict:
        """The last decision as a JSON-ready dict, for decision logs and plots."""
        assessment = self.assessment
        record = {
            "kind": "decision",
            "t": now,
            "risk": _finite_or_none(assessment.total),
            "factors": {name: _finite_or_none(v) for name, v in assessment.contributions.items()},
            "threat": assessment.threat_id,
            "behaviour": str(self.trigger.state),
            "own": list(self.own.position) if self.own else None,
            "threats": {threat_id: list(p) for threat_id, p in self.threat_positions.items()},
            "intents": [intent_record(i) for i in intents],
        }
        if self.evades:
            record["evade"] = self.planner.evade.describe()  # why evade chose what it did
        return record

    def _changed(self, intents: list[Intent]) -> list[Intent]:
        """Only what differs from what is already in force goes out."""
        out: list[Intent] = []
        for intent in intents:
            if isinstance(intent, ReleaseParcel):
                out.append(intent)
            elif intent != self.navigation:
                self.navigation = intent
                out.append(intent)
        return out


def intent_record(intent: Intent) -> dict:
    record: dict = {"type": type(intent).__name__, "behaviour": str(intent.behaviour)}
    if isinstance(intent, GoTo):
        record["target"] = list(intent.target)
        record["speed_mps"] = intent.speed_mps
    return record


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _distance(a: Vec3, b: Vec3) -> float:
    """d(t), the 3D Euclidean rover-threat distance (paper eq. 3)."""
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


__all__ = ["GuardianCore"]
