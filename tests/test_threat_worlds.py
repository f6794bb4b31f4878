"""The efficacy suite's worlds: pursuit laws, ambush, several drones, launch, sensing range, a hideaway that protects."""

import math

import numpy as np
import pytest

from guardian.config import GuardianConfig, TrackingConfig
from guardian.core import GuardianCore
from sim.campaign import feed, threat_id
from sim.config import AmbushConfig, DroneConfig, HideawayConfig, Range, SensingConfig, WorldConfig
from sim.pursuit import interception_time
from sim.scenarios import DroneStart, Scenario, generate
from sim.vehicles import RoverControl
from sim.world import World

RNG = np.random.default_rng(0)
EAST = math.pi / 2


def scenario(drone=(20.0, 10.0), drone_heading=math.pi, goal=(0.0, 1000.0), refuge=(-100.0, -100.0),
             rover_heading=EAST, others=(), launch=0.0, hover=0.0):
    return Scenario(0, (0.0, 0.0), rover_heading, drone, drone_heading, goal, refuge, hover, 0.0,
                    drone_launch_s=launch, other_drones=tuple(others))


def play(world, state, control, seconds):
    for _ in range(int(round(seconds / world.config.dt_s))):
        state = world.step(state, control, RNG).state
        if state.outcome is not None:
            break
    return state


def capture(pursuit: str):
    """A rover crossing east at 1.2 m/s; the drone (1.5 m/s) starts 20 m north of its path, 10 m ahead, facing south."""
    config = WorldConfig(time_limit_s=100.0, drone=DroneConfig(speed_mps=1.5, turn_rate_radps=1.0, pursuit=pursuit))
    world = World(config)
    state, _ = world.initial(scenario(), RNG)
    end = play(world, state, RoverControl("guided", (0.0, 1000.0), 1.2), 100.0)
    assert end.outcome == "captured", pursuit
    return end


def test_interception_time_matches_the_triangle():
    # target 10 m north moving east at 1 m/s, chaser at sqrt(2) m/s: 100 + t^2 = 2 t^2, so t = 10 s.
    assert interception_time((10.0, 0.0), (0.0, 1.0), math.sqrt(2.0)) == pytest.approx(10.0)
    # a chaser slower than a target running straight away never intercepts it
    assert interception_time((10.0, 0.0), (1.0, 0.0), 0.5) is None


def test_lead_and_navigation_intercept_a_crossing_rover_that_pure_pursuit_trails():
    pure, lead, pn = capture("pure"), capture("lead"), capture("pn")
    # The collision course meets the rover where it will be: 20 m north and 10 m ahead of a 1.2 m/s
    # rover, a 1.5 m/s drone meets it after t with (10 + 1.2 t)^2 + 20^2 = (1.5 t)^2, t = 14.6 s
    # (plus the time to turn). Pure pursuit swings in behind and ends in a tail chase: it catches
    # the rover later and further down the road, flying the rover's own heading (east).
    assert pn.t < pure.t - 8.0 and lead.t < pure.t - 5.0
    assert pn.t == pytest.approx(14.6, abs=1.5)
    assert math.degrees(pure.drone.heading) == pytest.approx(90.0, abs=2.0)
    assert math.degrees(pn.drone.heading) > 120.0  # still crossing from the north when it strikes


def test_acceleration_limit_slows_the_start():
    config = WorldConfig(drone=DroneConfig(speed_mps=2.0, max_accel_mps2=0.5, turn_rate_radps=3.0))
    world = World(config)
    state, _ = world.initial(scenario(drone=(20.0, 0.0), drone_heading=math.pi), RNG)
    state = play(world, state, RoverControl("hold"), 1.0)
    assert state.drone.speed == pytest.approx(0.5, abs=1e-9)  # 1 s at 0.5 m/s^2


def test_an_ambush_drone_waits_until_the_rover_is_within_its_radius():
    ambush = AmbushConfig(goal_distance_m=Range(min=3.0, max=3.0), trigger_radius_m=10.0)
    config = WorldConfig(time_limit_s=100.0, drone=DroneConfig(speed_mps=2.0, ambush=ambush))
    world = World(config)
    start = (0.0, 33.0)  # 3 m beyond the goal at 30 m east
    state, _ = world.initial(scenario(drone=start, goal=(0.0, 30.0)), RNG)
    control = RoverControl("guided", (0.0, 30.0), 0.5)
    state = play(world, state, control, 40.0)  # the rover is 20 m east: 13 m from the drone
    assert (state.drone.n, state.drone.e) == start and state.drone.phase == "hover"
    state = play(world, state, control, 8.0)  # 24 m east: within 10 m
    assert state.drone.phase in ("pursue",) or state.outcome == "captured"
    assert (state.drone.n, state.drone.e) != start


def test_generated_ambush_waits_near_the_goal():
    ambush = AmbushConfig(goal_distance_m=Range(min=2.0, max=6.0))
    from sim.config import ScenarioConfig

    config = WorldConfig(drone=DroneConfig(ambush=ambush),
                         scenarios=ScenarioConfig(goal_distance_m=Range(min=20.0, max=50.0)))
    for k in range(20):
        sc = generate(7, k, config)
        assert 20.0 - 1e-9 <= math.dist(sc.goal, sc.rover) <= 50.0 + 1e-9
        assert 2.0 - 1e-9 <= math.dist(sc.drone, sc.goal) <= 6.0 + 1e-9


def two_drone_world(**sensing):
    return WorldConfig(time_limit_s=100.0, drones=(DroneConfig(speed_mps=1.0), DroneConfig(speed_mps=1.5)),
                       sensing=SensingConfig(**sensing))


def test_two_drones_are_sensed_and_tracked_as_two_threats():
    world = World(two_drone_world(position_sigma_m=0.3, rate_hz=10.0))
    second = DroneStart((-15.0, 0.0), 0.0, 100.0)
    state, observation = world.initial(scenario(drone=(15.0, 0.0), others=[second], hover=100.0), RNG)
    assert {r.target for r in observation.readings} == {0, 1}
    config = GuardianConfig(tracking=TrackingConfig(enabled=True))
    core = GuardianCore(config, np.random.default_rng(1))
    for _ in range(20):
        feed(core, observation)
        state, observation = (lambda s: (s.state, s.observation))(world.step(state, RoverControl("hold"), RNG))
    positions = core.threats.positions(observation.t)
    assert len(positions) == 2
    assert {threat_id(0), threat_id(1)} == {"drone", "drone2"}
    norths = sorted(p[0] for p in positions.values())
    assert norths[0] == pytest.approx(-15.0, abs=1.0) and norths[1] == pytest.approx(15.0, abs=1.0)


@pytest.mark.parametrize("which", [0, 1])
def test_either_drone_can_capture(which):
    world = World(two_drone_world())
    near, far = (0.5, 0.0), (40.0, 40.0)
    first, second = (near, far) if which == 0 else (far, near)
    state, _ = world.initial(scenario(drone=first, others=[DroneStart(second, math.pi, 0.0)]), RNG)
    end = play(world, state, RoverControl("hold"), 5.0)
    assert end.outcome == "captured"


def test_a_sensor_reports_nothing_beyond_its_range():
    world = World(WorldConfig(sensing=SensingConfig(range_m=12.0)))
    far_state, far = world.initial(scenario(drone=(15.0, 0.0), hover=100.0), RNG)
    assert far.readings == () and far.threat_position is None
    _, near = world.initial(scenario(drone=(10.0, 0.0), hover=100.0), RNG)
    assert len(near.readings) == 1  # 10 m across, 1.7 m up: 10.14 m slant range
    # the same with a noisy, rated source
    noisy = World(WorldConfig(sensing=SensingConfig(range_m=12.0, position_sigma_m=0.5, rate_hz=5.0)))
    _, far_noisy = noisy.initial(scenario(drone=(15.0, 0.0), hover=100.0), RNG)
    assert far_noisy.readings == ()


def test_a_drone_before_its_launch_sits_unseen_on_the_ground():
    world = World(WorldConfig(drone=DroneConfig(speed_mps=1.0)))
    state, observation = world.initial(scenario(drone=(5.0, 0.0), launch=3.0), RNG)
    assert state.drone.phase == "grounded" and state.drone.altitude == 0.0 and observation.readings == ()
    state = play(world, state, RoverControl("hold"), 2.9)
    assert (state.drone.n, state.drone.e) == (5.0, 0.0) and not state.readings
    state = play(world, state, RoverControl("hold"), 0.2)
    assert state.drone.phase == "pursue" and state.readings


def protecting_world(give_up_s=None):
    return WorldConfig(time_limit_s=100.0, drone=DroneConfig(speed_mps=1.0),
                       hideaway=HideawayConfig(protects=True, radius_m=1.0, give_up_s=give_up_s))


def test_a_rover_inside_a_protecting_hideaway_is_not_captured():
    world = World(protecting_world())
    state, _ = world.initial(scenario(drone=(3.0, 0.0), refuge=(0.0, 0.0)), RNG)
    end = play(world, state, RoverControl("hold"), 30.0)
    assert end.outcome is None and end.drone.phase == "lost"
    # the paper's hideaway does not protect: the same rover is caught
    paper = World(WorldConfig(time_limit_s=100.0, drone=DroneConfig(speed_mps=1.0)))
    state, _ = paper.initial(scenario(drone=(3.0, 0.0), refuge=(0.0, 0.0)), RNG)
    assert play(paper, state, RoverControl("hold"), 30.0).outcome == "captured"


def test_a_drone_that_lost_the_rover_gives_up_and_flies_home():
    world = World(protecting_world(give_up_s=5.0))
    state, _ = world.initial(scenario(drone=(3.0, 0.0), refuge=(0.0, 0.0)), RNG)
    state = play(world, state, RoverControl("hold"), 4.9)
    assert state.drone.phase == "lost"
    state = play(world, state, RoverControl("hold"), 0.2)
    assert state.drone.phase in ("home", "landed")  # it waited on its start point: home at once


def test_a_rover_leaving_the_hideaway_is_pursued_again():
    world = World(protecting_world())
    state, _ = world.initial(scenario(drone=(3.0, 0.0), refuge=(0.0, 0.0)), RNG)
    state = play(world, state, RoverControl("hold"), 2.0)
    assert state.drone.phase == "lost"
    state = play(world, state, RoverControl("guided", (0.0, 20.0), 0.5), 4.0)
    assert state.drone.phase == "pursue" or state.outcome == "captured"


def test_several_drones_from_different_bearings():
    config = WorldConfig(drones=(DroneConfig(), DroneConfig(bearing_offset_deg=Range(min=90.0, max=270.0))))
    for k in range(30):
        sc = generate(3, k, config)
        first = math.atan2(sc.drone[1], sc.drone[0])
        other = sc.other_drones[0].position
        apart = abs(math.remainder(math.atan2(other[1], other[0]) - first, 2 * math.pi))
        assert apart >= math.pi / 2 - 1e-9


def test_each_drones_entry_extends_the_drone_section():
    config = WorldConfig.model_validate({"drone": {"speed_mps": 1.0, "turn_rate_radps": 0.8},
                                         "drones": [{}, {"speed_mps": 1.5}]})
    first, second = config.drone_configs()
    assert (first.speed_mps, second.speed_mps) == (1.0, 1.5)
    assert second.turn_rate_radps == 0.8
