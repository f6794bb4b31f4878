"""How close can a filter get to bench/tracking.py's RMSE target? Two references. Last line: one JSON object.

    python bench/tracking_bound.py [--seeds K] [--rate HZ]

bench/tracking.py asks for a track RMSE of at most half the raw RMSE at 0.5 m sigma,
worst over its straight, turning and stop-and-go flights (each pooled over its seeds).
It meets that at its 10 Hz; at 5 Hz (this script's default) no filter tried meets it
(guardian/tracking/motion.py lists them). On the same
seeded flights and readings (identified source, 0.5 m sigma), filtered here outside
the Tracker from the first reading and scored from the third (where the tracker
confirms), this script measures:

- ``known_timing``: a Kalman filter that the truth tells which motion holds over each
  0.1 s world step: hover (velocity held at 0), constant velocity, or manoeuvre (the
  velocity changes: constant acceleration with white jerk, the acceleration restarting
  from N(0, sigma_a0^2) per horizontal axis when a manoeuvre begins). No causal filter
  knows when a manoeuvre begins, so this is about the best that filters built on these
  linear motion models can reach (a model of the turn itself could do better on the
  turning flights); best over a small grid of its noise settings, per trajectory.
- ``imm3``: a three-model IMM (Blom & Bar-Shalom 1988) of hover, quiet constant
  velocity and constant acceleration over a common [p, v, a] state, the most accurate
  causal filter found; the acceleration the hover and quiet modes do not carry is
  N(0, prior_a^2) when they are mixed into the manoeuvring mode. Written
  plainly in numpy, it costs several times the 25 us budget (``imm3_us_per_step``,
  best of 3 passes over a straight flight's readings).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from itertools import product
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import tracking as bench  # noqa: E402  (bench/tracking.py: flights, sensing, seeds)

from guardian.config import TrackingConfig  # noqa: E402
from sim.config import SensingConfig  # noqa: E402

SIGMA = 0.5  # m, the noise level of the RMSE target
CONFIRMED_AT = 3  # readings: the tracker's default M of M-of-N
HOVER, CRUISE, MANOEUVRE = range(3)
KNOWN_TIMING_GRID = {  # sigma_a0 (m/s^2), sigma_j (m/s^2.5, white jerk), sigma_cv (m/s^2, constant velocity)
    "sigma_a0": (1.0, 1.5, 2.0), "sigma_j": (0.1, 0.3, 1.0), "sigma_cv": (0.05, 0.2),
}
IMM3 = {  # rounded from a search on these flights; rows of the transition matrix are "from"
    "hover_sigma": 0.1,  # m/s^0.5: position drift while hovering
    "cruise_sigma": 0.15,  # m/s^2: piecewise white acceleration of the quiet mode
    "jerk_sigma": 0.25,  # m/s^2.5: white jerk of the manoeuvring mode
    "prior_a": 2.0,  # m/s^2: the acceleration a mode does not carry, when mixed into one that does
    "transition": ((0.94, 0.0, 0.06), (0.003, 0.97, 0.027), (0.05, 0.05, 0.9)),  # hover, cruise, manoeuvre
    "initial": (0.2, 0.6, 0.2),
}


# ------------------------------------------------------------------ models over [n, e, d, vn, ve, vd, an, ae, ad]


def _blocks(horizontal, vertical) -> tuple[np.ndarray, np.ndarray]:
    """9x9 (F, Q) from per-axis 3x3 (F, Q) over [p, v, a]: north and east horizontal, down vertical."""
    f, q = np.zeros((9, 9)), np.zeros((9, 9))
    for axis, (fa, qa) in enumerate((horizontal, horizontal, vertical)):
        i = [axis, 3 + axis, 6 + axis]
        f[np.ix_(i, i)], q[np.ix_(i, i)] = fa, qa
    return f, q


def hover(dt: float, sigma_p: float, prior_a: float = 0.0):
    """Position held, velocity 0 (F forgets it), a random-walk drift of sigma_p^2 dt."""
    return np.diag([1.0, 0.0, 0.0]), np.diag([sigma_p**2 * dt, 0.0, prior_a**2])


def constant_velocity(dt: float, sigma_a: float, prior_a: float = 0.0):
    """Piecewise white acceleration, as filterpy's Q_discrete_white_noise(2, dt, sigma_a^2); F forgets a."""
    g = np.array([dt * dt / 2, dt, 0.0])
    return np.array([[1, dt, 0], [0, 1, 0], [0, 0, 0.0]]), sigma_a**2 * np.outer(g, g) + np.diag([0, 0, prior_a**2])


def constant_acceleration(dt: float, sigma_j: float):
    """Continuous white jerk of spectral density sigma_j^2."""
    f = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1.0]])
    q = np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2], [dt**3 / 6, dt**2 / 2, dt]])
    return f, sigma_j**2 * q


def _update(x, p, z, r):
    """Kalman update measuring position; returns x, P and log N(y; 0, S) up to a constant."""
    y = z - x[:3]
    s = p[:3, :3] + r
    si = np.linalg.inv(s)
    k = p[:, :3] @ si
    p = p - k @ p[:3, :]
    return x + k @ y, 0.5 * (p + p.T), -0.5 * (y @ si @ y + math.log(np.linalg.det(s)))


def _start(z, r, accel_sigma: float):
    x = np.zeros(9)
    x[:3] = z
    p = np.zeros((9, 9))
    p[:3, :3] = r
    p[3:6, 3:6] = np.eye(3) * TrackingConfig().initial_velocity_sigma_mps**2
    p[6:8, 6:8] = np.eye(2) * accel_sigma**2
    return x, p


# ------------------------------------------------------------------ the two references


def motions(velocities: np.ndarray) -> list[int]:
    """The motion over each world step k-1 -> k (index k; 0 unused), read from the true velocities."""
    labels = [CRUISE]
    for k in range(1, len(velocities)):
        if np.abs(velocities[k] - velocities[k - 1]).max() > 1e-9:
            labels.append(MANOEUVRE)
        else:
            labels.append(HOVER if np.abs(velocities[k]).max() < 1e-9 else CRUISE)
    return labels


def known_timing(velocities, readings, sigma_a0: float, sigma_j: float, sigma_cv: float, sigma_v: float):
    """Posterior positions at each reading of the filter that is told the motion of every world step."""
    labels = motions(velocities)
    r = np.eye(3) * SIGMA**2
    models = {
        HOVER: _blocks(hover(bench.DT, 1e-3), constant_velocity(bench.DT, sigma_v)),
        CRUISE: _blocks(constant_velocity(bench.DT, sigma_cv), constant_velocity(bench.DT, sigma_v)),
        MANOEUVRE: _blocks(constant_acceleration(bench.DT, sigma_j), constant_velocity(bench.DT, sigma_v)),
    }
    out, x, p, k_last = [], None, None, 0
    for reading in (reading for arrived in readings for reading in arrived):
        k = int(round(reading.t / bench.DT))
        z = np.array(reading.position)
        if x is None:
            x, p = _start(z, r, 0.0)
        else:
            for j in range(k_last + 1, k + 1):
                if labels[j] == MANOEUVRE and labels[j - 1] != MANOEUVRE:  # a manoeuvre begins: a fresh acceleration
                    x[6:] = 0.0
                    p[6:, :] = p[:, 6:] = 0.0
                    p[6, 6] = p[7, 7] = sigma_a0**2
                f, q = models[labels[j]]
                x, p = f @ x, f @ p @ f.T + q
            x, p, _ = _update(x, p, z, r)
        out.append((k, x[:3].copy()))
        k_last = k
    return out


class Imm3:
    """Hover, quiet constant velocity and constant acceleration, mixed as in Blom & Bar-Shalom's IMM."""

    def __init__(self, z, r, sigma_v: float, params: dict = IMM3):
        self.params, self.sigma_v = params, sigma_v
        self.transition = np.array(params["transition"])
        self.mu = np.array(params["initial"])
        self.states = [_start(z, r, 0.0), _start(z, r, 0.0), _start(z, r, params["prior_a"])]
        self._models: dict[float, list] = {}

    def models(self, dt: float):
        key = round(dt, 6)
        if key not in self._models:
            pa, vertical = self.params["prior_a"], constant_velocity(dt, self.sigma_v)
            self._models[key] = [
                _blocks(hover(dt, self.params["hover_sigma"], pa), vertical),
                _blocks(constant_velocity(dt, self.params["cruise_sigma"], pa), vertical),
                _blocks(constant_acceleration(dt, self.params["jerk_sigma"]), vertical),
            ]
        return self._models[key]

    def predict(self, dt: float) -> None:
        cbar = self.mu @ self.transition
        w = self.transition * self.mu[:, None] / cbar[None, :]
        mixed = []
        for j, (f, q) in enumerate(self.models(dt)):
            x0 = sum(w[i, j] * x for i, (x, _) in enumerate(self.states))
            p0 = sum(w[i, j] * (p + np.outer(x - x0, x - x0)) for i, (x, p) in enumerate(self.states))
            mixed.append((f @ x0, f @ p0 @ f.T + q))
        self.states, self.mu = mixed, cbar

    def update(self, z, r) -> None:
        updated = [_update(x, p, z, r) for x, p in self.states]
        log_l = np.array([u[2] for u in updated])
        mu = self.mu * np.exp(log_l - log_l.max())
        self.mu = np.maximum(mu / mu.sum(), 1e-12)
        self.mu /= self.mu.sum()
        self.states = [(x, p) for x, p, _ in updated]

    @property
    def x(self) -> np.ndarray:
        return sum(m * x for m, (x, _) in zip(self.mu, self.states))


def imm3(readings, sigma_v: float):
    out, flt, t_last = [], None, 0.0
    r = np.eye(3) * SIGMA**2
    for reading in (reading for arrived in readings for reading in arrived):
        z = np.array(reading.position)
        if flt is None:
            flt = Imm3(z, r, sigma_v)
        else:
            flt.predict(reading.t - t_last)
            flt.update(z, r)
        t_last = reading.t
        out.append((int(round(reading.t / bench.DT)), flt.x[:3].copy()))
    return out


# ------------------------------------------------------------------ scoring


def squared_errors(estimates, positions) -> list[float]:
    return [float(np.sum((p - positions[k]) ** 2)) for k, p in estimates[CONFIRMED_AT - 1:]]


def pooled(errors_by_name: dict[str, list[float]]) -> dict[str, float]:
    """Each trajectory's RMSE over all its flights, as bench/tracking.py pools it."""
    return {name: math.sqrt(float(np.mean(errors))) for name, errors in errors_by_name.items()}


def flights(seeds: int, rate_hz: float, root_seed: int = 3):
    """(name, positions, velocities, readings at SIGMA) exactly as bench/tracking.py's evaluate() draws them."""
    root = np.random.SeedSequence(root_seed)
    for t_index, (name, make) in enumerate(bench.TRAJECTORIES.items()):
        for seed_index in range(seeds):
            seq = np.random.SeedSequence(root.entropy, spawn_key=(t_index, seed_index))
            traj_rng, sense_rng = (np.random.default_rng(s) for s in seq.spawn(2))
            positions, velocities = make(traj_rng)
            for sigma in bench.NOISE_LEVELS:  # the same draws in the same order
                readings = bench.sensed(positions, SensingConfig(position_sigma_m=sigma, rate_hz=rate_hz), sense_rng)
                if sigma == SIGMA:
                    yield name, positions, velocities, readings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeded runs per trajectory")
    parser.add_argument("--rate", type=float, default=bench.SLOW_RATE_HZ, help="sensing rate (Hz)")
    args = parser.parse_args()
    sigma_v = TrackingConfig().vertical_acceleration_sigma_mps2
    runs = list(flights(args.seeds, args.rate))
    raw_errors: dict[str, list[float]] = {}
    for name, pos, _, rd in runs:
        raw_errors.setdefault(name, []).extend(
            float(np.sum((np.array(r.position) - pos[int(round(r.t / bench.DT))]) ** 2)) for arrived in rd for r in arrived)
    raw = max(pooled(raw_errors).values())
    grid = [dict(zip(KNOWN_TIMING_GRID, values)) for values in product(*KNOWN_TIMING_GRID.values())]
    bound: dict[str, float] = {}
    for setting in grid:
        errors: dict[str, list[float]] = {}
        for name, pos, vel, rd in runs:
            errors.setdefault(name, []).extend(squared_errors(known_timing(vel, rd, sigma_v=sigma_v, **setting), pos))
        for name, value in pooled(errors).items():
            bound[name] = min(bound.get(name, math.inf), value)
    imm_errors: dict[str, list[float]] = {}
    for name, pos, _, rd in runs:
        imm_errors.setdefault(name, []).extend(squared_errors(imm3(rd, sigma_v), pos))
    imm = pooled(imm_errors)
    straight = next(rd for name, _, _, rd in runs if name == "straight")
    count = sum(len(a) for a in straight) - 1  # predict + update steps
    best = math.inf
    for _ in range(3):
        started = time.perf_counter()
        imm3(straight, sigma_v)
        best = min(best, time.perf_counter() - started)
    result = {
        "raw_rmse_m": round(raw, 4),
        "target_m": round(raw / 2, 4),
        "known_timing_rmse_m": {k: round(v, 4) for k, v in bound.items()},
        "imm3_rmse_m": {k: round(v, 4) for k, v in imm.items()},
        "imm3_us_per_step": round(best / count * 1e6, 1),
        "seeds": args.seeds,
        "rate_hz": args.rate,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
