"""Tracker: the track manager, in the risk model's seat of guardian/threats.LatestReadings.

Same three methods (``update``, ``positions(t)``, ``forget``), plus
``detect`` for anonymous detections and ``velocities(t)`` for prediction.
Time is an argument; there is no clock and no randomness.

- Identified readings (ThreatPosition) go to the track of their threat_id,
  creating it tentative. A reading outside the gate of every track of its
  identity starts a separate, tentative track for it, a contender
  ``<identity>~<n>`` (guardian/threats.py): a forged report placing a known
  drone far away never moves the near track. Each reading of an identity
  goes to the first of its tracks (oldest first) whose gate admits it (the
  others' M-of-N count it a miss, so a lone outlier is never confirmed); the
  track whose reports stop is deleted as stale: evidence resolves which one
  was real.
- At most ``max_threats`` tracks (and detections in a pending scan) are
  kept, the nearest to ``centre`` (the rover) first; those dropped for the
  cap are listed in ``dropped`` for the core.
- Anonymous detections are collected into scans (one source, one timestamp)
  and associated by global nearest neighbour, confirmed tracks first, then
  tentative ones; what is left starts tentative tracks ``track:<n>``.
- Every refused input is counted in ``rejected`` by reason and never reaches
  a filter: ``not_finite``, ``out_of_range`` (beyond ``max_range_m`` of home),
  ``bad_sigma``, ``negative_time_step`` (older than the track's or the source's
  last update: out of order), ``duplicate`` (same time again).
- ``events`` counts what happened to tracks: initiated, confirmed,
  contradicted (a contender started), deleted_<reason>.
- ``positions(t)`` first finishes any pending scan and applies the deleter at
  t, then reports every confirmed track extrapolated to t.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from guardian.config import TrackingConfig
from guardian.events import ThreatPosition, Vec3
from guardian.threats import contender_id, drop_contender, farthest_beyond
from guardian.tracking.associator import GlobalNearestNeighbour
from guardian.tracking.deleter import Deleter
from guardian.tracking.gate import Gate
from guardian.tracking.initiator import Initiator
from guardian.tracking.motion import ConstantVelocity
from guardian.tracking.predictor import Predictor
from guardian.tracking.track import Track
from guardian.tracking.updater import Updater

STILL: Vec3 = (0.0, 0.0, 0.0)  # the velocity a grounded track that is not significantly moving reports

Detection = tuple[np.ndarray, np.ndarray]  # (z, R) of one anonymous detection


class Tracker:
    def __init__(self, config: TrackingConfig, max_threats: int | None = None):
        self.config = config
        self.max_threats = max_threats
        self.centre: Vec3 = (0.0, 0.0, 0.0)  # the rover, as the core last knew it (home before that)
        self.dropped: list[str] = []  # dropped for the cap, not yet forgotten by the risk model
        self.contenders: dict[str, list[str]] = {}  # identity -> its contenders' track ids
        self._next_contender = 2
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
        # The time of the last deleter pass while no track has changed since: positions(t) and
        # velocities(t) of one decision need it once (every input and forget clears it).
        self._deleted_t: float | None = None

    # ------------------------------------------------------------ inputs

    def update(self, reading: ThreatPosition) -> None:
        """One identified reading."""
        self._deleted_t = None
        reason = self._refusal(reading.t, reading.position, reading.velocity, reading.sigma_m, reading.vertical_sigma_m)
        if reason:
            self.rejected[reason] += 1
            return
        z = np.array(reading.position, dtype=float)
        r = self._r(reading.source, reading.sigma_m, reading.vertical_sigma_m)
        identity = reading.threat_id
        family = [tr for tid in (identity, *self.contenders.get(identity, ())) if (tr := self.tracks.get(tid))]
        if not family:
            self._start(identity, True, reading.source, reading.t, z, r, reading.velocity)
            self._keep_nearest()
            return
        # Judged on each track's last measurement, not the time it was last predicted to: a contradicting
        # report that moved the prediction of the real track to t must not make the real report at t a duplicate.
        eligible = [track for track in family if track.last_update_t < reading.t and track.t <= reading.t]
        if not eligible:
            self.rejected["duplicate" if any(tr.last_update_t == reading.t for tr in family)
                          else "negative_time_step"] += 1
            return
        # The first track of the identity (oldest first) whose gate admits the reading takes it: contenders
        # never take readings from the established track, which evolves as if they did not exist.
        chosen = None
        for track in eligible:
            self.predictor.predict(track, reading.t)
            d2 = self.gate.distance2(track, z, r)
            if self.gate.admits(d2):
                chosen = (d2, track)
                break
        for track in family:
            if chosen is None or track is not chosen[1]:
                self._score(track, False)
        if chosen is not None:
            self.updater.update(chosen[1], z, r, chosen[0])
            self._score(chosen[1], True)
            return
        # It contradicts every track of its identity: a separate threat until evidence resolves it.
        self.events["contradicted"] += 1
        track_id = identity
        if identity in self.tracks:
            track_id = contender_id(identity, self._next_contender)
            self._next_contender += 1
            self.contenders.setdefault(identity, []).append(track_id)
        self._start(track_id, True, reading.source, reading.t, z, r, reading.velocity)
        self._keep_nearest()

    def detect(self, t: float, position: Vec3, source: str = "obstacle", sigma_m: float | None = None) -> None:
        """One anonymous detection at a local NED ``position``; part of the scan (source, t)."""
        self._deleted_t = None
        reason = self._refusal(t, position, None, sigma_m, None)
        if reason:
            self.rejected[reason] += 1
            return
        key = (source, t)
        if self._scan_key != key:
            self._finish_scan()
            self._scan_key = key
        self._scan.append((np.array(position, dtype=float), self._r(source, sigma_m, None)))
        if self.max_threats is not None and len(self._scan) > self.max_threats:
            # One scan of a flood: its farthest detection goes (counted as a threat dropped for the cap).
            farthest = max(range(len(self._scan)), key=lambda k: math.dist(self._scan[k][0], self.centre))
            del self._scan[farthest]
            self.dropped.append(f"{source}:scan")

    def forget(self, track_ids: list[str]) -> None:
        if track_ids:
            self._deleted_t = None
        for track_id in track_ids:
            self.tracks.pop(track_id, None)
            drop_contender(self.contenders, track_id)

    def latest(self, identity: str) -> Track | None:
        """The track of ``identity`` (itself or a contender) its last report went to, confirmed ones first."""
        family = [tr for tid in (identity, *self.contenders.get(identity, ())) if (tr := self.tracks.get(tid))]
        return max(family, key=lambda track: (track.confirmed, track.last_update_t), default=None)

    def take_dropped(self) -> list[str]:
        dropped, self.dropped = self.dropped, []
        return dropped

    # ------------------------------------------------------------ outputs

    def positions(self, t: float) -> dict[str, Vec3]:
        """Every confirmed track's position extrapolated to ``t``."""
        self._finish_scan()
        self._delete(t)
        return {tid: track.position_at(t) for tid, track in self.tracks.items() if track.confirmed}

    def velocities(self, t: float) -> dict[str, Vec3]:
        """Every confirmed track's velocity (constant over the extrapolation); zero for one on the ground
        that is not significantly moving, with ``tracking.still_chi2``."""
        self._finish_scan()
        self._delete(t)
        still = self.config.still_chi2
        if still is None:
            return {tid: track.velocity for tid, track in self.tracks.items() if track.confirmed}
        ground = self.config.still_max_height_m
        return {tid: STILL if track.height_m() <= ground and track.velocity_nis() < still else track.velocity
                for tid, track in self.tracks.items() if track.confirmed}

    # ------------------------------------------------------------ internals

    def _refusal(self, t, position, velocity, sigma_m, vertical_sigma_m) -> str | None:
        for v in (t, *position, *(velocity or ())):  # a loop: a generator under all() costs more, every reading
            if not math.isfinite(v):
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

    def _keep_nearest(self) -> None:
        if self.max_threats is None or len(self.tracks) <= self.max_threats:
            return
        gone = farthest_beyond(self.max_threats, ((tid, tr.filter.x[:3]) for tid, tr in self.tracks.items()),
                               self.centre)
        self.forget(gone)
        self.dropped.extend(gone)

    def _score(self, track: Track, hit: bool) -> None:
        if self.initiator.score(track, hit):
            self.events["confirmed"] += 1

    def _delete(self, t: float) -> None:
        if self._deleted_t == t:
            return  # a pass at t already found what there was to delete, and nothing has changed since
        gone = self.deleter.delete(self.tracks, t)
        for _, why in gone:
            self.events[f"deleted_{why}"] += 1
        if gone and self.contenders:
            self.forget([track_id for track_id, _ in gone])  # their contender entries
        self._deleted_t = t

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
        self._keep_nearest()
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
