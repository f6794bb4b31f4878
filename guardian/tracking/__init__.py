"""Threat tracking: Kalman-filtered tracks of every threat, with prediction (issue 3).

Small roles with one verb each, in the manner of Stone Soup: Predictor,
Updater, Gate, Initiator (M-of-N confirmation), Deleter, and the
GlobalNearestNeighbour associator, composed by :class:`Tracker`, which stands
in for guardian/threats.LatestReadings when ``tracking.enabled``.

Names load on first use: filterpy and scipy cost most of a second to import,
which a campaign's workers should not pay when tracking is off.
"""

from importlib import import_module

_HOMES = {
    "Prediction": "guardian.tracking.prediction",
    "closest_approach": "guardian.tracking.prediction",
    "predict_encounter": "guardian.tracking.prediction",
    "time_to_capture": "guardian.tracking.prediction",
    "Status": "guardian.tracking.track",
    "Track": "guardian.tracking.track",
    "Tracker": "guardian.tracking.tracker",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'guardian.tracking' has no attribute {name!r}")
    return getattr(import_module(_HOMES[name]), name)
