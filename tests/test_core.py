"""GuardianCore end to end on hand-made telemetry: no I/O, time is an argument."""

import math

import numpy as np

from guardian.config import GuardianConfig
from guardian.core import GuardianCore
from guardian.events import Behaviour, GoTo, MissionGoal, OwnState, ResumeTask, ThreatPosition


def approach(core, start=12.0, speed=0.5, until=24.0, dt=0.1):
    """A drone closing on a stationary rover at ``speed``; returns every intent emitted."""
    emitted = []
    steps = int(round(until / dt))
    for k in range(steps + 1):
        t = k * dt
        core.handle(ThreatPosition(t, "drone", (max(0.3, start - speed * t), 0.0, -1.7)), t)
        emitted += [(t, i) for i in core.handle(OwnState(t, (0.0, 0.0, 0.0), battery_pct=100.0), t)]
    return emitted


def make_core(config=GuardianConfig()):
    core = GuardianCore(config, np.random.default_rng(0))
    core.handle(MissionGoal(0.0, (-4.0, 0.0)), 0.0)
    return core


def test_a_closing_drone_triggers_flee_and_the_task_resumes_when_it_stops():
    core = make_core()
    emitted = approach(core)
    assert [(round(t, 1), type(i).__name__, i.behaviour) for t, i in emitted] == [
        (0.0, "ResumeTask", Behaviour.GOAL),
        # risk ~ 183/d^2 at 0.5 m/s closing: 20 once the drone is ~2 m away (1 m out, 1.7 m up)
        (22.0, "GoTo", Behaviour.FLEE),
        # the drone stops at 0.3 m at t = 23.4 s; the next 1 Hz samples see a flat distance
        (24.0, "ResumeTask", Behaviour.GOAL),
    ]


def test_intents_go_out_only_when_they_change():
    core = make_core(GuardianConfig().with_configuration("B"))
    emitted = approach(core)
    flee = [i for _, i in emitted if isinstance(i, GoTo)]
    assert len(flee) == 1 and flee[0].target == (-4.0, 0.0) and flee[0].speed_mps == 1.0


def test_non_finite_or_absurd_inputs_are_refused_and_counted():
    core = make_core()
    core.handle(OwnState(0.0, (0.0, 0.0, 0.0)), 0.0)
    before = core.own
    assert core.handle(OwnState(0.1, (math.nan, 0.0, 0.0)), 0.1) == []
    assert core.handle(ThreatPosition(0.1, "drone", (1e9, 0.0, 0.0)), 0.1) == []
    assert core.handle(ThreatPosition(0.1, "drone", (0.0, math.inf, 0.0)), 0.1) == []
    assert core.own is before and core.threats.positions(0.1) == {}
    assert core.rejected == {"own_state_not_finite_or_out_of_range": 1, "threat_not_finite_or_out_of_range": 2}


def test_same_events_give_same_intents():
    assert approach(make_core()) == approach(make_core())


def test_end_stops_all_decisions():
    core = make_core()
    core.end(1.0)
    assert core.handle(OwnState(2.0, (0.0, 0.0, 0.0), battery_pct=0.0), 2.0) == []
