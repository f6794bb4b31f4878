"""Behaviours turn into navigation intents: targets and speeds, never motor commands."""

import math

import numpy as np
import pytest

from guardian.behaviours import BehaviourPlanner, angle_between, bearing
from guardian.config import BehaviourConfig
from guardian.events import Behaviour, GoTo, Hold, ReleaseParcel, ResumeTask

GOAL, REFUGES = (4.0, 0.0), ((-5.0, 5.0), (1.0, -2.0))


def planner(seed=1, **kwargs):
    return BehaviourPlanner(BehaviourConfig(**kwargs), np.random.default_rng(seed))


def test_goal_hands_the_rover_back_to_its_task():
    assert planner().plan(Behaviour.GOAL, 0.0, (0, 0), (3, 3), GOAL, REFUGES) == [ResumeTask()]


def test_flee_drives_to_the_goal_at_twice_the_cruise_speed():
    assert planner().plan(Behaviour.FLEE, 0.0, (0, 0), (3, 3), GOAL, REFUGES) == [GoTo(GOAL, 1.0, Behaviour.FLEE)]


def test_refuge_drives_to_the_nearest_hideaway():
    intents = planner().plan(Behaviour.REFUGE, 0.0, (0, 0), (3, 3), GOAL, REFUGES)
    assert intents == [GoTo((1.0, -2.0), 1.0, Behaviour.REFUGE)]


def test_refuge_without_a_hideaway_flees_instead():
    intents = planner().plan(Behaviour.REFUGE, 0.0, (0, 0), (3, 3), GOAL, ())
    assert intents == [GoTo(GOAL, 1.0, Behaviour.REFUGE)]


def test_thanatosis_holds_still():
    assert planner().plan(Behaviour.THANATOSIS, 0.0, (0, 0), (3, 3), GOAL, REFUGES) == [Hold()]


def test_autotomy_releases_the_parcel_once_then_flees():
    p = planner()
    first = p.plan(Behaviour.AUTOTOMY, 0.0, (0, 0), (3, 3), GOAL, REFUGES)
    again = p.plan(Behaviour.AUTOTOMY, 1.0, (0, 0), (3, 3), GOAL, REFUGES)
    assert first == [ReleaseParcel(), GoTo(GOAL, 1.0, Behaviour.AUTOTOMY)]
    assert again == [GoTo(GOAL, 1.0, Behaviour.AUTOTOMY)]


def test_autotomy_not_allowed_never_releases():
    intents = planner(autotomy_allowed=False).plan(Behaviour.AUTOTOMY, 0.0, (0, 0), (3, 3), GOAL, REFUGES)
    assert not any(isinstance(i, ReleaseParcel) for i in intents)


@pytest.mark.parametrize("seed", range(40))
def test_protean_subgoals_never_head_at_the_pursuer(seed):
    rover, threat = (0.0, 0.0), (2.0, 0.5)  # the pursuer sits almost on the way to the goal
    p = planner(seed)
    (intent,) = p.plan(Behaviour.PROTEAN, 0.0, rover, threat, GOAL, REFUGES)
    heading = bearing(rover, intent.target)
    assert angle_between(heading, bearing(rover, threat)) >= math.radians(45) - 1e-9
    assert math.dist(rover, intent.target) == pytest.approx(2.0)
    assert intent.speed_mps == 1.0


def test_protean_is_seeded_and_replans_on_time():
    a, b = planner(7), planner(7)
    first = a.plan(Behaviour.PROTEAN, 0.0, (0, 0), (-3, 0), GOAL, REFUGES)
    assert first == b.plan(Behaviour.PROTEAN, 0.0, (0, 0), (-3, 0), GOAL, REFUGES)
    assert a.plan(Behaviour.PROTEAN, 1.0, (0.5, 0), (-3, 0), GOAL, REFUGES) == first  # keeps its sub-goal
    assert a.plan(Behaviour.PROTEAN, 3.0, (0.5, 0), (-3, 0), GOAL, REFUGES) != first  # replan_s = 3


def test_reachable_refuge_skips_hideaways_the_pursuer_is_nearer_to_or_in_front_of():
    p = planner(refuge_choice="reachable")
    refuges = ((3.0, 0.0), (0.0, -6.0))  # the near one lies just past the drone
    intents = p.plan(Behaviour.REFUGE, 0.0, (0, 0), (2.0, 0.0), GOAL, refuges)
    assert intents == [GoTo((0.0, -6.0), 1.0, Behaviour.REFUGE)]
    assert planner().plan(Behaviour.REFUGE, 0.0, (0, 0), (2.0, 0.0), GOAL, refuges)[0].target == (3.0, 0.0)


def test_no_reachable_refuge_means_flee():
    p = planner(refuge_choice="reachable")
    intents = p.plan(Behaviour.REFUGE, 0.0, (0, 0), (2.0, 0.0), GOAL, ((3.0, 0.0),))
    assert intents == [GoTo(GOAL, 1.0, Behaviour.REFUGE)]


def test_protean_speed_doubling_reproduces_the_authors_defect_only_when_asked():
    from guardian.config import ProteanConfig

    doubling = planner(protean=ProteanConfig(speed_doubling=True, max_doublings=2))
    plain = planner()
    speeds = {"doubling": [], "plain": []}
    for p, name in ((doubling, "doubling"), (plain, "plain")):
        for t in range(4):  # protean re-triggered four times, with the task in between
            speeds[name].append(p.plan(Behaviour.PROTEAN, float(t), (0, 0), (-3, 0), GOAL, REFUGES)[0].speed_mps)
            p.plan(Behaviour.GOAL, t + 0.5, (0, 0), (-3, 0), GOAL, REFUGES)
    assert speeds == {"doubling": [1.0, 2.0, 4.0, 4.0], "plain": [1.0, 1.0, 1.0, 1.0]}
