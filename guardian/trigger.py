"""The behaviour state machine: risk levels in, behaviour changes out.

Written as a transition table in the manner of h11, with the guards in the
table: each row names a state, an event, a guard and the next state. Events
are the risk levels the thresholds classify r_TOTAL into (one per enabled
behaviour, plus ``goal`` below every threshold) and ``END`` when the
encounter is over. An event is handled by the first of its rows whose guard
passes. An event with no row for the current state (a level for a behaviour
this configuration does not enable, anything after ``END``) raises
:class:`TriggerError` and leaves the state as it was.

The rows are the whole behaviour (``describe_table`` prints them): a level
at or above the state is taken at once (``escalation``); a lower level is
taken once the state has run its dwell and risk is ``hysteresis`` below
the state's threshold, and the row after it keeps the state otherwise. The dwell
is ``min_dwell_s``, or with ``dwell_backoff`` longer for a response re-entered soon
after it was left (guardian/config.py DwellBackoffConfig).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

from guardian.config import Thresholds, TriggerConfig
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


def rank(behaviour: Behaviour, thresholds: Thresholds) -> float:
    """A behaviour's place on the ladder: its threshold; the task lies below them all."""
    return float("-inf") if behaviour is Behaviour.GOAL else thresholds.of(behaviour)


@dataclass(frozen=True, slots=True)
class Situation:
    """What a guard may look at when ``level`` arrives in ``state``."""

    state: State
    level: TriggerEvent
    time_in_state: float
    risk: float
    config: TriggerConfig
    dwell_s: float  # how long this state must run before a step down: min_dwell_s, or longer after re-entries


@dataclass(frozen=True, slots=True)
class Guard:
    """A named predicate over a :class:`Situation`."""

    name: str
    test: Callable[[Situation], bool]
    # The condition with a configuration's numbers filled in, for the printed table.
    condition: Callable[[State, TriggerConfig], str] | None = None

    def __call__(self, situation: Situation) -> bool:
        return self.test(situation)

    def describe(self, state: State, config: TriggerConfig) -> str:
        return self.name if self.condition is None else f"{self.name}: {self.condition(state, config)}"


def _step_down_limit(state: Behaviour, config: TriggerConfig) -> float:
    return config.thresholds.of(state) - config.hysteresis


def _dwell(config: TriggerConfig) -> str:
    backoff = config.dwell_backoff
    if backoff.factor == 1.0:
        return f"{config.min_dwell_s:g} s"
    return (f"dwell ({config.min_dwell_s:g} s, x{backoff.factor:g} on a re-entry within {backoff.window_s:g} s "
            f"of leaving, up to {backoff.max_dwell_s:g} s)")


def _dwell_elapsed_and_below_hysteresis(s: Situation) -> bool:
    # Negated comparisons, so that a NaN risk or time decides as it always has (it steps down).
    dwell_elapsed = not s.time_in_state < s.dwell_s
    return dwell_elapsed and not s.risk >= _step_down_limit(s.state, s.config)


ALWAYS = Guard("always", lambda s: True)
# Equal thresholds count as escalation too: only a strictly lower level is a step down.
ESCALATION = Guard(
    "escalation", lambda s: rank(s.level, s.config.thresholds) >= rank(s.state, s.config.thresholds)
)
STEP_DOWN = Guard(
    "dwell_elapsed_and_below_hysteresis",
    _dwell_elapsed_and_below_hysteresis,
    lambda state, c: f"t_in_state >= {_dwell(c)} and risk < {_step_down_limit(state, c):g}",
)
# The complement of STEP_DOWN, so that every step-down event has a row that passes.
HELD = Guard(
    "held_by_dwell_or_hysteresis",
    lambda s: not _dwell_elapsed_and_below_hysteresis(s),
    lambda state, c: f"t_in_state < {_dwell(c)} or risk >= {_step_down_limit(state, c):g}",
)


@dataclass(frozen=True, slots=True)
class Transition:
    state: State
    event: TriggerEvent
    guard: Guard
    next_state: State


def transition_table(config: TriggerConfig) -> tuple[Transition, ...]:
    """The rows for ``config``: every enabled state and level, plus END; first passing guard wins."""
    thresholds = config.thresholds
    # Up the ladder, so the printed table reads from the task to the strongest response.
    states = (Behaviour.GOAL, *sorted(config.enabled, key=thresholds.of))
    rows: list[Transition] = []
    for state in states:
        for level in states:
            if level is state:
                rows.append(Transition(state, level, ALWAYS, state))
            elif rank(level, thresholds) >= rank(state, thresholds):
                rows.append(Transition(state, level, ESCALATION, level))
            else:
                rows.append(Transition(state, level, STEP_DOWN, level))
                rows.append(Transition(state, level, HELD, state))
        rows.append(Transition(state, END, ALWAYS, DONE))
    return tuple(rows)


def describe_table(config: TriggerConfig) -> str:
    """The table as text, one row a line: ``state  --event [guard]-->  next``."""
    return "\n".join(
        f"{row.state}  --{row.event} [{row.guard.describe(row.state, config)}]-->  {row.next_state}"
        for row in transition_table(config)
    )


class Trigger:
    """Maps r_TOTAL to a behaviour with the thresholds gamma (paper section 4.1)."""

    def __init__(self, config: TriggerConfig):
        self.config = config
        self.table = transition_table(config)
        self.rows: dict[tuple[State, TriggerEvent], list[Transition]] = {}
        for row in self.table:
            self.rows.setdefault((row.state, row.event), []).append(row)
        self.states_with_rows = {row.state for row in self.table}
        # Highest threshold first, so classification takes the first one met.
        self.ladder = sorted(
            ((config.thresholds.of(b), b) for b in config.enabled), key=lambda pair: pair[0], reverse=True
        )
        self.state: State = Behaviour.GOAL
        self.entered_t = 0.0
        self.changes: list[BehaviourChange] = []
        self.left_t: dict[State, float] = {}  # when each state was last left
        # The dwell each state had the last time it was entered, where it was not min_dwell_s's.
        self.dwells: dict[State, float] = {}

    def classify(self, risk: float) -> Behaviour:
        """The level the thresholds name for ``risk``; whether the state follows is the table's business."""
        for threshold, behaviour in self.ladder:
            if risk >= threshold:
                return behaviour
        return Behaviour.GOAL

    def send(self, event: TriggerEvent, t: float, risk: float) -> State:
        """Apply one event by its first row whose guard passes; :class:`TriggerError` (state unchanged) if none."""
        rows = self.rows.get((self.state, event))
        if not rows:
            raise TriggerError(f"event {event!s} is not allowed in state {self.state!s}")
        if rows[0].guard is ALWAYS:
            row = rows[0]  # the level the state already has (or END): no situation to weigh, every decision
        else:
            situation = Situation(self.state, event, t - self.entered_t, risk, self.config,
                                  self.dwells.get(self.state, self.config.min_dwell_s))
            row = next((row for row in rows if row.guard(situation)), None)
        if row is None:
            raise TriggerError(f"no guard passed for event {event!s} in state {self.state!s}")
        if row.next_state != self.state:
            self.changes.append(BehaviourChange(t, self.state, row.next_state, risk))
            self.left_t[self.state] = t
            self.state = row.next_state
            self.entered_t = t
            if self.config.dwell_backoff.factor != 1.0:
                self._back_off(row.next_state, t)
        return self.state

    def _back_off(self, state: State, t: float) -> None:
        """``state``'s dwell on entering it: the last one times dwell_backoff's factor when ``state`` was
        left less than its window ago, else min_dwell_s (guardian/config.py DwellBackoffConfig)."""
        backoff, dwell = self.config.dwell_backoff, self.config.min_dwell_s
        left = self.left_t.get(state)
        if left is not None and t - left <= backoff.window_s:
            dwell = min(backoff.max_dwell_s, self.dwells.get(state, dwell) * backoff.factor)
        self.dwells[state] = dwell

    def update(self, t: float, risk: float) -> State:
        """Classify ``risk`` and send that level; a state with no rows (DONE) takes no more decisions."""
        if self.state not in self.states_with_rows:
            return self.state
        return self.send(self.classify(risk), t, risk)

    def describe(self) -> str:
        return describe_table(self.config)

    def triggered(self) -> dict[Behaviour, float]:
        """Each response entered at least once, with the time it was first entered."""
        first: dict[Behaviour, float] = {}
        for change in self.changes:
            if isinstance(change.current, Behaviour) and change.current is not Behaviour.GOAL:
                first.setdefault(change.current, change.t)
        return first
