"""The escape oracle: inescapable when nothing could have moved in time, escapable when a dash outruns the drone."""

import csv
import math

import numpy as np

from sim import oracle
from sim.campaign import load_campaign, run_campaign
from sim.campaign_outputs import write_csv
from sim.config import DroneConfig, HideawayConfig, RoverConfig, WorldConfig
from sim.scenarios import Scenario


def scenario(drone, goal=(0.0, 30.0), refuge=(-200.0, -200.0), first_reading_s=0.0):
    return Scenario(0, (0.0, 0.0), 0.0, drone, math.pi, goal, refuge, 0.0, first_reading_s)


def test_a_drone_starting_within_reach_of_a_parked_rover_is_inescapable():
    world = WorldConfig(rover=RoverConfig(start_delay_s=13.0), drone=DroneConfig(speed_mps=1.0))
    assert not oracle.escapable(world, 1, scenario(drone=(0.5, 0.0)))


def test_a_straight_dash_that_outruns_the_drone_is_escapable():
    world = WorldConfig(time_limit_s=200.0, drone=DroneConfig(speed_mps=1.0))
    # the drone is 10 m south; the goal is 30 m north: at 2 m/s the rover is there in 15 s
    assert oracle.escapable(world, 1, scenario(drone=(-10.0, 0.0), goal=(30.0, 0.0)))


def test_a_heading_away_saves_a_rover_whose_goal_lies_behind_the_drone():
    world = WorldConfig(time_limit_s=200.0, drone=DroneConfig(speed_mps=1.0, turn_rate_radps=0.8))
    sc = scenario(drone=(10.0, 0.0), goal=(30.0, 0.0))  # the drone sits on the way to the goal
    state = oracle.first_reading_state(oracle.World(world), sc, np.random.default_rng(0))
    targets = oracle.policy_targets(state)
    assert targets[0] == sc.goal and targets[1] == sc.refuge
    away = targets[2]
    assert away[0] < -400.0  # the first heading tried is straight away from the drone (south)
    assert oracle.escapable(world, 1, sc)


def test_a_faster_drone_is_escaped_only_through_a_protecting_hideaway():
    drone = DroneConfig(speed_mps=2.5, turn_rate_radps=1.5)
    sc = scenario(drone=(-8.0, 0.0), goal=(200.0, 0.0), refuge=(6.0, 0.0))
    assert not oracle.escapable(WorldConfig(time_limit_s=200.0, drone=drone), 1, sc)
    protected = WorldConfig(time_limit_s=200.0, drone=drone, hideaway=HideawayConfig(protects=True))
    assert oracle.escapable(protected, 1, sc)


def test_escapable_is_a_column_of_the_campaign_csv(tmp_path):
    campaign = load_campaign("config/campaigns/efficacy/fast.toml", sets=4, seed=5)
    results, _ = run_campaign(campaign, workers=1)
    write_csv(results, tmp_path / "encounters.csv")
    rows = list(csv.DictReader(open(tmp_path / "encounters.csv")))
    assert len(rows) == 4 * len(campaign.configurations)
    assert {row["escapable"] for row in rows} <= {"0", "1"}
    by_set = {}
    for row in rows:  # once per set and mode: every configuration of a set carries the same verdict
        by_set.setdefault(row["set"], set()).add(row["escapable"])
    assert all(len(verdicts) == 1 for verdicts in by_set.values())
