"""What the rover's sensors report of the drone: truth, or truth with noise, losses, delay and clutter.

Default off (the paper read exact positions from Gazebo): with every source
option at its default, :func:`sense` draws nothing from the generator and
delivers the exact position at every step, as before sensor models existed.
Each source (sim/config.py SourceConfig) samples at its rate, loses a
reading with its dropout probability, adds Gaussian noise, holds it for its
latency, and (anonymous sources only) adds false alarms, a Poisson number
per sample at ``false_alarms_per_s`` uniform in a box around the rover.
Randomness comes from the generator passed in, in a fixed order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import SensingConfig, SourceConfig

Vec3 = tuple[float, float, float]

PRIMARY = "sim"  # the name of the source [world.sensing] describes itself
EPS = 1e-9


# Not frozen: a frozen dataclass's __init__ costs 4x, and the campaign builds these every step.
# Treat them as values all the same: nothing mutates one after it is built.
@dataclass(slots=True)
class SensorReading:
    t: float  # when it was taken (it arrives latency_s later)
    source: str
    position: Vec3  # local NED of what was sensed
    identified: bool  # the reading names the drone; else an anonymous detection
    rover: Vec3 = (0.0, 0.0, 0.0)  # where the rover was when it was taken (anonymous sensors measure from it)
    false_alarm: bool = False  # ground truth for scoring; no sensor would say so
    target: int = 0  # which drone it is of (ground truth; identified readings name it on the link)


@dataclass(frozen=True, slots=True)
class SensingState:
    next_sample_t: tuple[float, ...] = ()  # per source, in SensingConfig order; empty before the first
    in_flight: tuple[tuple[float, SensorReading], ...] = ()  # (arrival time, reading), latency


def sources(config: SensingConfig) -> tuple[tuple[str, SourceConfig], ...]:
    return ((PRIMARY, config), *config.sources.items())


def perfect_sensing(config: SensingConfig) -> bool:
    """Whether ``config`` is the paper's sensing: the truth of every drone in range, every step."""
    return not (config.sources or config.rate_hz or config.latency_s or config.dropout or config.position_sigma_m
                or config.false_alarms_per_s or not config.identified)


def in_range(truth: Vec3, rover: Vec3, config: SourceConfig) -> bool:
    """A sensor sees a drone only within its slant range (its range_m; None: any distance)."""
    if config.range_m is None:
        return True
    return (truth[0] - rover[0]) ** 2 + (truth[1] - rover[1]) ** 2 + (truth[2] - rover[2]) ** 2 <= config.range_m ** 2


def threat_reading(
    truth: Vec3, t: float, first_reading_s: float, config: SourceConfig, rng: np.random.Generator
) -> Vec3 | None:
    """The drone's position as sensed at ``t``, or None when there is no reading."""
    if t < first_reading_s:
        return None
    if config.dropout and rng.random() < config.dropout:
        return None
    sigma = config.position_sigma_m
    if not sigma:
        return truth
    noise = rng.normal(0.0, sigma, 3)
    return (truth[0] + float(noise[0]), truth[1] + float(noise[1]), truth[2] + float(noise[2]))


def false_alarms(
    rover: Vec3, t: float, source: str, config: SourceConfig, period_s: float, rng: np.random.Generator
) -> list[SensorReading]:
    """Clutter of one sample: Poisson(false_alarms_per_s * period) points, uniform in +-range north/east,
    0 to range/2 up (drones fly above the ground)."""
    if not config.false_alarms_per_s:
        return []
    count = int(rng.poisson(config.false_alarms_per_s * period_s))
    half = config.clutter_range_m
    out = []
    for _ in range(count):
        n, e, up = rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(0.0, half / 2)
        out.append(SensorReading(t, source, (rover[0] + float(n), rover[1] + float(e), -float(up)), False, rover, True))
    return out


def sense(
    state: SensingState, t: float, dt: float, truths: tuple[Vec3 | None, ...], rover: Vec3, first_reading_s: float,
    config: SensingConfig, rng: np.random.Generator, perfect: bool | None = None,
) -> tuple[SensingState, tuple[SensorReading, ...]]:
    """Take the readings due at ``t`` and deliver those whose latency has passed, oldest first.

    ``truths`` holds each drone's position, None for one not airborne (not
    yet launched): nothing senses it. A source with a rate samples at the
    first world step at or after each due time (so its period is rounded to
    steps of ``dt``); without one it samples every step. ``perfect``: perfect_sensing(config), when
    the caller already knows it.
    """
    if perfect_sensing(config) if perfect is None else perfect:  # the truth, every step (and no draws)
        if t < first_reading_s:
            return state, ()
        return state, tuple([SensorReading(t, PRIMARY, truth, True, rover, False, k) for k, truth in enumerate(truths)
                             if truth is not None and in_range(truth, rover, config)])
    named = sources(config)
    due_times = list(state.next_sample_t) or [t] * len(named)
    in_flight = list(state.in_flight)
    for k, (name, source) in enumerate(named):
        if source.rate_hz is None:
            period = dt
        elif t < due_times[k] - EPS:
            continue
        else:
            period = 1.0 / source.rate_hz
            due_times[k] = max(due_times[k] + period, t)  # no backlog when a step is longer than the period
        taken = []
        for target, truth in enumerate(truths):
            if truth is None or not in_range(truth, rover, source):
                continue
            position = threat_reading(truth, t, first_reading_s, source, rng)
            if position is not None:
                taken.append(SensorReading(t, name, position, source.identified, rover, target=target))
        taken += false_alarms(rover, t, name, source, period, rng)
        in_flight += [(t + source.latency_s, reading) for reading in taken]
    if not state.in_flight and all(latency == 0.0 for latency in (s.latency_s for _, s in named)):
        return SensingState(tuple(due_times)), tuple(reading for _, reading in in_flight)  # nothing waits
    arrived = tuple(reading for arrival, reading in in_flight if arrival <= t + EPS)
    waiting = tuple((arrival, reading) for arrival, reading in in_flight if arrival > t + EPS)
    return SensingState(tuple(due_times), waiting), tuple(sorted(arrived, key=lambda r: r.t))
