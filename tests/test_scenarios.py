"""Seeded initial sets: geometry as PAPER_MODEL.md states it, and per-set determinism."""

import math

from sim.config import WorldConfig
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
