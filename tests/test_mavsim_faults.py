"""sim.faults: each link fault happens at the configured rate, seeded and repeatable."""

import math

import numpy as np
import pytest

from sim.faults import FaultConfig, LinkFaults

N = 20_000
PACKET = bytes(range(40))


def run(config: FaultConfig, seed: int = 1, n: int = N):
    faults = LinkFaults(config, np.random.default_rng(seed))
    deliveries = [faults.apply(PACKET, i * 0.01) for i in range(n)]
    return faults, deliveries


def tolerance(p: float, n: int = N) -> float:
    return 5 * math.sqrt(p * (1 - p) / n)  # five standard deviations of a binomial proportion


@pytest.mark.parametrize("loss", [0.05, 0.3])
def test_loss_rate_within_tolerance(loss):
    faults, deliveries = run(FaultConfig(loss=loss))
    lost = sum(1 for d in deliveries if not d) / N
    assert abs(lost - loss) < tolerance(loss)
    assert faults.counters.dropped == sum(1 for d in deliveries if not d)


def test_no_faults_delivers_everything_at_once_unchanged():
    _, deliveries = run(FaultConfig(), n=100)
    assert all(d == [(i * 0.01, PACKET)] for i, d in enumerate(deliveries))


def test_duplication_rate():
    _, deliveries = run(FaultConfig(duplicate=0.1))
    twice = sum(1 for d in deliveries if len(d) == 2) / N
    assert abs(twice - 0.1) < tolerance(0.1)


def test_corruption_flips_exactly_one_byte():
    _, deliveries = run(FaultConfig(corrupt=0.2))
    changed = [data for d in deliveries for _, data in d if data != PACKET]
    assert abs(len(changed) / N - 0.2) < tolerance(0.2)
    assert all(sum(a != b for a, b in zip(data, PACKET)) == 1 for data in changed)


def test_latency_and_jitter_bounds():
    _, deliveries = run(FaultConfig(latency_s=0.1, jitter_s=0.03), n=2000)
    delays = [when - i * 0.01 for i, d in enumerate(deliveries) for when, _ in d]
    assert min(delays) >= 0.07 - 1e-9 and max(delays) <= 0.13 + 1e-9
    assert abs(np.mean(delays) - 0.1) < 0.005
    assert np.std(delays) > 0.01  # it does jitter


def test_reordering_lets_later_packets_overtake():
    _, deliveries = run(FaultConfig(reorder=0.1, reorder_delay_s=0.05), n=2000)
    order = [i for _, i in sorted(((when, i) for i, d in enumerate(deliveries) for when, _ in d))]
    inversions = sum(1 for a, b in zip(order, order[1:]) if a > b)
    assert inversions > 100
    assert sorted(order) == list(range(2000))  # nothing lost or duplicated


def test_same_seed_same_faults_other_seed_other_faults():
    config = FaultConfig(loss=0.2, duplicate=0.05, corrupt=0.05, jitter_s=0.01)
    assert run(config, seed=3, n=500)[1] == run(config, seed=3, n=500)[1]
    assert run(config, seed=3, n=500)[1] != run(config, seed=4, n=500)[1]


def test_bad_fault_values_are_refused():
    with pytest.raises(ValueError):
        FaultConfig(loss=1.5)
    with pytest.raises(ValueError):
        FaultConfig(latency_s=-1)
