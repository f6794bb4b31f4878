"""config/paper-2017.toml against the authors' logs: on one hand-made encounter, each calibrated
option moves the risk trace (or the vehicles) the way its comment in the preset says."""

import math
from pathlib import Path

import numpy as np
import pytest

from guardian.config import load_config
from guardian.core import GuardianCore
from guardian.events import MissionGoal
from sim.campaign import control_after, feed
from sim.config import WorldConfig
from sim.scenarios import Scenario
from sim.serve import load_world
from sim.vehicles import RoverControl
from sim.world import World

ROOT = Path(__file__).resolve().parents[1]
CALIBRATED, UNCALIBRATED = ROOT / "config/paper-2017.toml", ROOT / "config/paper-2017-uncalibrated.toml"
LAUNCH_S, ROVER_START_S = 2.0, 6.0
# Goal 10 m north of the rover, which faces it; the drone 12 m out, 45 degrees off that bearing.
SCENARIO = Scenario(0, (0.0, 0.0), 0.0, (12 * math.cos(math.pi / 4), 12 * math.sin(math.pi / 4)), -3 * math.pi / 4,
                    (10.0, 0.0), (-5.0, 5.0), 0.0, 0.0, drone_launch_s=LAUNCH_S, rover_start_s=ROVER_START_S)


def encounter(preset: Path, world: WorldConfig, seconds: float = 12.0) -> dict[float, dict]:
    """The encounter under configuration C (risk assessed, no response), one record per decision."""
    guardian, _ = load_config(preset)
    core = GuardianCore(guardian.with_configuration("C"), np.random.default_rng(0))
    core.handle(MissionGoal(0.0, SCENARIO.goal), 0.0)
    sim = World(world)
    rng = np.random.default_rng(0)
    state, observation = sim.initial(SCENARIO, rng)
    control, out = RoverControl(), {}
    while state.t <= seconds + 1e-9:
        control = control_after(control, feed(core, observation))
        drone = state.drone
        out[round(state.t, 1)] = {
            "factors": dict(core.assessment.contributions),
            "distance": math.dist((state.rover.n, state.rover.e, 0.0), (drone.n, drone.e, drone.altitude)),
            "rover": (state.rover.n, state.rover.e),
            "drone": (drone.n, drone.e),
        }
        step = sim.step(state, control, rng)
        state, observation = step.state, step.observation
    return out


@pytest.fixture(scope="module")
def calibrated():
    return encounter(CALIBRATED, load_world(CALIBRATED).config)


def test_the_drone_launches_seen_and_pursuing_while_the_rover_waits_for_its_drive(calibrated):
    assert all(r["drone"] == calibrated[0.0]["drone"] and "distance" not in r["factors"]
               for t, r in calibrated.items() if t < LAUNCH_S)  # on the ground: not read, not moving
    assert "distance" in calibrated[LAUNCH_S]["factors"]
    assert calibrated[LAUNCH_S + 1]["drone"] != calibrated[0.0]["drone"]
    assert all(r["rover"] == (0.0, 0.0) for t, r in calibrated.items() if t <= ROVER_START_S)
    assert calibrated[ROVER_START_S + 1]["rover"][0] > 0.3  # facing its goal: it drives at once


def test_the_distance_window_opens_two_zeros_before_the_first_reading(calibrated):
    # [0, 0, s(2), s(3), s(4)] closes at 4 s: slope (s(3) + 2 s(4)) / 10 per s, r_d = slope / 14, weight 25.
    s = {t: 100.0 / calibrated[t]["distance"] for t in (3.0, 4.0)}
    assert all(r["factors"]["distance"] == 0.0 for t, r in calibrated.items() if LAUNCH_S <= t < 4.0)
    assert calibrated[4.0]["factors"]["distance"] == pytest.approx(25 / 14 * (s[3.0] + 2 * s[4.0]) / 10)


def test_the_closing_speed_jump_opens_its_window_sampled_every_2_4_s_and_counts_9_6_seconds_later(calibrated):
    samples = [LAUNCH_S + 2.4 * k for k in range(5)]  # 2.0, 4.4, 6.8, 9.2, 11.6
    d = {t: calibrated[round(t, 1)]["distance"] for t in samples}
    speeds = [-d[LAUNCH_S] / 2] + [(d[a] - d[b]) / 2 for a, b in zip(samples, samples[1:])]  # v / 2 s
    slope = sum((k - 2) * v for k, v in enumerate(speeds)) / 10  # per sample, t = 1..5
    assert all(r["factors"]["approach_speed"] == 0.0 for t, r in calibrated.items() if LAUNCH_S <= t < 11.6)
    assert calibrated[11.6]["factors"]["approach_speed"] == pytest.approx(25 * 0.25 * slope)
    # That is 0.625 d0 + 1.25 times the mean closing speed after the jump, as the preset's comment puts it:
    # the 2 s divisor keeps the jump at full size although the samples are 2.4 s apart.
    assert 25 * 0.25 * slope == pytest.approx(0.625 * d[LAUNCH_S] + 1.25 * np.mean(speeds[1:]), rel=0.05)


def test_the_closing_speed_jump_holds_until_the_next_block_at_23_6_seconds():
    later = encounter(CALIBRATED, load_world(CALIBRATED).config, seconds=24.0)
    jump = later[11.6]["factors"]["approach_speed"]
    assert jump > 5 and all(later[round(t, 1)]["factors"]["approach_speed"] == jump
                            for t in np.arange(11.6, 23.5, 0.1))  # held 12 s: the logs' drop at printed 24 s
    assert later[23.6]["factors"]["approach_speed"] < 1.0  # replaced by a block of nearly steady speeds


def test_the_uncalibrated_windows_take_every_jump_at_the_first_reading():
    before = encounter(UNCALIBRATED, load_world(CALIBRATED).config, seconds=3.0)  # the same world, the old code
    d0 = before[LAUNCH_S]["distance"]
    factors = before[LAUNCH_S]["factors"]
    assert factors["approach_speed"] == pytest.approx(0.625 * d0)  # [0, 0, 0, 0, d0 / 2]
    assert factors["distance"] == pytest.approx(25 / 14 * 0.2 * 100 / d0)  # [0, 0, 0, 0, s(d0)]
