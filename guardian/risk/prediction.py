"""r_c, the ``closing`` factor: risk from where the threat's track says it is going (not in the paper).

The paper's factors look back (slopes of the last readings); its future work
names "prediction of the threat's motion". This factor looks forward, from
the track's velocity and the rover's own (guardian/tracking/prediction.py):

    r_c = beta_c * max(0, 1 - T / horizon_s)

T is the predicted time to capture (``intercept``: the threat at its current
speed on its best course, the rover keeping its velocity), or the time to
closest approach when the predicted miss distance is within the capture
radius (``cpa``: the threat keeping its velocity); T >= horizon or no
prediction (no velocity, i.e. raw readings) gives 0. Off by default.
``min_threat_speed_mps`` and ``rover_motion = "still"`` make T the time the
threat, at max(its speed, the floor), needs to be where the rover is now.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guardian.config import ClosingFactorConfig
from guardian.events import Vec3
from guardian.tracking.prediction import Prediction, predict_encounter


@dataclass(frozen=True, slots=True)
class Kinematics:
    """Rover and threat, position and velocity, at one time (local NED)."""

    rover_position: Vec3
    rover_velocity: Vec3
    threat_position: Vec3
    threat_velocity: Vec3


class ClosingFactor:
    __slots__ = ("name", "weight", "config", "prediction")

    def __init__(self, config: ClosingFactorConfig):
        self.name = "closing"
        self.weight = config.weight
        self.config = config
        self.prediction: Prediction | None = None

    def observe(self, t: float, kinematics: Kinematics | None) -> None:
        if kinematics is None:
            self.prediction = None
            return
        k, config = kinematics, self.config
        rover_velocity = (0.0, 0.0, 0.0) if config.rover_motion == "still" else k.rover_velocity
        self.prediction = predict_encounter(
            k.rover_position, rover_velocity, k.threat_position, k.threat_velocity,
            config.capture_radius_m, config.horizontal, config.min_threat_speed_mps,
        )

    def time_at_risk(self) -> float:
        """T of the module docstring: when the threat is predicted to get the rover, or inf."""
        p = self.prediction
        if p is None:
            return math.inf
        if self.config.model == "intercept":
            return p.time_to_capture_s
        return p.time_to_cpa_s if p.miss_distance_m <= self.config.capture_radius_m else math.inf

    def score(self) -> float:
        return self.config.beta * max(0.0, 1.0 - self.time_at_risk() / self.config.horizon_s)
