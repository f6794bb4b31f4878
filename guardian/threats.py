"""Where the threats are, as the risk model sees them, and how many are kept.

``LatestReadings`` trusts each identified reading as it comes (the paper's
perfect sensing from Gazebo). guardian/tracking.Tracker, with the same
methods, stands in its place when ``tracking.enabled``.

Both are bounded, so a flood of forged reports costs neither memory nor time
per decision beyond a fixed amount: a reading expires ``risk.threat_timeout_s``
after it was taken, and at most ``risk.max_threats`` threats are kept, the
nearest to the rover first (``centre``, set by the core at each own state).
Threats dropped for the cap are listed in ``dropped`` for the core to forget
in the risk model too.

A report that contradicts what is known of its threat is kept as a separate
threat, a *contender* named ``<identity>~<n>``: a forged report placing a
known drone far away must not move it away from where it really is. Each
contender lives or expires on its own reports; the one that stops being
reported is the one evidence has ruled out.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable

from guardian.events import ThreatPosition, Vec3

CONTENDER_SEPARATOR = "~"
_CONTENDER = re.compile(rf"(.*){CONTENDER_SEPARATOR}\d+")
#: How many standard deviations of its source a report may stray beyond the distance its threat could fly.
CONTRADICTION_SIGMAS = 3.0


def contender_id(identity: str, number: int) -> str:
    return f"{identity}{CONTENDER_SEPARATOR}{number}"


def identity_of(threat_id: str) -> str:
    """The identity a threat id reports for (a contender's without its suffix)."""
    match = _CONTENDER.fullmatch(threat_id)
    return match.group(1) if match else threat_id


def farthest_beyond(limit: int, positions: Iterable[tuple[str, Vec3]], centre: Vec3) -> list[str]:
    """The ids to drop so that at most ``limit`` remain, the farthest from ``centre`` first."""
    items = list(positions)
    if len(items) <= limit:
        return []
    items.sort(key=lambda item: (math.dist(item[1], centre), item[0]))
    return [threat_id for threat_id, _ in items[limit:]]


def drop_contender(contenders: dict[str, list[str]], threat_id: str) -> None:
    """Take ``threat_id`` out of its identity's contenders, if it is one."""
    identity = identity_of(threat_id)
    family = contenders.get(identity)
    if family is not None and threat_id in family:
        family.remove(threat_id)
        if not family:
            del contenders[identity]


class LatestReadings:
    """Each threat at its most recent reported position, for ``timeout_s`` after it; at most ``max_threats``."""

    def __init__(self, timeout_s: float = math.inf, max_threats: int | None = None,
                 max_speed_mps: float = math.inf, sigma_for: Callable[[str], float] = lambda source: 0.0):
        self.timeout_s = timeout_s
        self.max_threats = max_threats
        self.max_speed_mps = max_speed_mps
        self.sigma_for = sigma_for
        self.readings: dict[str, ThreatPosition] = {}
        self.centre: Vec3 = (0.0, 0.0, 0.0)  # the rover, as the core last knew it (home before that)
        self.dropped: list[str] = []  # dropped for the cap, not yet forgotten by the risk model
        self.contenders: dict[str, list[str]] = {}  # identity -> its contenders' threat ids
        self._next_contender = 2

    def update(self, reading: ThreatPosition) -> None:
        threat_id = self._hypothesis(reading)
        if threat_id is None:
            return  # older than what its threat already reported
        self.readings[threat_id] = reading
        if self.max_threats is not None and len(self.readings) > self.max_threats:
            gone = farthest_beyond(self.max_threats, ((tid, r.position) for tid, r in self.readings.items()),
                                   self.centre)
            self.forget(gone)
            self.dropped.extend(gone)

    def _hypothesis(self, reading: ThreatPosition) -> str | None:
        """The threat id the reading belongs to: its identity's, a contender's, or a new contender's."""
        identity = reading.threat_id
        family = [identity, *self.contenders.get(identity, ())]
        known = [(tid, self.readings[tid]) for tid in family if tid in self.readings]
        if not known:
            return identity
        # The nearest hypothesis the reading is consistent with: no further than its threat could have flown.
        slack = CONTRADICTION_SIGMAS * (reading.sigma_m or self.sigma_for(reading.source))
        consistent = []
        for tid, r in known:  # a loop, so each distance is taken once: every reading comes here
            distance = math.dist(r.position, reading.position)
            if distance <= self.max_speed_mps * abs(reading.t - r.t) + slack:
                consistent.append((distance, tid, r))
        if consistent:
            _, threat_id, last = consistent[0] if len(consistent) == 1 else min(consistent, key=lambda c: c[0])
            return threat_id if reading.t >= last.t else None
        if identity not in self.readings:
            return identity
        threat_id = contender_id(identity, self._next_contender)
        self._next_contender += 1
        self.contenders.setdefault(identity, []).append(threat_id)
        return threat_id

    def positions(self, t: float) -> dict[str, Vec3]:
        self._expire(t)
        return {threat_id: reading.position for threat_id, reading in self.readings.items()}

    def velocities(self, t: float) -> dict[str, Vec3]:
        """The velocity each threat last reported of itself, where it did (GLOBAL_POSITION_INT, ADS-B)."""
        self._expire(t)
        return {tid: r.velocity for tid, r in self.readings.items() if r.velocity is not None}

    def forget(self, threat_ids: list[str]) -> None:
        for threat_id in threat_ids:
            self.readings.pop(threat_id, None)
            drop_contender(self.contenders, threat_id)

    def take_dropped(self) -> list[str]:
        dropped, self.dropped = self.dropped, []
        return dropped

    def _expire(self, t: float) -> None:
        stale = [tid for tid, reading in self.readings.items() if t - reading.t > self.timeout_s]
        if stale:
            self.forget(stale)
