"""The risk mechanism of the paper's section 3: factors r_i and their weighted total (eq. 1)."""

from guardian.risk.factors import ApproachSpeedFactor, BatteryFactor, SlopeFactor, distance_score, sound_pressure
from guardian.risk.model import RiskAssessment, RiskModel
from guardian.risk.prediction import ClosingFactor, Kinematics
from guardian.risk.slope import SlopeWindow, ols_slope, printed_slope

__all__ = [
    "ApproachSpeedFactor",
    "BatteryFactor",
    "ClosingFactor",
    "Kinematics",
    "RiskAssessment",
    "RiskModel",
    "SlopeFactor",
    "SlopeWindow",
    "distance_score",
    "ols_slope",
    "printed_slope",
    "sound_pressure",
]
