"""Threat tracking: Kalman-filtered tracks of every threat, with prediction (issue 3).

Small roles with one verb each, in the manner of Stone Soup: Predictor,
Updater, Gate, Initiator (M-of-N confirmation), Deleter, and the
GlobalNearestNeighbour associator, composed by :class:`Tracker`, which stands
in for guardian/threats.LatestReadings when ``tracking.enabled``.
"""

from guardian.tracking.prediction import Prediction, closest_approach, predict_encounter, time_to_capture
from guardian.tracking.track import Status, Track
from guardian.tracking.tracker import Tracker

__all__ = ["Prediction", "Status", "Track", "Tracker", "closest_approach", "predict_encounter", "time_to_capture"]
