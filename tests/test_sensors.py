"""Sensor models in the world: off by default (exact, every step, no randomness drawn); seeded when on."""

import numpy as np
import pytest

from sim.config import SensingConfig, SourceConfig
from sim.sensors import PRIMARY, SensingState, sense

TRUTH, ROVER = (5.0, 5.0, -1.7), (0.0, 0.0, 0.0)


def run(config, seconds=2.0, dt=0.1, seed=0, first=0.0):
    rng, state, out = np.random.default_rng(seed), SensingState(), []
    for k in range(int(round(seconds / dt)) + 1):
        t = round(k * dt, 9)
        state, readings = sense(state, t, dt, (TRUTH,), ROVER, first, config, rng)
        out.append((t, readings))
    return out, rng


def test_default_sensing_is_exact_every_step_and_draws_nothing():
    out, rng = run(SensingConfig())
    assert all(len(r) == 1 and r[0].position == TRUTH and r[0].t == t and r[0].source == PRIMARY for t, r in out)
    assert rng.random() == np.random.default_rng(0).random()  # the generator was never used


def test_rate_latency_and_first_reading():
    out, _ = run(SensingConfig(rate_hz=5.0, latency_s=0.2, first_reading_s={"min": 0.5, "max": 0.5}), first=0.5)
    arrivals = [(t, r.t) for t, readings in out for r in readings]
    # taken every 0.2 s from 0.6 s on (0.4 s was before the first reading), each arriving 0.2 s later
    assert arrivals == [(pytest.approx(taken + 0.2), pytest.approx(taken)) for taken in (0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8)]


def test_noise_dropouts_and_false_alarms_are_seeded():
    config = SensingConfig(sources={"radar": SourceConfig(identified=False, position_sigma_m=0.5, dropout=0.1,
                                                          false_alarms_per_s=5.0, clutter_range_m=20.0)})
    a, _ = run(config, seconds=20.0, seed=3)
    b, _ = run(config, seconds=20.0, seed=3)
    assert a == b
    radar = [r for _, readings in a for r in readings if r.source == "radar"]
    true, false = [r for r in radar if not r.false_alarm], [r for r in radar if r.false_alarm]
    assert 160 <= len(true) <= 200  # 201 samples, 10 % lost
    assert 60 <= len(false) <= 140  # 5 per second for 20 s
    assert all(not r.identified and abs(r.position[0]) <= 20.0 and r.position[2] <= 0.0 for r in false)
    spread = np.std([r.position for r in true], axis=0)
    assert spread == pytest.approx([0.5, 0.5, 0.5], abs=0.1)


def test_clutter_needs_an_anonymous_source():
    with pytest.raises(ValueError, match="identity"):
        SourceConfig(false_alarms_per_s=1.0)
    with pytest.raises(ValueError, match="primary"):
        SensingConfig(sources={"sim": SourceConfig()})
