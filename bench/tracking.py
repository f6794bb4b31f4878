"""Threat tracking accuracy, continuity, false tracks and cost. Last line: one JSON object.

    python bench/tracking.py [--seeds K] [--compare] [--rate HZ]

Seeded drone trajectories, 60 s each, sensed at 10 Hz (``--rate``) by sim/sensors.py:
straight (2-4 m/s), turning (3 m/s; 6 s legs joined by 60-120 degree turns
at 0.5 rad/s, 1.5 m/s^2 sideways) and stop-and-go (2 m/s^2 to 3 m/s, cruise
3 s, brake, hover 2 s, new heading). Each number in the JSON is the worst over
the three trajectories; a trajectory's RMSE is pooled over its seeded flights
(the root of the mean squared error over all their readings), so it estimates
that trajectory's error and settles as seeds are added, where the largest
per-flight RMSE would only grow with the number of flights drawn:

- raw_rmse_m / track_rmse_m: 3D position RMSE of the readings and of the
  confirmed track (estimate after each update, against the truth at that
  time), identified source, 0.5 m sigma. Target: track <= raw / 2.
- velocity_rmse_mps: the track's velocity RMSE in the same runs.
- continuity: fraction of 10 Hz instants after the first reading at which a
  confirmed track lies within 3 m of the drone, in the worst single flight;
  anonymous source (to be associated), 0.5 m sigma, 10 % dropouts, 1 false
  alarm per second. >= 0.98.
- false_tracks: confirmed tracks in those runs that were over 5 m from the
  drone when first confirmed (clutter behind them). Target 0.
- us_per_step: microseconds per identified reading (validate, predict, gate,
  update), best of 5 passes over the straight-line readings. Target <= 25.

``by_noise`` repeats the RMSEs at 0.1, 0.5 and 1 m sigma; ``--compare`` adds
the plain constant-velocity filter and the IMM (``alternatives``).

Why 10 Hz: how much a filter can take out of the noise depends on how far
the drone strays from its model between readings, Kalata's tracking index
a T^2 / sigma for an acceleration a, reading interval T and noise sigma
(IEEE Trans. AES 20(2), 1984). At 10 Hz (the rate the bundled simulator streams
the drone's GLOBAL_POSITION_INT at, and below a depth camera's frame rate) the
targets are met. At 5 Hz the index is four times larger and the RMSE target is
missed on the manoeuvring flights by every causal filter tried, at any cost;
bench/tracking_bound.py shows that even a filter told when each manoeuvre starts
and ends meets it by less than 10 %. ``at_5_hz`` in the JSON reports that case on
every run, so the miss stays in view (``--rate 5`` gives the full picture).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from guardian.config import TrackingConfig  # noqa: E402
from guardian.events import ThreatPosition  # noqa: E402
from guardian.tracking import Tracker  # noqa: E402
from sim.config import Range, SensingConfig  # noqa: E402
from sim.sensors import SensingState, sense  # noqa: E402

DT = 0.1  # world step: truth and queries at 10 Hz
DURATION_S = 60.0
RATE_HZ = 10.0
SLOW_RATE_HZ = 5.0  # reported alongside, as "at_5_hz"
SUBSTEPS = 10  # kinematics integrated at DT / SUBSTEPS
ON_TRACK_M = 3.0
FALSE_TRACK_M = 5.0
NOISE_LEVELS = (0.1, 0.5, 1.0)


# ------------------------------------------------------------------ trajectories


def _integrate(rng: np.random.Generator, accel_fn) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities at every DT of a drone whose horizontal acceleration is accel_fn(t, v, rng)."""
    start_bearing = rng.uniform(-math.pi, math.pi)
    p = np.array([20.0 * math.cos(start_bearing), 20.0 * math.sin(start_bearing), -rng.uniform(3.0, 10.0)])
    v = np.zeros(3)
    h = DT / SUBSTEPS
    positions, velocities = [], []
    steps = int(round(DURATION_S / DT))
    for k in range(steps + 1):
        positions.append(p.copy())
        velocities.append(v.copy())
        for j in range(SUBSTEPS):
            a = accel_fn(k * DT + j * h, v)
            v = v + a * h
            p = p + v * h
    return np.array(positions), np.array(velocities)


def straight(rng: np.random.Generator):
    speed, heading, climb = rng.uniform(2.0, 4.0), rng.uniform(-math.pi, math.pi), rng.uniform(-0.1, 0.1)
    v0 = np.array([speed * math.cos(heading), speed * math.sin(heading), climb])
    state = {"set": False}

    def accel(t, v):
        if not state["set"]:
            state["set"] = True
            return (v0 - v) / (DT / SUBSTEPS)  # starts at its speed
        return np.zeros(3)

    return _integrate(rng, accel)


def turning(rng: np.random.Generator):
    """Straight legs of 6 s joined by turns of 60-120 degrees at 0.5 rad/s (1.5 m/s^2 sideways), at 3 m/s."""
    speed, leg_s, rate = 3.0, 6.0, 0.5
    heading = rng.uniform(-math.pi, math.pi)
    turns = rng.uniform(math.pi / 3, 2 * math.pi / 3, 20) * rng.choice([-1.0, 1.0], 20)
    schedule, t = [], leg_s  # (start, end, signed rate) of each turn
    for turn in turns:
        schedule.append((t, t + abs(turn) / rate, math.copysign(rate, turn)))
        t += abs(turn) / rate + leg_s
    v0 = np.array([speed * math.cos(heading), speed * math.sin(heading), 0.0])
    state = {"set": False}

    def accel(t, v):
        if not state["set"]:
            state["set"] = True
            return (v0 - v) / (DT / SUBSTEPS)
        omega = next((w for start, end, w in schedule if start <= t < end), 0.0)
        return np.array([-omega * v[1], omega * v[0], 0.0])  # a = omega x v: constant speed

    return _integrate(rng, accel)


def stop_and_go(rng: np.random.Generator):
    cycle = (1.5, 3.0, 1.5, 2.0)  # accelerate, cruise, brake, hover (s)
    period = sum(cycle)
    headings = rng.uniform(-math.pi, math.pi, int(DURATION_S // period) + 2)

    def accel(t, v):
        k, phase = int(t // period), t % period
        direction = np.array([math.cos(headings[k]), math.sin(headings[k]), 0.0])
        if phase < cycle[0]:
            return 2.0 * direction
        if phase < cycle[0] + cycle[1]:
            return np.zeros(3)
        if phase < cycle[0] + cycle[1] + cycle[2]:
            return -2.0 * direction
        return -v / (DT / SUBSTEPS)  # hovering: holds still

    return _integrate(rng, accel)


TRAJECTORIES = {"straight": straight, "turning": turning, "stop-and-go": stop_and_go}


# ------------------------------------------------------------------ runs


def sensed(positions: np.ndarray, config: SensingConfig, rng: np.random.Generator):
    """The readings that arrive at each DT (sim/sensors.py), as lists per step."""
    state = SensingState()
    out = []
    for k, truth in enumerate(positions):
        state, readings = sense(state, round(k * DT, 9), DT, tuple(truth), (0.0, 0.0, 0.0), 0.0, config, rng)
        out.append(readings)
    return out


def identified_run(positions, velocities, readings, tracking: TrackingConfig) -> dict[str, np.ndarray]:
    """Squared 3D errors of the readings (raw), and of the confirmed track's position and velocity."""
    tracker = Tracker(tracking)
    raw, pos, vel = [], [], []
    for arrived in readings:
        for r in arrived:
            tracker.update(ThreatPosition(r.t, "drone", r.position, "sim"))
            truth_k = int(round(r.t / DT))
            raw.append(np.subtract(r.position, positions[truth_k]))
            track = tracker.tracks.get("drone")
            if track is not None and track.confirmed:
                pos.append(track.filter.x[:3] - positions[truth_k])
                vel.append(track.filter.x[3:] - velocities[truth_k])
    squared = lambda errors: np.sum(np.square(errors), axis=1)  # noqa: E731
    return {"raw_rmse_m": squared(raw), "track_rmse_m": squared(pos), "velocity_rmse_mps": squared(vel)}


def anonymous_run(positions, readings, tracking: TrackingConfig) -> dict:
    tracker = Tracker(tracking)
    on_track, instants = 0, 0
    judged: dict[str, bool] = {}  # track id -> was it false when first confirmed
    first_seen = None
    for k, arrived in enumerate(readings):
        t = round(k * DT, 9)
        for r in arrived:
            tracker.detect(r.t, r.position, "obstacle", 0.5)
            if not r.false_alarm and first_seen is None:
                first_seen = r.t
        estimates = tracker.positions(t)
        truth = positions[k]
        for track_id, p in estimates.items():
            if track_id not in judged:
                judged[track_id] = math.dist(p, truth) > FALSE_TRACK_M
        if first_seen is not None:
            instants += 1
            on_track += any(math.dist(p, truth) <= ON_TRACK_M for p in estimates.values())
    return {"continuity": on_track / max(1, instants), "false_tracks": sum(judged.values())}


def cost_us(readings, tracking: TrackingConfig) -> float:
    events = [ThreatPosition(r.t, "drone", r.position, "sim") for arrived in readings for r in arrived]
    best = math.inf
    for _ in range(5):
        tracker = Tracker(tracking)
        started = time.perf_counter()
        for event in events:
            tracker.update(event)
        best = min(best, time.perf_counter() - started)
    return best / len(events) * 1e6


def evaluate(tracking: TrackingConfig, seeds: int, root_seed: int = 3, rate_hz: float = RATE_HZ) -> dict:
    root = np.random.SeedSequence(root_seed)
    squared: dict[tuple[str, str, str], list[np.ndarray]] = {}  # (sigma, trajectory, key) -> per-flight squared errors
    continuity, false_tracks = 1.0, 0
    worst_continuity: dict[str, float] = {}
    timing_readings = None
    for t_index, (name, make) in enumerate(TRAJECTORIES.items()):
        for seed_index in range(seeds):
            seq = np.random.SeedSequence(root.entropy, spawn_key=(t_index, seed_index))
            traj_rng, sense_rng = (np.random.default_rng(s) for s in seq.spawn(2))
            positions, velocities = make(traj_rng)
            for sigma in NOISE_LEVELS:
                config = SensingConfig(position_sigma_m=sigma, rate_hz=rate_hz)
                readings = sensed(positions, config, sense_rng)
                result = identified_run(positions, velocities, readings, tracking.model_copy(
                    update={"measurement_sigma_m": {**tracking.measurement_sigma_m, "sim": sigma}}))
                for key, errors in result.items():
                    squared.setdefault((f"{sigma:g}", name, key), []).append(errors)
                if sigma == 0.5 and name == "straight" and timing_readings is None:
                    timing_readings = readings
            clutter = SensingConfig(
                identified=False, position_sigma_m=0.5, rate_hz=rate_hz, dropout=0.1, false_alarms_per_s=1.0,
                first_reading_s=Range(min=0.0, max=0.0),
            )
            result = anonymous_run(positions, sensed(positions, clutter, sense_rng), tracking)
            continuity = min(continuity, result["continuity"])
            false_tracks += result["false_tracks"]
            worst_continuity[name] = min(worst_continuity.get(name, 1.0), result["continuity"])
    pooled = {cell: float(np.sqrt(np.mean(np.concatenate(errors)))) for cell, errors in squared.items()}
    by_noise: dict[str, dict[str, float]] = {}
    for (sigma, _, key), value in pooled.items():
        cell = by_noise.setdefault(sigma, {})
        cell[key] = max(cell.get(key, 0.0), value)
    by_trajectory = {f"{key}:{name}": value for (sigma, name, key), value in pooled.items() if sigma == "0.5"}
    by_trajectory.update({f"continuity:{name}": value for name, value in worst_continuity.items()})
    at_half = by_noise["0.5"]
    return {
        "raw_rmse_m": round(at_half["raw_rmse_m"], 4),
        "track_rmse_m": round(at_half["track_rmse_m"], 4),
        "velocity_rmse_mps": round(at_half["velocity_rmse_mps"], 4),
        "continuity": round(continuity, 4),
        "false_tracks": false_tracks,
        "us_per_step": round(cost_us(timing_readings, tracking), 2),
        "by_noise": {k: {m: round(v, 4) for m, v in cell.items()} for k, cell in by_noise.items()},
        "by_trajectory": {k: round(v, 4) for k, v in sorted(by_trajectory.items())},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeded runs per trajectory")
    parser.add_argument("--compare", action="store_true", help="also run the plain filter and the IMM")
    parser.add_argument("--rate", type=float, default=RATE_HZ, help="sensing rate (Hz)")
    args = parser.parse_args()
    base = TrackingConfig(enabled=True)
    result = evaluate(base, args.seeds, rate_hz=args.rate)
    if args.rate != SLOW_RATE_HZ:
        slow = evaluate(base, args.seeds, rate_hz=SLOW_RATE_HZ)
        result["at_5_hz"] = {
            "raw_rmse_m": slow["raw_rmse_m"], "track_rmse_m": slow["track_rmse_m"],
            "track_over_raw": round(slow["track_rmse_m"] / slow["raw_rmse_m"], 4),
        }
    result["manoeuvre"] = base.manoeuvre
    result["seeds"] = args.seeds
    result["rate_hz"] = args.rate
    if args.compare:
        result["alternatives"] = {}
        for mode in ("none", "imm"):
            other = evaluate(base.model_copy(update={"manoeuvre": mode}), args.seeds, rate_hz=args.rate)
            result["alternatives"][mode] = {k: v for k, v in other.items() if k != "by_noise"}
            print(f"{mode}: {json.dumps(result['alternatives'][mode])}", file=sys.stderr)
    targets = {
        "track_rmse <= raw/2": result["track_rmse_m"] <= result["raw_rmse_m"] / 2,
        "continuity >= 0.98": result["continuity"] >= 0.98,
        "false_tracks == 0": result["false_tracks"] == 0,
        "us_per_step <= 25": result["us_per_step"] <= 25,
    }
    for name, ok in targets.items():
        print(f"{'ok  ' if ok else 'MISS'} {name}", file=sys.stderr)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
