"""World kinematics: turn-then-drive, pursuit, capture, give-up, start delay, parcel, time limit."""

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.config import DroneConfig, Range, RoverConfig, WorldConfig
from sim.scenarios import Scenario
from sim.vehicles import RoverControl, closest_approach
from sim.world import World

RNG = np.random.default_rng(0)


def scenario(drone=(15.0, 15.0), goal=(0.0, 4.0), hover=100.0, drone_heading=0.0):
    return Scenario(0, (0.0, 0.0), 0.0, drone, drone_heading, goal, (-5.0, -5.0), hover, 0.0)


def run(world, state, control, seconds):
    steps = []
    for _ in range(int(round(seconds / world.config.dt_s))):
        step = world.step(state, control, RNG)
        steps.append(step)
        state = step.state
        if step.terminated or step.truncated:
            break
    return steps


def test_rover_turns_in_place_then_drives_straight():
    world = World(WorldConfig())
    state, _ = world.initial(scenario(goal=(0.0, 4.0)), RNG)  # facing north, goal due east
    steps = run(world, state, RoverControl(), 20.0)
    turning = [s for s in steps if s.state.t <= 1.4]  # pi/2 at omega = 1 rad/s is 1.57 s
    assert all((s.state.rover.n, s.state.rover.e) == (0.0, 0.0) for s in turning)
    assert turning[-1].state.rover.heading == pytest.approx(1.4, abs=1e-9)
    last = steps[-1]
    assert last.terminated and last.state.outcome == "goal"
    # 1.57 s of turning + (4 - 0.2) m at 0.5 m/s = 9.17 s
    assert last.state.t == pytest.approx(9.2, abs=0.15)
    assert abs(last.state.rover.n) < 1e-6


def test_guided_speed_is_capped_and_hold_stops():
    world = World(WorldConfig(rover=RoverConfig(max_speed_mps=1.0)))
    state, _ = world.initial(scenario(goal=(30.0, 0.0)), RNG)
    step = run(world, state, RoverControl("guided", (30.0, 0.0), 5.0), 1.0)[-1]
    assert step.state.rover.n == pytest.approx(1.0)
    held = run(world, step.state, RoverControl("hold"), 1.0)[-1]
    assert held.state.rover.n == pytest.approx(1.0) and held.observation.rover_velocity == (0.0, 0.0, 0.0)


def test_start_delay_keeps_the_rover_still():
    world = World(WorldConfig(rover=RoverConfig(start_delay_s=3.0)))
    state, _ = world.initial(scenario(goal=(10.0, 0.0)), RNG)
    steps = run(world, state, RoverControl(), 4.0)
    assert all(s.state.rover.n == 0.0 for s in steps if s.state.t <= 3.0 + 1e-9)
    assert steps[-1].state.rover.n > 0.3


def test_a_start_delay_range_keeps_the_rover_still_until_its_sets_own_start():
    world = World(WorldConfig(rover=RoverConfig(start_delay_s=Range(min=2.0, max=12.0))))
    drawn = replace(scenario(goal=(10.0, 0.0)), rover_start_s=5.0)
    steps = run(world, world.initial(drawn, RNG)[0], RoverControl(), 6.0)
    assert all(s.state.rover.n == 0.0 for s in steps if s.state.t <= 5.0 + 1e-9)
    assert steps[-1].state.rover.n > 0.3
    # A scenario that carries no start of its own (one read from a file) starts at the range's earliest.
    steps = run(world, world.initial(scenario(goal=(10.0, 0.0)), RNG)[0], RoverControl(), 3.0)
    assert all(s.state.rover.n == 0.0 for s in steps if s.state.t <= 2.0 + 1e-9)
    assert steps[-1].state.rover.n > 0.3


def test_drone_hovers_then_catches_a_stationary_rover():
    world = World(WorldConfig())
    state, _ = world.initial(scenario(drone=(3.0, 0.0), goal=(30.0, 30.0), hover=2.0, drone_heading=math.pi), RNG)
    steps = run(world, state, RoverControl("hold"), 20.0)
    assert all(s.state.drone.n == 3.0 for s in steps if s.state.t < 2.0 - 1e-9)
    last = steps[-1]
    assert last.terminated and last.state.outcome == "captured"
    # 2 s hover, then (3 - 0.15) m at 0.5 m/s: capture at ~7.7 s
    assert last.state.t == pytest.approx(7.7, abs=0.15)
    assert last.state.min_distance_m < 0.15


def test_observation_sees_the_drone_above_the_ground():
    world = World(WorldConfig())
    _, observation = world.initial(scenario(drone=(3.0, 4.0)), RNG)
    assert observation.threat_position == (3.0, 4.0, -1.7)
    assert observation.battery_pct == 100.0


def test_cautious_drone_gives_up_at_fifteen_seconds_and_flies_home():
    world = World(WorldConfig(mode="cautious"))
    state, _ = world.initial(scenario(drone=(20.0, 0.0), goal=(-30.0, 0.0), hover=0.0, drone_heading=math.pi), RNG)
    steps = run(world, state, RoverControl("hold"), 40.0)
    by_time = {round(s.state.t, 1): s.state.drone for s in steps}
    assert by_time[14.9].phase == "pursue" and by_time[15.0].phase == "home"
    closest = min(by_time.items(), key=lambda kv: kv[1].n)
    assert closest[0] == pytest.approx(15.0, abs=0.11)  # it turns back at the give-up time
    assert by_time[40.0].phase == "landed" and not steps[-1].terminated


def test_released_parcel_lures_a_drone_that_prefers_it():
    world = World(WorldConfig(drone=DroneConfig(parcel_preference=1.0)))
    state, _ = world.initial(scenario(drone=(4.0, 0.0), goal=(-30.0, 0.0), hover=0.0, drone_heading=math.pi), RNG)
    first = world.step(state, RoverControl("guided", (-30.0, 0.0), 1.0, release_parcel=True), RNG)
    assert first.state.parcel == (0.0, 0.0) and first.state.drone_wants_parcel
    assert first.observation.parcel_released
    steps = run(world, first.state, RoverControl("guided", (-30.0, 0.0), 1.0), 30.0)
    assert any(s.state.parcel_taken for s in steps)
    assert not any(s.state.outcome == "captured" for s in steps)


def test_time_limit_truncates():
    world = World(WorldConfig(time_limit_s=2.0))
    state, _ = world.initial(scenario(goal=(30.0, 0.0)), RNG)
    last = run(world, state, RoverControl("hold"), 5.0)[-1]
    assert last.truncated and not last.terminated and last.state.outcome == "timeout"
    with pytest.raises(ValueError, match="over"):
        world.step(last.state, RoverControl(), RNG)


def test_closest_approach_catches_a_pass_between_samples():
    # Two points crossing head-on at 1.5 m/s relative: 0.3 m apart at both ends, 0 in between.
    assert closest_approach((-0.15, 0.0), (0.15, 0.0), (0.15, 0.0), (-0.15, 0.0)) == pytest.approx(0.0)
    assert closest_approach((0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (2.0, 0.0)) == pytest.approx(1.0)


def test_noise_and_dropouts_are_seeded():
    config = WorldConfig.model_validate({"sensing": {"position_sigma_m": 0.5, "dropout": 0.3}})
    world = World(config)
    sc = Scenario(0, (0.0, 0.0), 0.0, (5.0, 5.0), 0.0, (1.0, 1.0), (2.0, 2.0), 5.0, 0.0)
    readings = [[world.observe(world.initial(sc, rng)[0], rng).threat_position for _ in range(50)]
                for rng in (np.random.default_rng(3), np.random.default_rng(3))]
    assert readings[0] == readings[1]
    lost = sum(r is None for r in readings[0])
    assert 5 <= lost <= 30
    seen = [r for r in readings[0] if r is not None]
    assert all(r != (5.0, 5.0, -1.7) for r in seen)


def test_first_reading_time_hides_the_drone():
    world = World(WorldConfig())
    sc = Scenario(0, (0.0, 0.0), 0.0, (5.0, 5.0), 0.0, (1.0, 1.0), (2.0, 2.0), 5.0, first_reading_s=1.0)
    state, observation = world.initial(sc, RNG)
    assert observation.threat_position is None
    steps = run(world, state, RoverControl("hold"), 1.0)
    assert steps[-1].observation.threat_position is not None


def test_advance_is_step_without_the_observation_draw_for_draw():
    # Noisy, lossy, delayed sensing draws from the generator every step: advance must draw the same.
    config = WorldConfig.model_validate({"sensing": {"position_sigma_m": 0.5, "dropout": 0.2, "latency_s": 0.2}})
    world = World(config)
    sc = scenario(drone=(6.0, 6.0), goal=(30.0, 0.0), hover=1.0)
    stepped_rng, advanced_rng = np.random.default_rng(11), np.random.default_rng(11)
    stepped, _ = world.initial(sc, stepped_rng)
    advanced, _ = world.initial(sc, advanced_rng)
    control = RoverControl("hold")  # parked, so the drone comes and catches it
    while stepped.outcome is None:
        stepped = world.step(stepped, control, stepped_rng).state
        advanced = world.advance(advanced, control, advanced_rng)
        assert advanced == stepped
    assert stepped.outcome == "captured"
    assert advanced_rng.random() == stepped_rng.random()
    with pytest.raises(ValueError, match="over"):
        world.advance(advanced, control, advanced_rng)
