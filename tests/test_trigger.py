"""The behaviour state machine: thresholds, the transition table, dwell and hysteresis."""

import pytest

from guardian.config import CONFIGURATIONS, Thresholds, TriggerConfig
from guardian.events import Behaviour
from guardian.trigger import DONE, END, Trigger, TriggerError, transition_table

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
    table = transition_table(CONFIGURATIONS["B"])
    assert table == {
        (Behaviour.GOAL, Behaviour.GOAL): Behaviour.GOAL,
        (Behaviour.GOAL, Behaviour.FLEE): Behaviour.FLEE,
        (Behaviour.FLEE, Behaviour.GOAL): Behaviour.GOAL,
        (Behaviour.FLEE, Behaviour.FLEE): Behaviour.FLEE,
        (Behaviour.GOAL, END): DONE,
        (Behaviour.FLEE, END): DONE,
    }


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
