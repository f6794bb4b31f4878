"""The autopilot's clock: time_boot_ms against the link's clock, and reboots only on evidence.

guardian's core runs on the autopilot's clock (``time_boot_ms`` of its own
position, plus ``offset_s`` after reboots). That clock and the link's advance
together at a steady ``rate``: 1 for a real autopilot; a simulator run faster
than real time (the demo's x10) has its own, learnt once the accepted stamps
span RATE_SPAN_S of link time (until then a stamp is refused as ahead only
beyond MAX_RATE: the first seconds are the weak ones).

The link can delay a message, never deliver it before it was sent, so every
(link time, stamp) point lies on or below one line, of slope ``rate``, through
the stamps that came with the least delay: the lower envelope of the delays,
as NTP's clock filter and Paxson's and Moon et al.'s skew estimators use it
(V. Paxson, "On calibrating measurements of packet transit times", SIGMETRICS
1998; S. Moon, P. Skelly, D. Towsley, "Estimation and removal of clock skew
from network delay measurements", INFOCOM 1999). The rate is the slope of
Moon et al.'s linear-programming fit: the edge of the points' upper convex
hull above their mean link time. A median of steps between consecutive stamps
is no estimate under jitter: a step's link time is the send interval plus
the difference of two delays, and dividing by it biases the ratio (200 ms
+-100 ms made a real-time autopilot's clock run at 0.83).

The *floor point* (on that line) and the rate predict the latest stamp
possible now; a stamp:

- not older than the clock and not beyond that prediction: accepted;
- older than the clock (a late or reordered message): dropped;
- more than ``tolerance_s`` plus the observed jitter beyond it (stamped later
  than it could have been sent): refused. One such frame used to move the
  clock on and make every real position that followed "late";
- more than REBOOT_JUMP_S behind the clock (as after a reboot, whose clock
  starts again from 0): refused, and held as a candidate trajectory.

The observed jitter is RFC 3550's interarrival jitter (section 6.4.1: the
mean absolute difference of consecutive transit times, gain 1/16), capped at
MAX_JITTER_WIDEN_S: on a jittery link the envelope learnt from a few seconds
of stamps may lie a little behind the true one, and a real stamp that beats
it must not be refused; on a clean link the band stays ``tolerance_s``.

A candidate (a reboot's new clock, or a floor set too late by a slow first
message) is believed only once ``min_messages`` stamps spanning ``confirm_s``
have followed it with none on the believed trajectory between: no single frame
makes a reboot, and the offset added after one (so the core's time carries on
by the link time elapsed, times the rate) never grows from a single frame. A
stamp that came with less delay than the floor moves the floor ahead by at
most crystal drift (MAX_DRIFT) since the floor's last move, so frames just
inside the band cannot ratchet the clock forward; stamps behind it (delayed
more) never move it.
"""

from __future__ import annotations

from collections import Counter

from guardian.beliefs.machine import Belief, Transition

REBOOT_JUMP_S = 5.0  # a stamp this far behind the clock: the autopilot's clock started again
MAX_DRIFT = 1e-3  # s/s the autopilot's crystal may gain on the link's clock (1000 ppm, generous)
CANDIDATE_JITTER_S = 1.0  # a candidate's later stamps may lag its line by this much (link jitter)
RATE_SPAN_S = 2.0  # link time the accepted stamps must span before their rate is trusted
MAX_RATE = 50.0  # while the rate is learnt, a stamp may run ahead of the last by at most this
RATE_STEPS = 5  # ... and come in at least this many steps
REAL_TIME_WITHIN = 0.1  # a learnt rate this close to 1 is a real-time autopilot's: exactly 1
JITTER_GAIN = 1 / 16  # RFC 3550 section 6.4.1's gain for the interarrival jitter estimate
MAX_JITTER_WIDEN_S = 0.25  # the band above the floor widens by the observed jitter up to this much


def envelope_rate(points: list[tuple[float, float]]) -> float | None:
    """The slope of the line over (link time, stamp) points that lies on or above every one and lowest at
    their mean link time (Moon et al.'s linear program): the upper hull's edge above the mean. None if the
    points span no link time."""
    best: dict[float, float] = {}
    for at, t in points:  # one point per link time: the least delayed
        best[at] = max(t, best.get(at, t))
    ordered = sorted(best.items())
    if len(ordered) < 2:
        return None
    hull: list[tuple[float, float]] = []
    for point in ordered:  # Andrew's monotone chain, upper half: drop points under the chord
        while len(hull) >= 2 and _cross(hull[-2], hull[-1], point) >= 0:
            hull.pop()
        hull.append(point)
    mean_at = sum(at for at, _ in ordered) / len(ordered)
    for (a0, t0), (a1, t1) in zip(hull, hull[1:]):
        if a0 <= mean_at <= a1:
            return (t1 - t0) / (a1 - a0)
    return None  # unreachable: the hull spans every point's link time


def _cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


class ClockBelief(Belief):
    NAME = "clock"
    INITIAL = "UNSET"
    EVENTS = ("stamp",)
    TABLE = (
        Transition("UNSET", "stamp", None, "TRACKING", "start"),
        Transition("TRACKING", "stamp", "on_trajectory", "TRACKING", "advance"),
        Transition("TRACKING", "stamp", "late", "TRACKING", refuse="autopilot_clock_went_backwards"),
        Transition("TRACKING", "stamp", "ahead", "CANDIDATE", "start_candidate", refuse="autopilot_clock_ahead"),
        Transition("TRACKING", "stamp", None, "CANDIDATE", "start_candidate", refuse="autopilot_reboot_unconfirmed"),
        # The believed clock is still there: the candidate was forged, corrupt or a stray.
        Transition("CANDIDATE", "stamp", "on_trajectory", "TRACKING", "advance"),
        Transition("CANDIDATE", "stamp", "late", "CANDIDATE", refuse="autopilot_clock_went_backwards"),
        Transition("CANDIDATE", "stamp", "candidate_confirmed", "TRACKING", "adopt_candidate"),
        Transition("CANDIDATE", "stamp", "fits_candidate", "CANDIDATE", "count_candidate",
                   refuse="autopilot_clock_unconfirmed"),
        Transition("CANDIDATE", "stamp", None, "CANDIDATE", "start_candidate", refuse="autopilot_clock_unconfirmed"),
    )

    def __init__(self, confirm_s: float, min_messages: int, tolerance_s: float = 0.1,
                 rejected: Counter[str] | None = None):
        super().__init__(rejected)
        self.confirm_s, self.min_messages, self.tolerance_s = confirm_s, min_messages, tolerance_s
        self.autopilot_t: float | None = None  # the core's present, on the autopilot's clock
        self.offset_s = 0.0  # added to boot time after reboots, so the core's time carries on
        self.accepted_at = 0.0  # link time of the last accepted stamp
        self.floor_at, self.floor_t = 0.0, 0.0  # the floor point: (link time, core time)
        self.first_at, self.first_t = 0.0, 0.0  # the first accepted stamp, for the rate
        self.rate: float | None = None  # autopilot seconds per link second, once learnt
        self.learning: list[tuple[float, float]] = []  # (link, core time) of the stamps before the rate is known
        self.jitter_s = 0.0  # RFC 3550 interarrival jitter of the accepted stamps, in link seconds
        self.last_transit: float | None = None  # link time minus stamp (over the rate) of the last accepted
        self.reboots = 0
        self.candidate_at, self.candidate_t = 0.0, 0.0  # the candidate's first stamp (link, boot time)
        self.candidate_count = 0
        self.candidate_last_boot = 0.0

    def stamp(self, boot_s: float, now: float) -> float | None:
        """A message's boot time at link time ``now``: its core time, or None if refused."""
        row = self.fire("stamp", boot_s, now)
        return None if row.refuse is not None else self.autopilot_t

    def extrapolate(self, now: float) -> float:
        """The autopilot's clock at link time ``now`` (the link's own before the first stamp)."""
        if self.autopilot_t is None:
            return now
        return self.autopilot_t + (self.rate or 1.0) * max(0.0, now - self.accepted_at)

    def _limit(self, now: float) -> float:
        """The latest core time a stamp arriving now could carry."""
        if self.rate is None:  # still learning: no faster than any simulator runs
            return self.autopilot_t + MAX_RATE * (now - self.accepted_at) + self.tolerance_s
        return self.floor_t + self.rate * (now - self.floor_at) + self.tolerance_s + self.band_widening()

    def band_widening(self) -> float:
        """How much further ahead than ``tolerance_s`` a stamp may come, on the autopilot's clock."""
        return min(self.jitter_s, MAX_JITTER_WIDEN_S) * (self.rate or 1.0)

    # guards
    def on_trajectory(self, boot_s: float, now: float) -> bool:
        return self.autopilot_t <= boot_s + self.offset_s <= self._limit(now)

    def late(self, boot_s: float, now: float) -> bool:
        return self.autopilot_t - REBOOT_JUMP_S <= boot_s + self.offset_s < self.autopilot_t

    def ahead(self, boot_s: float, now: float) -> bool:
        return boot_s + self.offset_s > self._limit(now)

    def fits_candidate(self, boot_s: float, now: float) -> bool:
        predicted = self.candidate_t + (self.rate or 1.0) * (now - self.candidate_at)
        jitter = CANDIDATE_JITTER_S * (self.rate or 1.0)
        ahead = self.tolerance_s + self.band_widening()
        return predicted - jitter <= boot_s <= predicted + ahead and boot_s >= self.candidate_last_boot

    def candidate_confirmed(self, boot_s: float, now: float) -> bool:
        return (self.fits_candidate(boot_s, now) and self.candidate_count + 1 >= self.min_messages
                and now - self.candidate_at >= self.confirm_s)

    # actions
    def start(self, boot_s: float, now: float) -> None:
        self.autopilot_t = boot_s
        self.accepted_at = now
        self.floor_at, self.floor_t = now, boot_s
        self.first_at, self.first_t = now, boot_s
        self.learning = [(now, boot_s)]

    def advance(self, boot_s: float, now: float) -> None:
        t = boot_s + self.offset_s
        self.autopilot_t, self.accepted_at = t, now
        if self.rate is None:
            self.learning.append((now, t))
            if now - self.first_at >= RATE_SPAN_S and len(self.learning) > RATE_STEPS:
                self._learn_rate()
            return
        self._observe_jitter(t, now)
        line = self.floor_t + self.rate * (now - self.floor_at)
        ahead_by = t - line
        if ahead_by > 0.0:
            # Less delayed than the floor: the floor moves ahead, but by no more than the crystal could
            # have gained since it last moved, so frames forged inside the band cannot ratchet it.
            self.floor_t, self.floor_at = line + min(ahead_by, MAX_DRIFT * (now - self.floor_at)), now
        elif self.rate != 1.0 and now - self.first_at >= 2 * RATE_SPAN_S:
            # Only stamps on or behind the line refine the rate (the span since the first floor point
            # makes it ever finer): frames forged just inside the tolerance cannot steer it.
            self.rate = max(0.0, (t - self.first_t) / (now - self.first_at))

    def _learn_rate(self) -> None:
        """The rate from the lower envelope of the delays, then the floor point: the stamp of the least delay."""
        rate = envelope_rate(self.learning)
        if rate is None:
            rate = 1.0
        # A real autopilot's clock runs at the link's (crystals differ by ppm, which the floor's drift
        # allows for); only a simulator run faster or slower than real time has another.
        self.rate = 1.0 if abs(rate - 1.0) < REAL_TIME_WITHIN else max(0.0, rate)
        self.floor_at, self.floor_t = max(self.learning, key=lambda p: p[1] - self.rate * p[0])
        self.first_at, self.first_t = self.floor_at, self.floor_t
        self.learning = []

    def _observe_jitter(self, t: float, now: float) -> None:
        """RFC 3550's estimate, J += (|D| - J) / 16, D the change in transit time between accepted stamps."""
        transit = now - t / self.rate if self.rate else now
        if self.last_transit is not None:
            self.jitter_s += (abs(transit - self.last_transit) - self.jitter_s) * JITTER_GAIN
        self.last_transit = transit

    def start_candidate(self, boot_s: float, now: float) -> None:
        self.candidate_at, self.candidate_t = now, boot_s
        self.candidate_count, self.candidate_last_boot = 1, boot_s

    def count_candidate(self, boot_s: float, now: float) -> None:
        self.candidate_count += 1
        self.candidate_last_boot = boot_s

    def adopt_candidate(self, boot_s: float, now: float) -> None:
        if boot_s + self.offset_s < self.autopilot_t - REBOOT_JUMP_S:
            # A reboot: the core's time carries on by the link time elapsed since the last accepted stamp.
            self.reboots += 1
            self.offset_s = self.extrapolate(now) - boot_s
            self.report("rebooted", link_t=now, t=boot_s + self.offset_s, reboots=self.reboots)
        else:
            self.report("re-anchored", link_t=now, t=boot_s + self.offset_s)
        t = boot_s + self.offset_s
        self.autopilot_t, self.accepted_at = max(self.autopilot_t, t), now
        self.floor_at, self.floor_t = now, t
        self.last_transit = None  # the jump to the new trajectory is no jitter
        if self.rate is None:
            self.learning = [(now, t)]


__all__ = ["REBOOT_JUMP_S", "ClockBelief"]
