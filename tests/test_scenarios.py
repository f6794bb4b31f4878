"""Seeded initial sets: geometry as docs/paper-model.md, "Initial sets", states it, and per-set determinism."""

import math

from sim.config import Range, RoverConfig, WorldConfig
from sim.scenarios import generate

WORLD = WorldConfig.model_validate({"drone": {"launch_hover_s": {"min": 2, "max": 17}}})


def test_same_seed_same_set_and_independent_of_how_many_are_drawn():
    assert generate(2017, 42, WORLD) == generate(2017, 42, WORLD)
    assert [generate(2017, k, WORLD) for k in range(3)] == [generate(2017, k, WORLD) for k in range(10)][:3]
    assert generate(2017, 1, WORLD) != generate(2017, 2, WORLD)
    assert generate(2017, 1, WORLD) != generate(2018, 1, WORLD)


def test_geometry_matches_the_paper():
    sets = [generate(7, k, WORLD) for k in range(300)]
    distances = [math.dist(s.rover, s.drone) for s in sets]
    assert min(distances) >= 2.5 and max(distances) <= 20.0
    assert 9.0 < sorted(distances)[150] < 14.5  # median near 11.25 for uniform 2.5..20
    assert all(abs(c) <= 5.0 for s in sets for c in s.goal)
    assert all(math.dist(s.goal, s.rover) >= 1.0 for s in sets)
    assert all(abs(c) <= 10.0 for s in sets for c in s.refuge)
    assert all(2.0 <= s.drone_hover_s <= 17.0 for s in sets)
    assert all(s.rover == (0.0, 0.0) for s in sets)


def test_a_start_delay_range_is_drawn_once_per_set_after_the_papers_draws():
    ranged = WORLD.model_copy(update={"rover": RoverConfig(start_delay_s=Range(min=2.0, max=12.0))})
    sets = [generate(7, k, ranged) for k in range(100)]
    assert all(2.0 <= s.rover_start_s <= 12.0 for s in sets) and len({s.rover_start_s for s in sets}) == 100
    assert [s.drone for s in sets[:5]] == [generate(7, k, WORLD).drone for k in range(5)]  # nothing else moves
    assert generate(7, 0, WORLD).rover_start_s is None  # a fixed delay is the world's, not the set's


def test_the_drone_can_start_a_bearing_off_the_route_to_the_goal():
    ahead = WorldConfig.model_validate({"drone": {"start_distance_m": {"min": 7, "max": 20},
                                                  "start_bearing_off_goal_deg": {"min": 15, "max": 80}}})
    offsets = []
    for k in range(200):
        s = generate(7, k, ahead)
        to_goal = math.atan2(s.goal[1] - s.rover[1], s.goal[0] - s.rover[0])
        to_drone = math.atan2(s.drone[1] - s.rover[1], s.drone[0] - s.rover[0])
        offsets.append(math.degrees(math.remainder(to_drone - to_goal, 2 * math.pi)))
        assert 7.0 - 1e-9 <= math.dist(s.rover, s.drone) <= 20.0 + 1e-9
    assert all(15.0 - 1e-6 <= abs(o) <= 80.0 + 1e-6 for o in offsets)
    assert min(offsets) < 0 < max(offsets)  # either side of the route
    anywhere = WorldConfig.model_validate({"drone": {"start_bearing_off_goal_deg": "any"}})
    assert generate(7, 3, anywhere) == generate(7, 3, WorldConfig())  # "any" is the paper's draw
