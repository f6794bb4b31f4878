"""Where the threats are, as the risk model sees them.

``LatestReadings`` trusts each identified reading as it comes (the paper's
perfect sensing from Gazebo). guardian/tracking.Tracker, with the same
methods, stands in its place when ``tracking.enabled``.
"""

from __future__ import annotations

from guardian.events import ThreatPosition, Vec3


class LatestReadings:
    """Each threat at its most recent reported position."""

    def __init__(self) -> None:
        self.readings: dict[str, ThreatPosition] = {}

    def update(self, reading: ThreatPosition) -> None:
        known = self.readings.get(reading.threat_id)
        if known is None or reading.t >= known.t:
            self.readings[reading.threat_id] = reading

    def positions(self, t: float) -> dict[str, Vec3]:
        return {threat_id: reading.position for threat_id, reading in self.readings.items()}

    def velocities(self, t: float) -> dict[str, Vec3]:
        """The velocity each threat last reported of itself, where it did (GLOBAL_POSITION_INT, ADS-B)."""
        return {tid: r.velocity for tid, r in self.readings.items() if r.velocity is not None}

    def forget(self, threat_ids: list[str]) -> None:
        for threat_id in threat_ids:
            self.readings.pop(threat_id, None)
