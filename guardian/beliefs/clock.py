"""The autopilot's clock: time_boot_ms against the link's clock, and reboots only on evidence.

guardian's core runs on the autopilot's clock (``time_boot_ms`` of its own
position). That clock and the link's advance together, so a genuine stamp
arrives with a *lag* (link time minus boot time) no smaller than the smallest
lag seen so far: the link can delay a message, never deliver it before it was
sent. The trajectory is that floor; a stamp:

- on the trajectory and not older than the clock: accepted, the clock advances;
- on it but older than the clock (a late or reordered message): dropped;
- more than ``tolerance_s`` *ahead* of it (stamped later than it could have
  been sent): refused. One such frame used to move the clock on and make
  every real position that followed "late";
- far behind it (more than REBOOT_JUMP_S, as after a reboot, whose clock
  starts again from 0): refused, and held as a candidate trajectory.

A candidate (a reboot's new clock, or a floor that was set too high by a slow
first message) is believed only once ``min_messages`` stamps spanning
``confirm_s`` have followed it with none on the believed trajectory between:
no single frame makes a reboot, and the offset added after one (so the core's
time carries on from where it was) never grows from a single frame. The floor
may sink by at most MAX_DRIFT of the elapsed time (crystal drift), so frames
just inside the tolerance cannot ratchet the clock forward.
"""

from __future__ import annotations

from collections import Counter

from guardian.beliefs.machine import Belief, Transition

REBOOT_JUMP_S = 5.0  # a stamp this far behind the trajectory: the autopilot's clock started again
MAX_DRIFT = 1e-3  # s/s the autopilot's crystal may run faster than the link's clock (1000 ppm, generous)
CANDIDATE_JITTER_S = 1.0  # a candidate's later stamps may lag its first by this much (link jitter)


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
        self.floor_s = 0.0  # the smallest lag (link time - boot time) on the believed trajectory
        self.floor_at = 0.0
        self.accepted_at = 0.0  # link time of the last accepted stamp
        self.reboots = 0
        self.candidate_floor = 0.0
        self.candidate_since = 0.0
        self.candidate_count = 0
        self.candidate_last_boot = 0.0

    def stamp(self, boot_s: float, now: float) -> float | None:
        """A message's boot time at link time ``now``: its core time, or None if refused."""
        row = self.fire("stamp", boot_s, now)
        return None if row.refuse is not None else self.autopilot_t

    # guards
    def on_trajectory(self, boot_s: float, now: float) -> bool:
        lag = now - boot_s
        return (self.floor_s - self.tolerance_s <= lag <= self.floor_s + REBOOT_JUMP_S
                and boot_s + self.offset_s >= self.autopilot_t)

    def late(self, boot_s: float, now: float) -> bool:
        lag = now - boot_s
        return self.floor_s - self.tolerance_s <= lag <= self.floor_s + REBOOT_JUMP_S

    def ahead(self, boot_s: float, now: float) -> bool:
        return now - boot_s < self.floor_s - self.tolerance_s

    def fits_candidate(self, boot_s: float, now: float) -> bool:
        lag = now - boot_s
        return (self.candidate_floor - self.tolerance_s <= lag <= self.candidate_floor + CANDIDATE_JITTER_S
                and boot_s >= self.candidate_last_boot)

    def candidate_confirmed(self, boot_s: float, now: float) -> bool:
        return (self.fits_candidate(boot_s, now) and self.candidate_count + 1 >= self.min_messages
                and now - self.candidate_since >= self.confirm_s)

    # actions
    def start(self, boot_s: float, now: float) -> None:
        self.autopilot_t = boot_s
        self.floor_s, self.floor_at, self.accepted_at = now - boot_s, now, now

    def advance(self, boot_s: float, now: float) -> None:
        self.autopilot_t = boot_s + self.offset_s
        self.accepted_at = now
        lag = now - boot_s
        if lag < self.floor_s:
            # Drift only: frames just inside the tolerance must not walk the floor (and the clock) forward.
            self.floor_s = max(lag, self.floor_s - MAX_DRIFT * (now - self.floor_at))
        self.floor_at = now

    def start_candidate(self, boot_s: float, now: float) -> None:
        self.candidate_floor, self.candidate_since = now - boot_s, now
        self.candidate_count, self.candidate_last_boot = 1, boot_s

    def count_candidate(self, boot_s: float, now: float) -> None:
        self.candidate_count += 1
        self.candidate_last_boot = boot_s
        self.candidate_floor = min(self.candidate_floor, now - boot_s)

    def adopt_candidate(self, boot_s: float, now: float) -> None:
        lag = min(self.candidate_floor, now - boot_s)
        if lag > self.floor_s + REBOOT_JUMP_S:
            # A reboot: the core's time carries on by the link time elapsed since the last accepted stamp.
            self.reboots += 1
            self.offset_s = self.autopilot_t + (now - self.accepted_at) - boot_s
            self.report("rebooted", link_t=now, t=boot_s + self.offset_s, reboots=self.reboots)
        else:
            self.report("re-anchored", link_t=now, lag_s=round(lag, 3), was_s=round(self.floor_s, 3))
        self.floor_s, self.floor_at = lag, now
        self.autopilot_t = max(self.autopilot_t, boot_s + self.offset_s)
        self.accepted_at = now


__all__ = ["REBOOT_JUMP_S", "ClockBelief"]
