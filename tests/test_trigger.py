"""The behaviour state machine: thresholds, the transition table, dwell and hysteresis."""

import random

import pytest

from guardian.config import CONFIGURATIONS, Thresholds, TriggerConfig
from guardian.events import RESPONSES, Behaviour
from guardian.trigger import DONE, END, Trigger, TriggerError, describe_table, transition_table

A = TriggerConfig(enabled=CONFIGURATIONS["A"])
B = TriggerConfig(enabled=CONFIGURATIONS["B"])
C = TriggerConfig(enabled=CONFIGURATIONS["C"])


@pytest.mark.parametrize(
    "risk, expected",
    [(0.0, "goal"), (19.99, "goal"), (20.0, "flee"), (29.9, "flee"), (30.0, "protean"), (40.0, "refuge"), (1e6, "refuge")],
)
def test_configuration_a_thresholds(risk, expected):
    assert Trigger(A).classify(risk) == Behaviour(expected)


def test_configuration_b_flees_at_any_risk_above_gamma_flee():
    assert Trigger(B).classify(45.0) is Behaviour.FLEE


def test_configuration_c_never_leaves_the_task():
    trigger = Trigger(C)
    assert trigger.update(1.0, 1e6) is Behaviour.GOAL
    assert trigger.changes == []


def test_table_has_a_row_per_enabled_state_and_level():
    rows = transition_table(B)
    assert [(row.state, row.event, row.guard.name, row.next_state) for row in rows] == [
        (Behaviour.GOAL, Behaviour.GOAL, "always", Behaviour.GOAL),
        (Behaviour.GOAL, Behaviour.FLEE, "escalation", Behaviour.FLEE),
        (Behaviour.GOAL, END, "always", DONE),
        (Behaviour.FLEE, Behaviour.GOAL, "dwell_elapsed_and_below_hysteresis", Behaviour.GOAL),
        (Behaviour.FLEE, Behaviour.GOAL, "held_by_dwell_or_hysteresis", Behaviour.FLEE),
        (Behaviour.FLEE, Behaviour.FLEE, "always", Behaviour.FLEE),
        (Behaviour.FLEE, END, "always", DONE),
    ]


def test_printed_table_of_configuration_b_with_dwell_and_hysteresis():
    config = TriggerConfig(enabled=CONFIGURATIONS["B"], min_dwell_s=3.0, hysteresis=3.0)
    assert describe_table(config).splitlines() == [
        "goal  --goal [always]-->  goal",
        "goal  --flee [escalation]-->  flee",
        "goal  --end [always]-->  done",
        "flee  --goal [dwell_elapsed_and_below_hysteresis: t_in_state >= 3 s and risk < 17]-->  goal",
        "flee  --goal [held_by_dwell_or_hysteresis: t_in_state < 3 s or risk >= 17]-->  flee",
        "flee  --flee [always]-->  flee",
        "flee  --end [always]-->  done",
    ]
    assert Trigger(config).describe() == describe_table(config)


def test_printed_table_of_configuration_c_is_the_task_and_its_end():
    config = TriggerConfig(enabled=CONFIGURATIONS["C"], min_dwell_s=3.0, hysteresis=3.0)
    assert describe_table(config).splitlines() == [
        "goal  --goal [always]-->  goal",
        "goal  --end [always]-->  done",
    ]


def test_illegal_event_raises_and_leaves_state_unchanged():
    trigger = Trigger(B)
    trigger.send(Behaviour.FLEE, 1.0, 25.0)
    with pytest.raises(TriggerError, match="protean"):
        trigger.send(Behaviour.PROTEAN, 2.0, 35.0)
    assert trigger.state is Behaviour.FLEE
    assert len(trigger.changes) == 1


def test_nothing_follows_the_end():
    trigger = Trigger(A)
    trigger.send(END, 5.0, 0.0)
    assert trigger.state is DONE
    with pytest.raises(TriggerError):
        trigger.send(Behaviour.FLEE, 6.0, 25.0)
    assert trigger.update(7.0, 50.0) is DONE
    assert trigger.state is DONE


def test_changes_are_recorded_with_time_and_risk():
    trigger = Trigger(A)
    for t, risk in [(1, 5), (2, 21), (3, 22), (4, 31), (5, 10)]:
        trigger.update(float(t), float(risk))
    assert [(c.t, c.previous, c.current, c.risk) for c in trigger.changes] == [
        (2.0, Behaviour.GOAL, Behaviour.FLEE, 21.0),
        (4.0, Behaviour.FLEE, Behaviour.PROTEAN, 31.0),
        (5.0, Behaviour.PROTEAN, Behaviour.GOAL, 10.0),
    ]
    assert trigger.triggered() == {Behaviour.FLEE: 2.0, Behaviour.PROTEAN: 4.0}


def test_dwell_delays_stepping_down_but_never_escalation():
    trigger = Trigger(TriggerConfig(min_dwell_s=3.0))
    trigger.update(0.0, 25.0)
    assert trigger.update(1.0, 0.0) is Behaviour.FLEE  # too soon to step down
    assert trigger.update(1.5, 45.0) is Behaviour.REFUGE  # escalation is immediate
    assert trigger.update(4.0, 0.0) is Behaviour.REFUGE
    assert trigger.update(4.6, 0.0) is Behaviour.GOAL


def test_dwell_backoff_doubles_the_dwell_of_a_response_re_entered_soon_and_resets_after_a_quiet_window():
    trigger = Trigger(TriggerConfig(
        enabled=CONFIGURATIONS["B"], min_dwell_s=3.0,
        dwell_backoff={"factor": 2.0, "window_s": 10.0, "max_dwell_s": 10.0},
    ))

    def entered_and_left(entered: float) -> float:
        """Flee at ``entered``, then risk 0 every 0.1 s: how long flee ran."""
        assert trigger.update(entered, 25.0) is Behaviour.FLEE
        t = entered
        while trigger.update(round(t, 6), 0.0) is Behaviour.FLEE:
            t += 0.1
        return round(t - entered, 6)

    assert entered_and_left(0.0) == 3.0  # first entry: min_dwell_s
    assert entered_and_left(5.0) == 6.0  # re-entered 2 s after leaving: twice the last dwell
    assert entered_and_left(12.0) == 10.0  # 12 s would be 6 x 2: capped at max_dwell_s
    assert entered_and_left(22.5) == 10.0  # still within the window: stays at the cap
    assert entered_and_left(50.0) == 3.0  # 17.5 s after leaving, past the 10 s window: back to the minimum
    assert "x2 on a re-entry within 10 s of leaving, up to 10 s" in trigger.describe()


def test_dwell_backoff_needs_a_dwell_to_multiply():
    with pytest.raises(ValueError, match="min_dwell_s, which is 0"):
        TriggerConfig(dwell_backoff={"factor": 2.0})
    with pytest.raises(ValueError, match="below min_dwell_s"):
        TriggerConfig(min_dwell_s=5.0, dwell_backoff={"factor": 2.0, "max_dwell_s": 4.0})
    with pytest.raises(ValueError):
        TriggerConfig(min_dwell_s=1.0, dwell_backoff={"factor": 0.5})


def test_hysteresis_holds_a_behaviour_until_risk_is_clearly_below():
    trigger = Trigger(TriggerConfig(hysteresis=2.0))
    trigger.update(0.0, 21.0)
    assert trigger.update(1.0, 18.5) is Behaviour.FLEE
    assert trigger.update(2.0, 17.9) is Behaviour.GOAL


def test_thanatosis_and_autotomy_take_their_place_on_the_ladder():
    config = TriggerConfig(
        enabled=(Behaviour.FLEE, Behaviour.AUTOTOMY, Behaviour.THANATOSIS),
        thresholds=Thresholds(flee=20, protean=None, refuge=None, autotomy=50, thanatosis=35),
    )
    trigger = Trigger(config)
    assert [trigger.classify(r) for r in (25, 36, 51)] == [Behaviour.FLEE, Behaviour.THANATOSIS, Behaviour.AUTOTOMY]


DWELL_AND_HYSTERESIS = TriggerConfig(enabled=CONFIGURATIONS["A"], min_dwell_s=3.0, hysteresis=3.0)


def run(config: TriggerConfig, steps: list[tuple[float, float]]) -> list[Behaviour]:
    trigger = Trigger(config)
    return [trigger.update(t, risk) for t, risk in steps]


def test_dwell_keeps_a_state_for_its_dwell_time():
    config = TriggerConfig(enabled=CONFIGURATIONS["B"], min_dwell_s=3.0)
    states = run(config, [(10.0, 25.0), (11.0, 0.0), (12.9, 0.0), (13.0, 0.0)])
    assert states == [Behaviour.FLEE, Behaviour.FLEE, Behaviour.FLEE, Behaviour.GOAL]


def test_hysteresis_holds_until_risk_is_below_threshold_minus_hysteresis():
    config = TriggerConfig(enabled=CONFIGURATIONS["A"], hysteresis=3.0)
    # Protean's threshold is 30: risk 27 is not below 30 - 3, 26.9 is.
    states = run(config, [(0.0, 31.0), (1.0, 28.0), (2.0, 27.0), (3.0, 26.9)])
    assert states == [Behaviour.PROTEAN, Behaviour.PROTEAN, Behaviour.PROTEAN, Behaviour.FLEE]


def test_escalation_is_immediate_even_within_dwell():
    states = run(DWELL_AND_HYSTERESIS, [(0.0, 21.0), (0.1, 31.0), (0.2, 45.0)])
    assert states == [Behaviour.FLEE, Behaviour.PROTEAN, Behaviour.REFUGE]


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_send_refuses_a_state_the_configuration_does_not_enable(name):
    config = TriggerConfig(enabled=CONFIGURATIONS[name])
    refused = [b for b in RESPONSES if b not in config.enabled]
    assert refused, "every paper configuration leaves some response out"
    for behaviour in refused:
        trigger = Trigger(config)
        with pytest.raises(TriggerError, match=str(behaviour)):
            trigger.send(behaviour, 1.0, 1e6)
        assert trigger.state is Behaviour.GOAL
        assert trigger.changes == []


def test_nothing_happens_after_end_whatever_the_event():
    trigger = Trigger(DWELL_AND_HYSTERESIS)
    trigger.update(1.0, 45.0)
    trigger.send(END, 2.0, 45.0)
    changes = list(trigger.changes)
    for event in (END, *Behaviour):
        with pytest.raises(TriggerError, match="done"):
            trigger.send(event, 3.0, 45.0)
    assert [trigger.update(t, risk) for t, risk in [(4.0, 0.0), (9.0, 50.0)]] == [DONE, DONE]
    assert trigger.changes == changes


# (t, risk, state expected after it) with dwell 3 s and hysteresis 3 on configuration A,
# worked out by hand from the rules: escalate at once; step down only after 3 s in the
# state and with risk under the state's threshold minus 3; otherwise stay.
HAND_WORKED = [
    (0.0, 10.0, Behaviour.GOAL),
    (1.0, 20.0, Behaviour.FLEE),  # escalation, entered at t=1
    (2.0, 5.0, Behaviour.FLEE),  # 1 s in flee: dwell holds
    (4.0, 17.0, Behaviour.FLEE),  # dwell elapsed, but 17 is not below 20 - 3
    (4.5, 16.9, Behaviour.GOAL),  # both passed
    (5.0, 41.0, Behaviour.REFUGE),  # escalation straight past protean, entered at t=5
    (6.0, 35.0, Behaviour.REFUGE),  # 1 s in refuge: dwell holds
    (8.0, 36.0, Behaviour.PROTEAN),  # 3 s elapsed and 36 < 40 - 3
    (8.5, 41.0, Behaviour.REFUGE),  # escalation within protean's dwell, entered at t=8.5
    (12.0, 37.0, Behaviour.REFUGE),  # 37 is not below 37
    (12.5, 0.0, Behaviour.GOAL),  # one step from refuge to the task
]


def test_hand_worked_sequence_of_escalation_dwell_and_hysteresis():
    states = run(DWELL_AND_HYSTERESIS, [(t, risk) for t, risk, _ in HAND_WORKED])
    assert states == [expected for _, _, expected in HAND_WORKED]


def rules_in_words(config: TriggerConfig, steps: list[tuple[float, float]]) -> list[Behaviour]:
    """The trigger's rules as plain if/else, independent of the table."""
    thresholds = {b: config.thresholds.of(b) for b in config.enabled} | {Behaviour.GOAL: float("-inf")}
    backoff = config.dwell_backoff
    state, entered_t, states = Behaviour.GOAL, 0.0, []
    dwell, left, last_dwell = config.min_dwell_s, {}, {}
    for t, risk in steps:
        level = max((b for b in thresholds if risk >= thresholds[b]), key=thresholds.get, default=Behaviour.GOAL)
        stepping_down = thresholds[level] < thresholds[state]
        held = t - entered_t < dwell or risk >= thresholds[state] - config.hysteresis
        if level is not state and not (stepping_down and held):
            left[state] = t
            # Re-entered within the window: the last dwell times the factor, capped; else the minimum.
            if level in left and t - left[level] <= backoff.window_s:
                dwell = min(backoff.max_dwell_s, last_dwell.get(level, config.min_dwell_s) * backoff.factor)
            else:
                dwell = config.min_dwell_s
            last_dwell[level] = dwell
            state, entered_t = level, t
        states.append(state)
    return states


@pytest.mark.parametrize("seed", range(20))
def test_the_table_decides_as_the_rules_say_over_random_risk_sequences(seed):
    rng = random.Random(seed)
    min_dwell = rng.choice([0.0, 1.0, 3.0])
    backoff = {"factor": rng.choice([1.5, 2.0, 3.0]), "window_s": rng.choice([5.0, 30.0]),
               "max_dwell_s": rng.choice([4.0, 20.0])} if min_dwell and seed % 2 else {}
    config = TriggerConfig(
        enabled=CONFIGURATIONS[rng.choice("ABC")], min_dwell_s=min_dwell,
        hysteresis=rng.choice([0.0, 2.0, 3.0]), dwell_backoff=backoff,
    )
    t, steps = 0.0, []
    for _ in range(200):
        t += rng.choice([0.1, 0.5, 1.0, 2.0])
        # Integers land on thresholds and on threshold - hysteresis, where the boundaries are.
        steps.append((t, float(rng.randint(0, 50)) if rng.random() < 0.5 else rng.uniform(0.0, 50.0)))
    assert run(config, steps) == rules_in_words(config, steps)


def test_every_response_the_enum_has_can_be_enabled():
    # Whatever Behaviour lists (new responses included) takes a rung; thresholds rise in its order.
    thresholds = Thresholds(**{b.value: 10.0 * (i + 1) for i, b in enumerate(RESPONSES)})
    config = TriggerConfig(enabled=RESPONSES, thresholds=thresholds)
    trigger = Trigger(config)
    climb = [trigger.update(float(i), 10.0 * (i + 1)) for i in range(len(RESPONSES))]
    assert climb == list(RESPONSES)
    assert trigger.update(10.0, 0.0) is Behaviour.GOAL
    states = (Behaviour.GOAL, *RESPONSES)
    # One row per state and level (two where it steps down), and END from every state.
    step_downs = len(states) * (len(states) - 1) // 2
    assert len(transition_table(config)) == len(states) ** 2 + step_downs + len(states)
