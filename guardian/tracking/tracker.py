"""Tracker: the track manager, in the risk model's seat of guardian/threats.LatestReadings.

Same three methods (``update``, ``positions(t)``, ``forget``), plus
``detect`` for anonymous detections and ``velocities(t)`` for prediction.
Time is an argument; there is no clock and no randomness.

- Identified readings (ThreatPosition) go to the track of their threat_id,
  creating it tentative. Out of the gate they are dropped; after
  ``reinitialise_after`` misses in a row the track restarts at the reading
  (its identity is certain; its state evidently was not).
- Anonymous detections are collected into scans (one source, one timestamp)
  and associated by global nearest neighbour, confirmed tracks first, then
  tentative ones; what is left starts tentative tracks ``track:<n>``.
- Every refused input is counted in ``rejected`` by reason and never reaches
  a filter: ``not_finite``, ``out_of_range`` (beyond ``max_range_m`` of home),
  ``bad_sigma``, ``negative_time_step`` (older than the track's or the source's
  last update: out of order), ``duplicate`` (same time again), ``outside_gate``.
- ``events`` counts what happened to tracks: initiated, confirmed,
  reinitialised, deleted_<reason>.
- ``positions(t)`` first finishes any pending scan and applies the deleter at
  t, then reports every confirmed track extrapolated to t.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from guardian.config import TrackingConfig
from guardian.events import ThreatPosition, Vec3
from guardian.tracking.associator import GlobalNearestNeighbour
from guardian.tracking.deleter import Deleter
from guardian.tracking.gate import Gate
from guardian.tracking.initiator import Initiator
from guardian.tracking.motion import ConstantVelocity
from guardian.tracking.predictor import Predictor
from guardian.tracking.track import Track
from guardian.tracking.updater import Updater

Detection = tuple[np.ndarray, np.ndarray]  # (z, R) of one anonymous detection


class Tracker:
    def __init__(self, config: TrackingConfig):
        self.config = config
        model = ConstantVelocity()
        self.predictor = Predictor()
        self.updater = Updater()
        self.gate = Gate(config.gate_chi2)
        self.initiator = Initiator(config, model)
        self.deleter = Deleter(config, self.initiator)
        self.associator = GlobalNearestNeighbour(config.gate_chi2)
        self.tracks: dict[str, Track] = {}
        self.rejected: Counter[str] = Counter()
        self.events: Counter[str] = Counter()
        self._noise: dict[tuple[float, float], np.ndarray] = {}
        self._scan_key: tuple[str, float] | None = None  # (source, t) of the pending scan
        self._scan: list[Detection] = []
        self._last_scan_t: dict[str, float] = {}
        # Shortest interval seen between two scans of a source: its scan period. An obstacle
        # sensor sends nothing when it sees nothing, so the scans it must have made in between
        # count as misses for tentative tracks (M-of-N counts scans, not messages).
        self._scan_period: dict[str, float] = {}
        self._next_anonymous = 1

    # ------------------------------------------------------------ inputs

    def update(self, reading: ThreatPosition) -> None:
        """One identified reading."""
        reason = self._refusal(reading.t, reading.position, reading.velocity, reading.sigma_m, reading.vertical_sigma_m)
        if reason:
            self.rejected[reason] += 1
            return
        z = np.array(reading.position, dtype=float)
        r = self._r(reading.source, reading.sigma_m, reading.vertical_sigma_m)
        track = self.tracks.get(reading.threat_id)
        if track is None:
            self._start(reading.threat_id, True, reading.source, reading.t, z, r, reading.velocity)
            return
        if reading.t <= track.t:
            self.rejected["duplicate" if reading.t == track.t else "negative_time_step"] += 1
            return
        self.predictor.predict(track, reading.t)
        d2 = self.gate.distance2(track, z, r)
        if self.gate.admits(d2):
            self.updater.update(track, z, r, d2)
            self._score(track, True)
        else:
            self.rejected["outside_gate"] += 1
            track.gate_misses += 1
            self._score(track, False)
            if track.gate_misses >= self.config.reinitialise_after:
                self._restart(track, z, r, reading.velocity)

    def detect(self, t: float, position: Vec3, source: str = "obstacle", sigma_m: float | None = None) -> None:
        """One anonymous detection at a local NED ``position``; part of the scan (source, t)."""
        reason = self._refusal(t, position, None, sigma_m, None)
        if reason:
            self.rejected[reason] += 1
            return
        key = (source, t)
        if self._scan_key != key:
            self._finish_scan()
            self._scan_key = key
        self._scan.append((np.array(position, dtype=float), self._r(source, sigma_m, None)))

    def forget(self, track_ids: list[str]) -> None:
        for track_id in track_ids:
            self.tracks.pop(track_id, None)

    # ------------------------------------------------------------ outputs

    def positions(self, t: float) -> dict[str, Vec3]:
        """Every confirmed track's position extrapolated to ``t``."""
        self._finish_scan()
        self._delete(t)
        return {tid: track.position_at(t) for tid, track in self.tracks.items() if track.confirmed}

    def velocities(self, t: float) -> dict[str, Vec3]:
        """Every confirmed track's velocity (constant over the extrapolation)."""
        self._finish_scan()
        self._delete(t)
        return {tid: track.velocity for tid, track in self.tracks.items() if track.confirmed}

    # ------------------------------------------------------------ internals

    def _refusal(self, t, position, velocity, sigma_m, vertical_sigma_m) -> str | None:
        values = (t, *position, *(velocity or ()))
        if not all(math.isfinite(v) for v in values):
            return "not_finite"
        limit = self.config.max_range_m
        if abs(position[0]) > limit or abs(position[1]) > limit or abs(position[2]) > limit:
            return "out_of_range"
        for sigma in (sigma_m, vertical_sigma_m):
            if sigma is not None and not (sigma > 0 and math.isfinite(sigma)):
                return "bad_sigma"
        return None

    def _r(self, source: str, sigma_m: float | None, vertical_sigma_m: float | None) -> np.ndarray:
        default = self.config.sigma_for(source)
        key = (sigma_m or default, vertical_sigma_m or default)
        r = self._noise.get(key)
        if r is None:
            r = self._noise[key] = np.diag([key[0] ** 2, key[0] ** 2, key[1] ** 2])
        return r

    def _start(self, track_id, identified, source, t, z, r, velocity=None) -> Track:
        track = self.tracks[track_id] = self.initiator.initiate(track_id, identified, source, t, z, r, velocity)
        self.events["initiated"] += 1
        if track.confirmed:
            self.events["confirmed"] += 1
        return track

    def _restart(self, track: Track, z, r, velocity) -> None:
        fresh = self.initiator.initiate(track.track_id, track.identified, track.source, track.t, z, r, velocity)
        fresh.status, fresh.hits, fresh.chances = track.status, track.hits, track.chances
        self.tracks[track.track_id] = fresh
        self.events["reinitialised"] += 1

    def _score(self, track: Track, hit: bool) -> None:
        if self.initiator.score(track, hit):
            self.events["confirmed"] += 1

    def _delete(self, t: float) -> None:
        for _, why in self.deleter.delete(self.tracks, t):
            self.events[f"deleted_{why}"] += 1

    def _finish_scan(self) -> None:
        if self._scan_key is None:
            return
        (source, t), detections = self._scan_key, self._scan
        self._scan_key, self._scan = None, []
        last = self._last_scan_t.get(source)
        if last is not None and t <= last:
            self.rejected["duplicate" if t == last else "negative_time_step"] += len(detections)
            return
        self._last_scan_t[source] = t
        if last is not None:
            self._scan_period[source] = min(self._scan_period.get(source, math.inf), t - last)
        # Tracks already ahead of this scan (updated by a later scan of another sensor) sit it out.
        candidates = [tr for tr in self.tracks.values() if not tr.identified and tr.t <= t]
        for track in candidates:
            self._count_silent_scans(track, source, t)
            self.predictor.predict(track, t)
        left = list(range(len(detections)))
        for confirmed in (True, False):
            tracks = [tr for tr in candidates if tr.confirmed == confirmed]
            left = self._assign(tracks, detections, left)
        for k in left:
            z, r = detections[k]
            self._start(f"track:{self._next_anonymous}", False, source, t, z, r)
            self._next_anonymous += 1
        self._delete(t)

    def _count_silent_scans(self, track: Track, source: str, t: float) -> None:
        """Misses for the scans of ``source`` that reported nothing since the track's last chance."""
        period = self._scan_period.get(source)
        if track.confirmed or not period:
            return
        silent = int(round((t - track.t) / period)) - 1
        for _ in range(max(0, silent)):
            self._score(track, False)

    def _assign(self, tracks: list[Track], detections: list[Detection], left: list[int]) -> list[int]:
        """GNN between ``tracks`` and the detections still unassigned; updates the pairs, returns the rest."""
        if not tracks:
            return left
        d2 = np.array([[self.gate.distance2(tr, *detections[k]) for k in left] for tr in tracks]).reshape(
            len(tracks), len(left)
        )
        pairs = self.associator.associate(d2)
        for row, col in pairs:
            z, r = detections[left[col]]
            self.updater.update(tracks[row], z, r, float(d2[row, col]))
        taken = {row for row, _ in pairs}
        for row, track in enumerate(tracks):
            self._score(track, row in taken)
        used = {left[col] for _, col in pairs}
        return [k for k in left if k not in used]


__all__ = ["Tracker"]
