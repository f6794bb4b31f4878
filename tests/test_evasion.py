"""evade (guardian/evasion): the race test, hideaways, heading bands, the held choice, and evade in the core.

Numbers are worked by hand in the comments. Unless a test says otherwise the rover drives at
2 m/s and turns in place at 1 rad/s, and a threat with no known velocity flies at 1 m/s.
"""

import math

import numpy as np
import pytest

from guardian.behaviours import BehaviourPlanner
from guardian.config import BehaviourConfig, ConfigError, EvadeConfig, GuardianConfig, load_config
from guardian.core import GuardianCore
from guardian.evasion import REASONS, EvadePlanner, ThreatEstimate
from guardian.evasion.bands import candidate_headings, choose_heading, min_separation, time_within
from guardian.evasion.models import RoverModel, ThreatModel, threat_arrays
from guardian.evasion.race import path_distances, race, rover_arrival_times, rover_wins, threat_arrival_times
from guardian.evasion.refuge import apollonius_circle, in_dominance_region, reachable_refuges
from guardian.events import Behaviour, GoTo, Hold, MissionGoal, OwnState, ResumeTask, ThreatPosition

ROVER = RoverModel(speed_mps=2.0, turn_rate_radps=1.0, heading_tolerance_rad=0.1)
THREAT = ThreatModel(min_speed_mps=1.0, turn_rate_radps=None, capture_radius_m=0.5)
HEADINGS = candidate_headings(72)  # every 5 degrees: index 18 = east, 36 = south, 54 = west


def threats(*positions, model=THREAT):
    return threat_arrays([ThreatEstimate(p) for p in positions], model)


def degrees_of(planner: EvadePlanner) -> float:
    return round(math.degrees(planner.choice.heading), 6) % 360


# ------------------------------------------------------------------ race


def test_a_rover_that_must_turn_round_first_loses_the_race_it_wins_facing_the_goal():
    exact = RoverModel(2.0, 1.0, heading_tolerance_rad=0.0)  # no tolerance: a 180 degree turn takes pi / 1 s
    model = ThreatModel(1.0, None, capture_radius_m=0.0)
    goal, drone = (10.0, 0.0), threats((10.0, 7.0), model=model)
    distances = path_distances((0.0, 0.0), goal, 0.5)
    assert distances.shape == (21,) and distances[1] == 0.5 and distances[-1] == 10.0
    # Facing the goal: s / 2. Facing away: pi + s / 2 (it sits at the start while it turns).
    facing = rover_arrival_times((0.0, 0.0), 0.0, goal, distances, exact)
    away = rover_arrival_times((0.0, 0.0), math.pi, goal, distances, exact)
    np.testing.assert_allclose(facing, np.arange(21) * 0.25)
    np.testing.assert_allclose(away, math.pi + np.arange(21) * 0.25)
    # The drone 7 m east of the goal reaches point (s, 0) after sqrt((10 - s)^2 + 49) s, 7 s at the goal;
    # its lead over the rover shrinks all the way there, so the goal decides: 7 - 5 = 2 s, 7 - (pi + 5) < 0.
    drone_times = threat_arrival_times(drone, distances, np.zeros(21), model)
    np.testing.assert_allclose(drone_times[0], np.hypot(10.0 - distances, 7.0))
    assert rover_wins(facing, drone_times, margin_s=1.0) and not rover_wins(away, drone_times, margin_s=1.0)
    assert race((0.0, 0.0), 0.0, goal, drone, exact, model, 1.0, 0.5).lead_s == pytest.approx(2.0)
    assert race((0.0, 0.0), math.pi, goal, drone, exact, model, 1.0, 0.5).lead_s == pytest.approx(2.0 - math.pi)


def test_turn_in_place_stops_at_the_heading_tolerance_as_the_simulated_rover_does():
    times = rover_arrival_times((0.0, 0.0), math.pi, (10.0, 0.0), np.array([0.0, 10.0]), ROVER)
    np.testing.assert_allclose(times, [math.pi - 0.1, math.pi - 0.1 + 5.0])
    # Already within the tolerance (0.05 rad off): no turn at all.
    assert rover_arrival_times((0.0, 0.0), 0.05, (10.0, 0.0), np.array([4.0]), ROVER)[0] == pytest.approx(2.0)


def test_threat_arrival_uses_the_faster_of_observed_and_assumed_speed_and_its_turn_limit():
    model = ThreatModel(1.0, turn_rate_radps=0.5, capture_radius_m=0.5)
    flying_east = threat_arrays([ThreatEstimate((0.0, 0.0), (0.0, 3.0))], model)  # 3 m/s, above the assumed 1
    hovering = threat_arrays([ThreatEstimate((0.0, 0.0), (0.0, 0.2))], model)  # 0.2 m/s: assumed 1 m/s
    north, east = np.array([10.5]), np.array([0.0])  # 10.5 m north: 10 m to go with the capture radius
    # Flying east it must swing 90 degrees at 0.5 rad/s first: (pi / 2) / 0.5 = pi s, then 10 / 3 s.
    assert threat_arrival_times(flying_east, north, east, model)[0, 0] == pytest.approx(math.pi + 10.0 / 3.0)
    assert threat_arrival_times(hovering, north, east, model)[0, 0] == pytest.approx(math.pi + 10.0)
    unknown = threat_arrays([ThreatEstimate((0.0, 0.0))], model)  # no velocity: it may face anywhere
    assert threat_arrival_times(unknown, north, east, model)[0, 0] == pytest.approx(10.0)


# ------------------------------------------------------------------ hideaways


def test_a_hideaway_the_drone_is_nearer_to_is_rejected_and_one_won_by_the_margin_accepted():
    refuge = (0.0, 6.0)  # 6 m east; the rover faces north
    # Rover: (pi/2 - 0.1) s turning + 6 / 2 s driving = 4.471 s. Drone beyond it at (0, 13):
    # (7 - 0.5) / 1 = 6.5 s, a lead of 2.03 s at the refuge, the closest point of the path.
    beyond = threats((0.0, 13.0))
    result = race((0.0, 0.0), 0.0, refuge, beyond, ROVER, THREAT, 1.0, 0.5)
    assert result.won and result.lead_s == pytest.approx(6.5 - (math.pi / 2 - 0.1 + 3.0))
    assert reachable_refuges((0.0, 0.0), 0.0, [refuge], beyond, ROVER, THREAT, 1.0, 0.5) == (refuge,)
    # The same drone with a 2.5 s margin asked for: 2.03 s is not enough.
    assert reachable_refuges((0.0, 0.0), 0.0, [refuge], beyond, ROVER, THREAT, 2.5, 0.5) == ()
    # A drone 3 m from it (at (0, 9)) gets there in 2.5 s, before the rover's 4.47 s.
    assert reachable_refuges((0.0, 0.0), 0.0, [refuge], threats((0.0, 9.0)), ROVER, THREAT, 1.0, 0.5) == ()
    # Behind the rover (10 m west) it never catches up: lead 10 - 0.5 - 1.471 = 8.03 s, at the start.
    behind = race((0.0, 0.0), 0.0, refuge, threats((0.0, -10.0)), ROVER, THREAT, 1.0, 0.5)
    assert behind.won and behind.lead_s == pytest.approx(10.0 - 0.5 - (math.pi / 2 - 0.1))


def test_the_race_without_turn_margin_or_radius_is_the_apollonius_dominance_region():
    # Rover at 1 m/s, drone 10 m north at 2 m/s, k = 1/2: centre (0 - 10/4) / (3/4) = -3.33 m,
    # radius (1/2) 10 / (3/4) = 6.67 m: the rover's region runs from 3.33 m north to 10 m south.
    centre, radius = apollonius_circle((0.0, 0.0), (10.0, 0.0), 1.0, 2.0)
    assert centre == pytest.approx((-10.0 / 3.0, 0.0)) and radius == pytest.approx(20.0 / 3.0)
    assert apollonius_circle((0.0, 0.0), (10.0, 0.0), 1.5, 1.5) is None  # equal speeds: the bisector
    slow = RoverModel(1.0, 1.0, 0.0)
    model = ThreatModel(2.0, None, 0.0)
    drone = threat_arrays([ThreatEstimate((10.0, 0.0))], model)
    for point in [(3.0, 0.0), (3.6, 0.0), (-9.5, 0.0), (-10.5, 0.0), (-3.0, 6.0), (-3.0, 7.0), (0.0, -5.0)]:
        facing = math.atan2(point[1], point[0])  # no turn: the race is the bare dominance test
        won = race((0.0, 0.0), facing, point, drone, slow, model, 0.0, 0.25).won
        assert won == in_dominance_region(point, (0.0, 0.0), (10.0, 0.0), 1.0, 2.0), point
        assert won == (math.dist(point, centre) < radius), point


# ------------------------------------------------------------------ heading bands


def test_bands_exclude_driving_into_the_threat_and_keep_turning_away():
    separations = min_separation((0.0, 0.0), 0.0, HEADINGS, threats((8.0, 0.0)), ROVER, THREAT, 8.0, 0.25, 20.0)
    # North, at it: closing at 2 + 1 m/s from 8 m, they meet at 2.67 s, inside the 8 s horizon.
    assert separations[0] == 0.0
    # South: the rover turns for pi - 0.1 = 3.04 s while the drone comes 3 m nearer by t = 3 s (8 - 3 = 5 m),
    # then outruns it at 2 m/s against 1: the 5 m at t = 3 s is the closest.
    assert separations[36] == pytest.approx(5.0)
    # The band is symmetric about north; its edges nearest the goal (north) are 35 and 325 degrees,
    # 2.03 m (30 degrees gives 1.63 m): the tie goes to the first, 35 degrees.
    assert separations[7] == pytest.approx(separations[65]) and separations[6] < 2.0 <= separations[7]
    pick = choose_heading(HEADINGS, separations, 2.0, preferred_bearing=0.0, current_heading=0.0)
    assert (pick.index, pick.safe) == (7, True)


def test_two_threats_north_and_south_leave_an_east_west_band():
    pincer = threats((6.0, 0.0), (-6.0, 0.0))
    separations = min_separation((0.0, 0.0), math.pi / 2, HEADINGS, pincer, ROVER, THREAT, 8.0, 0.25, 20.0)
    safe = separations >= 2.0
    assert safe[18] and safe[54]  # east (ahead) and west (after a half turn)
    assert not safe[0] and not safe[36]  # north and south drive into one of them
    # Facing east it needs no turn, so it keeps more room than going west: 5.25 m against 2.58 m.
    assert separations[18] > separations[54] > 2.0


def test_choose_heading_takes_the_safe_heading_nearest_the_goal_else_the_largest_separation():
    headings = candidate_headings(36)  # every 10 degrees
    separations = np.full(36, 5.0)
    separations[[0, 1, 2, 34, 35]] = [0.0, 1.0, 1.9, 1.5, 1.0]  # north and 20 degrees either side unsafe
    separations[33] = 6.0  # 330 degrees: as near the goal as 30 degrees (5 m), and roomier
    pick = choose_heading(headings, separations, 2.0, preferred_bearing=0.0, current_heading=0.0)
    assert (pick.index, pick.safe) == (33, True)
    # Without a goal: the largest separation wherever it is.
    assert choose_heading(headings, separations, 2.0, None, 0.0).index == 33
    # Nothing safe: the largest separation (1.9 m at 20 degrees), flagged unsafe.
    unsafe = np.minimum(separations, [1.9 if i == 2 else 1.0 for i in range(36)])
    pick = choose_heading(headings, unsafe, 2.0, preferred_bearing=math.pi, current_heading=0.0)
    assert (pick.index, pick.safe, pick.separation_m) == (2, False, 1.9)
    # Captured on every heading: the latest capture decides, not the goal.
    captures = np.full(36, 1.0)
    captures[18] = 3.0
    assert choose_heading(headings, np.zeros(36), 2.0, 0.0, 0.0, capture_times=captures).index == 18


# ------------------------------------------------------------------ the planner


def test_the_planner_races_to_the_goal_when_it_wins_and_says_why():
    planner = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)
    behind = [ThreatEstimate((-10.0, 0.0), (1.0, 0.0))]  # 10 m behind, chasing at 1 m/s
    assert planner.plan(0.0, (0.0, 0.0), 0.0, (20.0, 0.0), (), behind) == [GoTo((20.0, 0.0), 2.0, Behaviour.EVADE)]
    assert planner.last_reason == "race_goal" and planner.describe()["lead_s"] > 1.0
    ahead = [ThreatEstimate((8.0, 0.0))]  # on the path: the race is lost, the hideaway east is won
    (intent,) = planner.plan(0.1, (0.0, 0.0), 0.0, (20.0, 0.0), ((0.0, 6.0),), ahead)
    assert intent == GoTo((0.0, 6.0), 2.0, Behaviour.EVADE) and planner.last_reason == "refuge"
    (intent,) = EvadePlanner(EvadeConfig(check_s=0.0), 2.0).plan(0.0, (0.0, 0.0), 0.0, (20.0, 0.0), (), ahead)
    assert isinstance(intent, GoTo)
    target_bearing = math.atan2(intent.target[1], intent.target[0])
    assert abs(target_bearing) > math.radians(30)  # not at the drone
    assert math.dist((0.0, 0.0), intent.target) == pytest.approx(20.0)  # leg_m along the heading


def test_a_band_heading_through_the_goal_stops_at_the_goal_and_any_other_runs_the_leg():
    # A drone 5 m east of the goal 10 m north: it gets to the goal in 4.5 s, before the rover's 5 s, so
    # the race is lost; but north itself keeps 2.04 m and is the safe heading nearest the goal's bearing.
    planner = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)
    assert planner.plan(0.0, (0.0, 0.0), 0.0, (10.0, 0.0), (), [ThreatEstimate((10.0, 5.0))]) == [
        GoTo((10.0, 0.0), 2.0, Behaviour.EVADE)]
    assert planner.last_reason == "band" and planner.choice.index == 0
    # 3 m east of the goal it closes north off; 345 degrees is the nearest safe heading: a 20 m leg along it.
    (intent,) = EvadePlanner(EvadeConfig(check_s=0.0), 2.0).plan(0.0, (0.0, 0.0), 0.0, (10.0, 0.0), (),
                                                      [ThreatEstimate((10.0, 3.0))])
    assert intent.target == pytest.approx((20 * math.cos(math.radians(-15)), 20 * math.sin(math.radians(-15))))


def test_with_no_safe_heading_a_goal_still_reached_first_beats_a_heading_predicted_caught():
    # A 1.5 m/s drone 0.9 m behind: no heading keeps 2 m, but the rover (2 m/s) still gets everywhere on
    # its 4 m to the goal first; the closest call is where it stands, (0.9 - 0.5) / 1.5 = 0.27 s.
    planner = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)
    chaser = [ThreatEstimate((-0.9, 0.0), (1.5, 0.0))]
    assert planner.plan(0.0, (0.0, 0.0), 0.0, (4.0, 0.0), (), chaser) == [GoTo((4.0, 0.0), 2.0, Behaviour.EVADE)]
    assert planner.last_reason == "race_goal" and not planner.choice.safe
    assert planner.choice.lead_s == pytest.approx(0.4 / 1.5)


def test_inside_a_hideaway_the_rover_stays_while_a_threat_is_near():
    planner = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)
    refuge = (5.0, 5.0)
    near = [ThreatEstimate((5.0, 15.0))]  # 10 m away: within refuge_stay_m = 15
    assert planner.plan(0.0, (5.3, 5.0), 0.0, (20.0, 0.0), (refuge,), near) == [Hold(Behaviour.EVADE)]
    assert planner.last_reason == "refuge_stay"
    far = [ThreatEstimate((5.0, 25.0))]  # 20 m away: free to go; the race to the goal is won
    assert planner.plan(0.1, (5.3, 5.0), 0.0, (20.0, 0.0), (refuge,), far)[0].target == (20.0, 0.0)


def test_hysteresis_keeps_a_choice_for_its_replan_time_and_drops_it_at_once_when_unsafe():
    planner = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)  # replan_s = 1, switch_margin_m = 0.5
    planner.plan(0.0, (0.0, 0.0), 0.0, None, (), [ThreatEstimate((8.0, 0.0))])
    # No goal: the largest separation, 110 degrees (6.09 m).
    assert degrees_of(planner) == pytest.approx(110.0) and planner.last_reason == "band"
    first_target = planner.choice.target
    # The drone drifts 0.3 m east: on its own the planner would now take 250 degrees (6.13 m) ...
    nudged = [ThreatEstimate((8.0, 0.3))]
    alone = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)
    alone.plan(0.5, (0.0, 0.0), 0.0, None, (), nudged)
    assert degrees_of(alone) == pytest.approx(250.0)
    # ... but the held 110 degrees is still safe (6.05 m): kept within replan_s ...
    assert planner.plan(0.5, (0.0, 0.0), 0.0, None, (), nudged) == [GoTo(first_target, 2.0, Behaviour.EVADE)]
    assert planner.choice.t == 0.0
    # ... and after it too, since 6.13 m is not 0.5 m better than 6.05 m; confirmed at 1.5 s.
    planner.plan(1.5, (0.0, 0.0), 0.0, None, (), nudged)
    assert degrees_of(planner) == pytest.approx(110.0) and planner.choice.t == 1.5
    assert planner.choice.target == first_target
    # A drone now 4 m out along 110 degrees makes it unsafe: switched at once, inside the hold time.
    on_course = [ThreatEstimate((4 * math.cos(math.radians(110)), 4 * math.sin(math.radians(110))))]
    planner.plan(1.7, (0.0, 0.0), 0.0, None, (), on_course)
    assert degrees_of(planner) != pytest.approx(110.0)
    assert planner.choice.safe and planner.choice.t == 1.7 and planner.last_reason == "band"


def test_a_race_being_run_is_kept_until_its_lead_falls_below_the_margin_less_the_hysteresis():
    # A drone y metres east of the goal (10 m north) is there in y - 0.5 s, the rover in 5 s: lead y - 5.5.
    def drone_east_of_goal(y):
        return [ThreatEstimate((10.0, y))]

    planner = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)  # race_margin_s = 1, race_hysteresis_s = 0.5
    planner.plan(0.0, (0.0, 0.0), 0.0, (10.0, 0.0), (), drone_east_of_goal(6.7))
    assert planner.last_reason == "race_goal" and planner.choice.lead_s == pytest.approx(1.2)
    # Lead 0.8 s: a fresh decision would not start this race (0.8 < 1), the running one goes on (0.8 >= 0.5).
    fresh = EvadePlanner(EvadeConfig(check_s=0.0), 2.0)
    fresh.plan(0.1, (0.0, 0.0), 0.0, (10.0, 0.0), (), drone_east_of_goal(6.3))
    assert fresh.last_reason == "band"
    planner.plan(0.1, (0.0, 0.0), 0.0, (10.0, 0.0), (), drone_east_of_goal(6.3))
    assert planner.last_reason == "race_goal" and planner.choice.lead_s == pytest.approx(0.8)
    # Lead 0.3 s: given up at once.
    planner.plan(0.2, (0.0, 0.0), 0.0, (10.0, 0.0), (), drone_east_of_goal(5.8))
    assert planner.last_reason == "band"


def test_the_start_lead_is_the_threat_time_to_the_rover_less_the_turn_in_place():
    # Goal 10 m south of a rover facing north: a pi - 0.1 rad turn (3.04 s at 1 rad/s) before it moves.
    rover = RoverModel(2.0, 1.0, 0.1)
    model = ThreatModel(1.0, None, 0.5)
    near = threat_arrays([ThreatEstimate((1.5, 0.0))], model)  # 1.0 m to go at 1 m/s
    result = race((0.0, 0.0), 0.0, (-10.0, 0.0), near, rover, model, 1.0, 0.5)
    assert result.start_lead_s == pytest.approx(1.0 - (math.pi - 0.1))
    assert race((0.0, 0.0), 0.0, (-10.0, 0.0), threat_arrays([], model), rover, model, 1.0, 0.5).start_lead_s == math.inf


def test_a_race_lost_where_the_rover_stands_is_dropped_whatever_the_hysteresis():
    # Goal 10 m south, rover facing it; a drone 9 m north is far behind: race won, held.
    planner = EvadePlanner(EvadeConfig(check_s=0.0, race_hysteresis_s=10.0), 2.0)
    planner.plan(0.0, (0.0, 0.0), math.pi, (-10.0, 0.0), (), [ThreatEstimate((9.0, 0.0))])
    assert planner.last_reason == "race_goal"
    # Now the rover faces north (its turn takes 3 s) and the drone is 1 m away: the whole-path lead
    # (-2 s) is within the hysteresis, but the drone reaches the rover while it turns: given up.
    planner.plan(0.1, (0.0, 0.0), 0.0, (-10.0, 0.0), (), [ThreatEstimate((0.0, 1.0))])
    assert planner.last_reason != "race_goal"


def test_time_within_counts_the_steps_below_the_distance():
    profile = np.array([[0.1, 3.0], [0.4, 3.0], [0.7, 0.2], [0.2, 3.0]])  # (steps, headings)
    assert time_within(profile, 0.5, 0.25).tolist() == [0.75, 0.25]


def test_when_every_heading_is_caught_at_once_the_shortest_exposure_is_taken():
    headings = candidate_headings(4)  # N, E, S, W
    separations = np.zeros(4)
    captures = np.full(4, 0.25)
    exposures = np.array([1.0, 0.25, 2.0, 0.5])
    pick = choose_heading(headings, separations, 2.0, 0.0, 0.0, captures, exposures)
    assert pick.index == 1 and not pick.safe


def test_a_held_unsafe_heading_gives_way_to_one_that_leaves_the_threats_reach_sooner():
    # Chosen with the drone 2.5 m north: no heading keeps 2 m, 285 degrees keeps the most (0.93 m).
    planner = EvadePlanner(EvadeConfig(check_s=0.0, replan_s=100.0), 2.0)
    planner.plan(0.0, (0.0, 0.0), 0.0, None, (), [ThreatEstimate((2.5, 0.0), (-1.0, 0.0))])
    assert planner.last_reason == "no_safe_band" and math.degrees(planner.choice.heading) == pytest.approx(285.0)
    # The rover could not act on it (held still); the drone now sits 0.1 m behind it. Both 285 degrees
    # (a 75-degree turn first) and straight on are caught at once (separation 0, both): by separation
    # alone the held heading would stay; straight on leaves the drone's reach 1.25 s sooner.
    planner.plan(0.1, (0.0, 0.0), 0.0, None, (), [ThreatEstimate((-0.1, 0.0), (1.0, 0.0))])
    choice = planner.choice
    assert math.degrees(choice.heading) == pytest.approx(0.0)
    assert (choice.capture_s, choice.exposure_s) == (0.25, 0.25)


def test_behaviour_planner_hands_evade_to_the_evade_planner_and_forgets_it_afterwards():
    planner = BehaviourPlanner(BehaviourConfig(), np.random.default_rng(0))
    threat = ThreatEstimate((-10.0, 0.0))
    intents = planner.plan(Behaviour.EVADE, 0.0, (0.0, 0.0), (-10.0, 0.0), (20.0, 0.0), (), threats=(threat,))
    assert intents == [GoTo((20.0, 0.0), 2.0, Behaviour.EVADE)]  # max_speed_mps; flee stays at 2v = 1 m/s
    assert planner.plan(Behaviour.FLEE, 0.1, (0, 0), (-10, 0), (20, 0), ()) == [GoTo((20, 0), 1.0, Behaviour.FLEE)]
    assert planner.evade.choice is None and planner.evade.last_reason is None
    slower = BehaviourPlanner(BehaviourConfig(evade={"speed_mps": 1.5}), np.random.default_rng(0))
    assert slower.plan(Behaviour.EVADE, 0.0, (0, 0), None, (20.0, 0.0), ())[0].speed_mps == 1.5


# ------------------------------------------------------------------ in the core

# The paper's weights (25) make r_TOTAL reach 20 only when a 1 m/s drone is about 2 m away; four
# times the distance and sound weights bring evade in at about 5 m, where there is a choice to make.
EVADE_CONFIG = GuardianConfig.model_validate({
    "risk": {"distance": {"weight": 100}, "sound": {"weight": 100}},
    "trigger": {"enabled": ["evade"], "thresholds": {"evade": 20}},
    "tracking": {"enabled": True},
})


def chase(config: GuardianConfig, seconds: float = 30.0, dt: float = 0.1) -> dict:
    """A drone starting near the goal chases the rover at 1 m/s (pure pursuit); the rover follows the
    intents as the simulated rover does (turn in place beyond 0.1 rad, then drive; stop at 0.2 m).

    Returns every intent as (t, intent, rover, drone, evade reason), the closest the drone came,
    and whether the rover delivered.
    """
    core = GuardianCore(config, np.random.default_rng(0))
    goal = (20.0, 0.0)
    core.handle(MissionGoal(0.0, goal), 0.0)
    rover, heading, drone = (0.0, 0.0), 0.0, (14.0, 2.0)
    target, speed = goal, 0.5
    emitted, closest = [], math.inf
    for k in range(int(round(seconds / dt))):
        t = k * dt
        core.handle(ThreatPosition(t, "drone", (*drone, -1.7), source="sim"), t)
        intents = core.handle(OwnState(t, (*rover, 0.0), heading_rad=heading, battery_pct=100.0), t)
        reason = core.record(t, intents).get("evade", {}).get("reason")
        emitted += [(round(t, 1), intent, rover, drone, reason) for intent in intents]
        for intent in intents:
            if isinstance(intent, GoTo):
                target, speed = intent.target, intent.speed_mps
            elif isinstance(intent, ResumeTask):
                target, speed = goal, 0.5
            elif isinstance(intent, Hold):
                speed = 0.0
        to_target = math.dist(rover, target)
        if speed > 0.0 and to_target > 0.2:
            error = (math.atan2(target[1] - rover[1], target[0] - rover[0]) - heading + math.pi) % (2 * math.pi)
            error -= math.pi
            if abs(error) > 0.1:
                heading += max(-dt, min(dt, error))
            else:
                heading += error
                travel = min(speed * dt, to_target)
                rover = (rover[0] + travel * math.cos(heading), rover[1] + travel * math.sin(heading))
        gap = math.dist(rover, drone)
        step = min(1.0 * dt, gap)
        drone = (drone[0] + step * (rover[0] - drone[0]) / gap, drone[1] + step * (rover[1] - drone[1]) / gap)
        closest = min(closest, math.dist(rover, drone))
        if math.dist(rover, goal) <= 0.2 or closest < 0.15:
            break
    return {"emitted": emitted, "closest_m": closest, "delivered": math.dist(rover, goal) <= 0.2}


def bearing(a, b) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def test_evade_in_the_core_is_deterministic():
    first, second = chase(EVADE_CONFIG), chase(EVADE_CONFIG)
    assert first == second
    assert sum(intent.behaviour is Behaviour.EVADE for _, intent, *_ in first["emitted"]) >= 2


def test_evade_goes_round_a_drone_coming_from_the_goal_side_where_flee_runs_into_it():
    evaded = chase(EVADE_CONFIG)
    legs = [(intent, rover, drone, reason) for _, intent, rover, drone, reason in evaded["emitted"]
            if intent.behaviour is Behaviour.EVADE]
    assert legs and {reason for *_, reason in legs} <= set(REASONS)
    assert any(reason == "band" for *_, reason in legs)
    for intent, rover, drone, reason in legs:
        if reason in ("band", "no_safe_band"):  # a heading chosen against the drone: never at it
            off = abs((bearing(rover, intent.target) - bearing(rover, drone) + math.pi) % (2 * math.pi) - math.pi)
            assert off > math.radians(30), (intent, rover, drone)
    assert evaded["closest_m"] > 1.0 and evaded["delivered"]
    fleeing = GuardianConfig.model_validate(
        EVADE_CONFIG.model_dump() | {"trigger": {"enabled": ["flee"], "thresholds": {"flee": 20}}})
    fled = chase(fleeing)
    assert {intent.target for _, intent, *_ in fled["emitted"] if isinstance(intent, GoTo)} == {(20.0, 0.0)}
    assert fled["closest_m"] < 0.15 and not fled["delivered"]  # flee drives at the goal, through the drone


def test_the_first_evade_leg_bears_away_from_the_drone():
    config = EVADE_CONFIG
    core = GuardianCore(config, np.random.default_rng(0))
    core.handle(MissionGoal(0.0, (20.0, 0.0)), 0.0)
    for k in range(200):  # the rover parked at the origin, the drone coming straight down from the goal
        t = k * 0.1
        drone = (max(0.5, 14.0 - 1.5 * t), 0.0, -1.7)
        core.handle(ThreatPosition(t, "drone", drone, source="sim"), t)
        intents = core.handle(OwnState(t, (0.0, 0.0, 0.0), heading_rad=0.0, battery_pct=100.0), t)
        if any(i.behaviour is Behaviour.EVADE for i in intents):
            break
    (intent,) = intents
    assert isinstance(intent, GoTo) and core.record(t, intents)["evade"]["reason"] in ("band", "no_safe_band")
    bearing = math.degrees(math.atan2(intent.target[1], intent.target[0]))
    assert abs(bearing) >= 30.0  # the drone is dead ahead (bearing 0): evade does not go at it


def test_records_carry_evade_only_when_it_is_enabled():
    paper = GuardianCore(GuardianConfig(), np.random.default_rng(0))
    paper.handle(OwnState(0.0, (0.0, 0.0, 0.0)), 0.0)
    assert "evade" not in paper.record(0.0, [])
    assert not paper.uses_motion  # the paper's factors: no velocities computed
    evading = GuardianCore(EVADE_CONFIG, np.random.default_rng(0))
    evading.handle(OwnState(0.0, (0.0, 0.0, 0.0)), 0.0)
    assert evading.record(0.0, [])["evade"] == {"reason": None} and evading.uses_motion


# ------------------------------------------------------------------ configuration


@pytest.mark.parametrize(
    "text, key, reason",
    [
        ("[behaviours.evade]\nheadings = 30\n", "behaviours.evade.headings", "greater than or equal to 36"),
        ("[behaviours.evade]\nspeed_mps = 2.5\n", "behaviours.evade",
         "speed_mps (2.5) must not exceed behaviours.max_speed_mps (2.0)"),
        ("[behaviours]\nmax_speed_mps = 1.0\n[behaviours.evade]\nspeed_mps = 1.5\n", "behaviours.evade",
         "speed_mps (1.5) must not exceed behaviours.max_speed_mps (1.0)"),
        ("[behaviours.evade]\nstep_s = 9\n", "behaviours.evade", "step_s (9.0) must not exceed horizon_s (8.0)"),
        ("[trigger]\nenabled = ['evade']\n", "trigger", "thresholds.evade is not set"),
    ],
)
def test_evade_config_errors_name_the_key(tmp_path, text, key, reason):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert caught.value.key == key and reason in caught.value.reason


def test_evade_is_enabled_like_any_response_and_defaults_to_the_max_speed(tmp_path):
    path = tmp_path / "evade.toml"
    path.write_text("[trigger]\nenabled = ['evade']\n[trigger.thresholds]\nevade = 20\n"
                    "[behaviours]\nmax_speed_mps = 3.0\n[behaviours.evade]\nspeed_mps = 2.5\n")
    config, _ = load_config(path)
    assert config.trigger.enabled == (Behaviour.EVADE,) and config.trigger.thresholds.evade == 20
    assert config.behaviours.evade_speed_mps == 2.5 and config.behaviours.escape_speed_mps == 1.0
    assert BehaviourConfig().evade_speed_mps == 2.0  # None: behaviours.max_speed_mps
    assert GuardianConfig().with_configuration("A").trigger.enabled == (
        Behaviour.FLEE, Behaviour.PROTEAN, Behaviour.REFUGE)  # the paper's A, B, C leave evade out


def test_a_held_choice_is_rechecked_every_check_s_not_every_message():
    planner = EvadePlanner(EvadeConfig(check_s=0.5), 2.0)
    planner.plan(0.0, (0.0, 0.0), 0.0, None, (), [ThreatEstimate((8.0, 0.0))])
    held = planner.choice
    on_course = [ThreatEstimate((4 * math.cos(held.heading), 4 * math.sin(held.heading)))]
    # 0.2 s later, with as many threats: the choice stands unchecked, even though it is now unsafe ...
    planner.plan(0.2, (0.0, 0.0), 0.0, None, (), on_course)
    assert planner.choice is held
    # ... a new threat is checked at once ...
    two = [*on_course, ThreatEstimate((-30.0, 0.0))]
    planner.plan(0.3, (0.0, 0.0), 0.0, None, (), two)
    assert planner.choice.heading != held.heading and planner.choice.t == 0.3
    # ... and after check_s the held one is re-checked and dropped when unsafe.
    again = EvadePlanner(EvadeConfig(check_s=0.5), 2.0)
    again.plan(0.0, (0.0, 0.0), 0.0, None, (), [ThreatEstimate((8.0, 0.0))])
    again.plan(0.5, (0.0, 0.0), 0.0, None, (), on_course)
    assert again.choice.heading != held.heading and again.choice.t == 0.5
