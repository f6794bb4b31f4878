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
threat, at max(its speed, the floor), needs to be where the rover is now; the
floor applies to a threat flying ``airborne_height_m`` or more above the rover
and not flying away from it faster than ``receding_mps``.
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


def _receding(k: Kinematics, speed_mps: float) -> bool:
    """Whether the threat flies away from the rover (horizontally) faster than ``speed_mps``."""
    dn, de = k.threat_position[0] - k.rover_position[0], k.threat_position[1] - k.rover_position[1]
    distance = math.hypot(dn, de)
    if distance == 0.0:
        return False
    return (k.threat_velocity[0] * dn + k.threat_velocity[1] * de) / distance > speed_mps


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
        # NED: height above the rover is the rover's down coordinate minus the threat's.
        airborne = k.rover_position[2] - k.threat_position[2] >= config.airborne_height_m
        floor = config.min_threat_speed_mps if airborne and not _receding(k, config.receding_mps) else 0.0
        self.prediction = predict_encounter(
            k.rover_position, rover_velocity, k.threat_position, k.threat_velocity,
            config.capture_radius_m, config.horizontal, floor,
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
