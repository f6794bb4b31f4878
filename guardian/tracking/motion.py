"""Constant-velocity 3D motion, and how a track copes with a manoeuvring drone.

State x = [n, e, d, vn, ve, vd] (local NED, m and m/s), position measured
directly (H = [I 0]). Between updates the target moves at constant velocity
perturbed by white-noise acceleration of standard deviation sigma_a:
F = [[I, dt I], [0, I]], Q = filterpy's Q_discrete_white_noise(dim=2, dt,
var=sigma_a^2, block_size=3) (the discretised piecewise-white-noise model,
Bar-Shalom, Li & Kirubarajan 2001, section 6.3.3).

A drone does not fly at constant velocity: it turns, stops and starts.
bench/tracking.py measures three ways to cope (``python bench/tracking.py
--compare``: seeded straight, turning and stop-and-go flights, 0.5 m sigma,
worst case over 5 seeds each):

- ``adaptive`` (the default): one filter whose sigma_a is scaled by the
  normalised innovation squared (NIS = y' S^-1 y, chi-square with 3 degrees
  of freedom when the model fits): scale = clip(fading NIS average /
  nis_threshold, 1, max_scale), applied from the next predict ("adjustable
  process noise", Bar-Shalom, Li & Kirubarajan 2001, section 11.2; Labbe,
  Kalman and Bayesian Filters in Python, ch. 14).
- ``imm``: filterpy's IMMEstimator over a quiet and a manoeuvring
  constant-velocity filter. Mind filterpy's convention: its docstring says
  M[i, j] is the probability of switching from j to i, but the code computes
  cbar = mu @ M, so M[i, j] is the probability of switching *from i to j*
  (rows sum to 1). :func:`imm_transition` builds it that way.
- ``none``: the plain filter at sigma_a.

Why adaptive, from the benchmark (10 Hz / 5 Hz sensing; worst trajectory, each
pooled over 5 seeds): track RMSE 0.416 / 0.506 m for adaptive, 0.420 / 0.500 m
for the IMM, 0.533 / 0.564 m for the plain filter, at about 20 / 105 / 20 us per
predict + update. The adaptive filter is as accurate as the IMM where it matters
(manoeuvres; the IMM is better in straight flight, 0.30 against 0.33 m at 10 Hz)
at a fifth of the cost, inside the 25 us budget. A strong-tracking variant
(inflating the prior by Zhou & Frank's fading factor) was tried and was worse
than both.

At 10 Hz the target of half the raw RMSE is met (0.416 against 0.431). At 5 Hz
it is missed (0.506 against 0.440), and no causal filter tried meets it at any
cost. Tried outside the tree by swapping the track's filter, scored then on the
worst single flight rather than pooled (so the numbers run higher; the target
was 0.463):

- adaptive, 80 settings of sigma_a, fading, threshold, max_scale and the
  vertical sigma_a: 0.523 at best; the plain filter, sigma_a 0.5-1.5: 0.535;
  constant acceleration (white jerk 0.5-4): 0.548; Singer (sigma_m 1-2 m/s^2,
  tau 1-4 s): 0.520.
- IMMs: quiet + manoeuvring CV as above, 0.529; CV + constant acceleration
  (24 settings), 0.533; CV + hover (constant position, velocity held at 0),
  0.519; hover + quiet CV + constant acceleration, 0.502 (0.486 tuned on these
  flights, vertical sigma_a 0.015-0.05), at 126-144 us written plainly in numpy
  (bench/tracking_bound.py); a fourth, manoeuvring CV mode adds nothing.
- a constant-acceleration filter with Willsky & Jones' GLR for jumps in the
  acceleration (hard decisions, Bayes factors, or a soft mixture over the
  jump time): 0.57 or worse, detections come too late and too noisy.
- initialisation is not where the error is: leaving out the first 10 scored
  estimates moves the straight-flight RMSE by at most 0.012 m.
- the vertical sigma_a alone: 0.03 instead of 0.1 gives 0.522 (the bench's
  flights hold their height); kept at 0.1 for drones that do climb.

Later, pooled as the benchmark now pools (target 0.440 at 5 Hz; current 0.506),
around ~450 settings of variants on the adaptive scheme: a fading mean of the
innovation vector (a bias detector) alone, 0.74 or worse (once the noise rises
the bias vanishes and the track lags again); the NIS scheme plus a bias term,
noise along the bias direction, slow release, velocity-block inflation and a
zero-velocity update when hovering, 0.491; along- and cross-track decoupling,
0.488; hard detection followed by a burst of noise, 0.492; horizontal-only
scaling, 0.498. Told the manoeuvre timing exactly, a filter switching between a
quiet and a manoeuvring sigma_a reaches only 0.452 on stop-and-go; with hovers
zeroed as well it needs every manoeuvre seen within about 0.6 s (0.437), while a
bias detector set for 2 % false alarms in straight flight sees a 2 m/s^2 start
after 1.2 s (median) at 5 Hz, and a stop-and-go acceleration lasts 1.5 s.

bench/tracking_bound.py shows why, pooled as the benchmark pools: at 5 Hz a
filter that the truth tells when each manoeuvre starts and ends reaches 0.264 /
0.411 / 0.399 m (straight / turning / stop-and-go) against the 0.440 target, and
the three-model IMM 0.469 / 0.467 on the manoeuvring flights. A causal filter
has to detect a manoeuvre first, and 0.5 m noise at 5 Hz leaves too few readings
in one to see it early (after 0.6 s at 2 m/s^2 the drone is 0.36 m off a straight
line, three readings in). The tracking index, acceleration x T^2 / sigma (Kalata,
"The tracking index", IEEE Trans. AES 20(2), 1984), is four times smaller at 10 Hz,
which is why the same filter meets the target there.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import IMMEstimator, KalmanFilter

from guardian.config import TrackingConfig

DIM = 3  # measured position axes
LOG_2PI = math.log(2.0 * math.pi)
H = np.hstack([np.eye(DIM), np.zeros((DIM, DIM))])


class ConstantVelocity:
    """F(dt) and Q(dt) of the constant-velocity model, cached: telemetry repeats a few dt values."""

    def __init__(self) -> None:
        self._f: dict[float, np.ndarray] = {}
        self._q: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._scaled: dict[tuple[float, float, float], np.ndarray] = {}

    def transition(self, dt: float) -> np.ndarray:
        key = round(dt, 6)
        f = self._f.get(key)
        if f is None:
            if len(self._f) > 256:
                self._f.clear()
            f = self._f[key] = np.eye(2 * DIM)
            f[:DIM, DIM:] = np.eye(DIM) * dt
        return f

    def noise(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Q for a unit acceleration variance, split into its horizontal and vertical parts.

        Q is linear in the variance, so callers scale each part; the split lets
        a drone's vertical motion, which is gentler, be modelled as such (2D + altitude).
        """
        key = round(dt, 6)
        q = self._q.get(key)
        if q is None:
            if len(self._q) > 256:
                self._q.clear()
            unit = Q_discrete_white_noise(2, dt=dt, var=1.0, block_size=DIM, order_by_dim=False)
            vertical = np.zeros_like(unit)
            vertical[2::DIM, 2::DIM] = unit[2::DIM, 2::DIM]
            q = self._q[key] = (unit - vertical, vertical)
        return q

    def scaled_noise(self, dt: float, horizontal_var: float, vertical_var: float) -> np.ndarray:
        """Q(dt) for these acceleration variances: ``noise`` scaled and summed, cached (an adaptive
        filter's scale sits at 1 most of the time, so the same few variances repeat)."""
        key = (round(dt, 6), horizontal_var, vertical_var)
        q = self._scaled.get(key)
        if q is None:
            if len(self._scaled) > 256:
                self._scaled.clear()
            horizontal, vertical = self.noise(dt)
            q = self._scaled[key] = horizontal * horizontal_var + vertical * vertical_var
        return q


def inverse_3x3(s: np.ndarray) -> np.ndarray:
    """The inverse of a 3x3 matrix by cofactors: twice as fast as np.linalg.inv at this size.

    S = H P H' + R is symmetric positive definite (R > 0), so the determinant never vanishes.
    """
    (a, b, c), (d, e, f), (g, h, i) = s.tolist()
    co_a, co_b, co_c = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co_a + b * co_b + c * co_c
    # Divided here rather than as an array: the same IEEE quotients, one numpy call fewer.
    return np.array([
        [co_a / det, (c * h - b * i) / det, (b * f - c * e) / det],
        [co_b / det, (a * i - c * g) / det, (c * d - a * f) / det],
        [co_c / det, (b * g - a * h) / det, (a * e - b * d) / det],
    ])


class PositionKalmanFilter(KalmanFilter):
    """filterpy's KalmanFilter with the update specialised to measuring position (H = [I 0]).

    The same equations as KalmanFilter.update, leaving the same attributes
    (y, S, SI, K, x_post, P_post; ``mahalanobis`` and ``likelihood`` work as
    in filterpy), but without its generic reshapes and deepcopy: 3-4x faster,
    which is what keeps a predict + update inside the 25 us budget.
    ``innovate`` computes y, S, S^-1 and the NIS y' S^-1 y alone, so the gate
    can read it (and filterpy's ``mahalanobis``) before the update decides
    anything; the update that follows for the same (z, R) reuses them. tests/test_tracking_filter.py
    checks it against KalmanFilter.update.
    """

    def __init__(self) -> None:
        super().__init__(dim_x=2 * DIM, dim_z=DIM)
        self.H = H
        self.inv = inverse_3x3  # filterpy's hook for the inverse of S
        self._innovated: tuple[np.ndarray, np.ndarray] | None = None

    def innovate(self, z: np.ndarray, R: np.ndarray) -> None:
        """y = z - H x, S = H P H' + R and S^-1 for ``z`` (shape (3,)) at the current prior."""
        self.y = y = z.reshape(DIM, 1) - self.x[:DIM]
        self.S = self.P[:DIM, :DIM] + R
        self.SI = self.inv(self.S)
        self.nis = (y.T @ self.SI @ y).item()
        self._log_likelihood = self._likelihood = None
        self._mahalanobis = math.sqrt(self.nis)
        self._innovated = (z, R)

    def update(self, z, R=None, H=None) -> None:
        if H is not None or z is None:
            self._innovated = None
            return super().update(z, R, H)
        R = self.R if R is None else R
        if self._innovated is None or self._innovated[0] is not z or self._innovated[1] is not R:
            self.innovate(np.asarray(z, dtype=float).reshape(DIM), R)
        self._innovated = None
        pht = self.P[:, :DIM]
        self.K = pht @ self.SI
        self.x = self.x + self.K @ self.y
        # P - K S K' (= P - K H P for the optimal gain), symmetrised against rounding.
        p = self.P - self.K @ pht.T
        self.P = 0.5 * (p + p.T)
        self.z = z
        self.x_post = self.x
        self.P_post = self.P

    @property
    def log_likelihood(self) -> float:
        """log N(y; 0, S) in closed form (filterpy's goes through scipy.stats, ~100x slower); the IMM weighs modes by it."""
        if self._log_likelihood is None:
            self._log_likelihood = -0.5 * (self.nis + math.log(np.linalg.det(self.S)) + DIM * LOG_2PI)
        return self._log_likelihood

    def predict(self, u=None, B=None, F=None, Q=None) -> None:
        """KalmanFilter.predict without control input or fading memory: x = F x, P = F P F' + Q."""
        self._innovated = None
        if u is not None or B is not None or self._alpha_sq != 1.0:
            return super().predict(u, B, F, Q)
        F = self.F if F is None else F
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + (self.Q if Q is None else Q)
        self.x_prior = self.x
        self.P_prior = self.P


def new_filter(position: np.ndarray, velocity: np.ndarray, r: np.ndarray, velocity_sigma: float) -> KalmanFilter:
    """A filter started at a first measurement: position as measured, velocity as given (or 0)."""
    kf = PositionKalmanFilter()
    kf.x = np.concatenate([position, velocity]).reshape(-1, 1)
    kf.P = np.zeros((2 * DIM, 2 * DIM))
    kf.P[:DIM, :DIM] = r
    kf.P[DIM:, DIM:] = np.eye(DIM) * velocity_sigma**2
    kf.R = r
    return kf


def imm_transition(quiet_stay: float, manoeuvre_stay: float) -> np.ndarray:
    """The two-mode Markov matrix with M[i, j] = P(mode j next | mode i now): rows are "from",
    as filterpy's code uses it (cbar = mu @ M), not as its docstring says."""
    return np.array([[quiet_stay, 1.0 - quiet_stay], [1.0 - manoeuvre_stay, manoeuvre_stay]])


class TrackFilter:
    """One track's estimator: predict(dt), update(z, R, nis), and x/P as flat arrays."""

    def __init__(self, config: TrackingConfig, model: ConstantVelocity, position, velocity, r: np.ndarray):
        self.model = model
        self.sigma_a = config.acceleration_sigma_mps2
        vertical = config.vertical_acceleration_sigma_mps2
        self.vertical_sigma_a = self.sigma_a if vertical is None else vertical
        self.mode = config.manoeuvre
        adaptive = config.adaptive
        self.fading, self.max_scale, self.threshold = adaptive.fading, adaptive.max_scale, adaptive.nis_threshold
        self.nis = float(DIM)  # the fading NIS average starts at its expected value
        self.scale = 1.0
        kf = new_filter(np.asarray(position, float), np.asarray(velocity, float), r, config.initial_velocity_sigma_mps)
        if self.mode == "imm":
            imm = config.imm
            quiet = kf
            manoeuvring = new_filter(np.asarray(position, float), np.asarray(velocity, float), r,
                                     config.initial_velocity_sigma_mps)
            self.sigmas = (imm.quiet_sigma_mps2, imm.manoeuvre_sigma_mps2)
            self.imm = IMMEstimator(
                [quiet, manoeuvring], np.array([0.9, 0.1]),
                imm_transition(imm.quiet_stay_probability, imm.manoeuvre_stay_probability),
            )
            self.filters = (quiet, manoeuvring)
        else:
            self.kf = kf

    @property
    def x(self) -> np.ndarray:
        return (self.imm.x if self.mode == "imm" else self.kf.x)[:, 0]

    @property
    def P(self) -> np.ndarray:
        return self.imm.P if self.mode == "imm" else self.kf.P

    def distance2(self, z: np.ndarray, r: np.ndarray) -> float:
        """Squared Mahalanobis distance of ``z`` from the current prior (the NIS if it were used)."""
        if self.mode != "imm":
            self.kf.innovate(z, r)
            return self.kf.nis
        y = z - self.x[:DIM]
        return float(y @ inverse_3x3(self.P[:DIM, :DIM] + r) @ y)

    def predict(self, dt: float) -> None:
        f = self.model.transition(dt)
        if self.mode == "imm":
            horizontal, vertical = self.model.noise(dt)
            for kf, sigma in zip(self.filters, self.sigmas):
                kf.F, kf.Q = f, horizontal * sigma**2 + vertical * self.vertical_sigma_a**2
            self.imm.predict()
        else:
            scale2 = self.scale**2
            q = self.model.scaled_noise(dt, self.sigma_a**2 * scale2, self.vertical_sigma_a**2 * scale2)
            self.kf.predict(F=f, Q=q)

    def update(self, z: np.ndarray, r: np.ndarray, nis: float) -> None:
        if self.mode == "imm":
            for kf in self.filters:
                kf.R = r
            self.imm.update(z)
            return
        self.kf.update(z, R=r)
        if self.mode == "adaptive":
            self._adapt(nis)

    def _adapt(self, nis: float) -> None:
        """Scale sigma_a for the next predict by the fading NIS average over its threshold, within [1, max_scale]."""
        self.nis = self.fading * self.nis + (1.0 - self.fading) * nis
        self.scale = min(self.max_scale, max(1.0, self.nis / self.threshold))


__all__ = ["ConstantVelocity", "H", "PositionKalmanFilter", "TrackFilter", "imm_transition", "inverse_3x3", "new_filter"]
