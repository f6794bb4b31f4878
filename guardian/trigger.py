"""The behaviour state machine: risk levels in, behaviour changes out.

Written as a transition table in the manner of h11: ``(state, event) ->
next state``. Events are the risk levels the thresholds classify r_TOTAL into
(one per enabled behaviour, plus ``goal`` below every threshold) and ``END``
when the encounter is over. An event with no row for the current state (a
level for a behaviour this configuration does not enable, anything after
``END``) raises :class:`TriggerError` and leaves the state as it was.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from guardian.config import TriggerConfig
from guardian.events import Behaviour


class TriggerError(RuntimeError):
    """An event the current state has no transition for."""


class Ended(StrEnum):
    END = "end"  # the event: the encounter or task is over
    DONE = "done"  # the state it leads to; nothing follows


END, DONE = Ended.END, Ended.DONE
State = Behaviour | Ended
TriggerEvent = Behaviour | Ended


@dataclass(frozen=True, slots=True)
class BehaviourChange:
    t: float
    previous: State
    current: State
    risk: float


def transition_table(enabled: tuple[Behaviour, ...]) -> dict[tuple[State, TriggerEvent], State]:
    """Every state reachable under ``enabled`` goes to the level risk names, or to DONE on END."""
    states: tuple[Behaviour, ...] = (Behaviour.GOAL, *enabled)
    table: dict[tuple[State, TriggerEvent], State] = {}
    for state in states:
        for level in states:
            table[(state, level)] = level
        table[(state, END)] = DONE
    return table


class Trigger:
    """Maps r_TOTAL to a behaviour with the thresholds gamma (paper section 4.1)."""

    def __init__(self, config: TriggerConfig):
        self.config = config
        self.table = transition_table(config.enabled)
        # Highest threshold first, so classification takes the first one met.
        self.ladder = sorted(
            ((config.thresholds.of(b), b) for b in config.enabled), key=lambda pair: pair[0], reverse=True
        )
        self.rank = {Behaviour.GOAL: float("-inf")} | {b: threshold for threshold, b in self.ladder}
        self.state: State = Behaviour.GOAL
        self.entered_t = 0.0
        self.changes: list[BehaviourChange] = []

    def classify(self, risk: float) -> Behaviour:
        """The behaviour the thresholds name for ``risk``, ignoring hysteresis and dwell."""
        for threshold, behaviour in self.ladder:
            if risk >= threshold:
                return behaviour
        return Behaviour.GOAL

    def send(self, event: TriggerEvent, t: float, risk: float) -> State:
        """Apply one event; raises :class:`TriggerError` (state unchanged) if the table has no row."""
        try:
            next_state = self.table[(self.state, event)]
        except KeyError:
            raise TriggerError(f"event {event!s} is not allowed in state {self.state!s}") from None
        if next_state != self.state:
            self.changes.append(BehaviourChange(t, self.state, next_state, risk))
            self.state = next_state
            self.entered_t = t
        return self.state

    def update(self, t: float, risk: float) -> State:
        """Classify ``risk`` and move, honouring escalation-first dwell and hysteresis."""
        if self.state is DONE:
            return self.state
        level = self.classify(risk)
        current = self.state
        if level != current and self.rank[level] < self.rank[current]:
            # Escalation is never delayed; stepping down waits for dwell and hysteresis.
            if t - self.entered_t < self.config.min_dwell_s:
                return current
            if risk >= self.rank[current] - self.config.hysteresis:
                return current
        return self.send(level, t, risk)

    def triggered(self) -> dict[Behaviour, float]:
        """Each response entered at least once, with the time it was first entered."""
        first: dict[Behaviour, float] = {}
        for change in self.changes:
            if isinstance(change.current, Behaviour) and change.current is not Behaviour.GOAL:
                first.setdefault(change.current, change.t)
        return first
