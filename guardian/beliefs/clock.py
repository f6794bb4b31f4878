"""The autopilot's clock: time_boot_ms against the link's clock, and reboots only on evidence.

guardian's core runs on the autopilot's clock (``time_boot_ms`` of its own
position, plus ``offset_s`` after reboots). That clock and the link's advance
together at a steady ``rate``: 1 for a real autopilot; a simulator run faster
than real time (the demo's x10) has its own, learnt from the accepted stamps'
median step once they span RATE_SPAN_S of link time (until then a stamp is
refused as ahead only beyond MAX_RATE: the first seconds are the weak ones). The link can delay a message, never deliver it
before it was sent, so the *floor point* (the accepted stamp that came with the
least delay) and the rate predict the latest stamp possible now; a stamp:

- not older than the clock and not beyond that prediction: accepted;
- older than the clock (a late or reordered message): dropped;
- more than ``tolerance_s`` beyond it (stamped later than it could have been
  sent): refused. One such frame used to move the clock on and make every
  real position that followed "late";
- more than REBOOT_JUMP_S behind the clock (as after a reboot, whose clock
  starts again from 0): refused, and held as a candidate trajectory.

A candidate (a reboot's new clock, or a floor set too late by a slow first
message) is believed only once ``min_messages`` stamps spanning ``confirm_s``
have followed it with none on the believed trajectory between: no single frame
makes a reboot, and the offset added after one (so the core's time carries on
by the link time elapsed, times the rate) never grows from a single frame. The
floor point moves to a stamp ahead of it only by crystal drift (MAX_DRIFT), so
frames just inside the tolerance cannot ratchet the clock forward.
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
        return self.floor_t + self.rate * (now - self.floor_at) + self.tolerance_s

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
        return predicted - jitter <= boot_s <= predicted + self.tolerance_s and boot_s >= self.candidate_last_boot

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
                # The median step (a stray or a batched stamp cannot skew it), then the floor point: of
                # the stamps seen so far, the one that came with the least delay; the rate is refined
                # from there on.
                steps = sorted((t1 - t0) / (l1 - l0) for (l0, t0), (l1, t1) in zip(self.learning, self.learning[1:])
                               if l1 - l0 > 1e-3)
                median = steps[len(steps) // 2] if steps else 1.0
                # A real autopilot's clock runs at the link's (crystals differ by ppm, which the floor's
                # drift allows for); only a simulator run faster or slower than real time has another.
                self.rate = 1.0 if abs(median - 1.0) < REAL_TIME_WITHIN else max(0.0, median)
                self.floor_at, self.floor_t = max(self.learning, key=lambda p: p[1] - self.rate * p[0])
                self.first_at, self.first_t = self.floor_at, self.floor_t
                self.learning = []
            return
        ahead_by = t - (self.floor_t + self.rate * (now - self.floor_at))
        if self.rate != 1.0 and ahead_by <= 0.0 and now - self.first_at >= 2 * RATE_SPAN_S:
            # Only stamps on or behind the line refine the rate (the span since the first floor point
            # makes it ever finer): frames forged just inside the tolerance cannot steer it.
            self.rate = max(0.0, (t - self.first_t) / (now - self.first_at))
        elif ahead_by <= MAX_DRIFT * (now - self.floor_at):
            self.floor_at, self.floor_t = now, t  # drift: the crystal gained on the link's clock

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
        if self.rate is None:
            self.learning = [(now, t)]


__all__ = ["REBOOT_JUMP_S", "ClockBelief"]
