"""The autopilot's mode and arming, from its HEARTBEATs, changed only on confirmation.

What guardian believes here decides three things: whether a person took the
rover over (guardian then stands back), which mode it hands the rover back to
after a threat (the one believed at take-over), and whether the rover is
armed (a disarmed rover is not commanded). One forged HEARTBEAT claiming
MANUAL used to make guardian stand back, and one claiming mode 99 or RTL set
the hand-back mode. A late HEARTBEAT under reordering read as a person's
change too.

So a mode or arming state guardian did not ask for is believed only when
every HEARTBEAT for ``confirm_s``, at least ``min_heartbeats`` of them, shows
it: a single HEARTBEAT of the believed state in between (the real autopilot,
still there; ArduPilot sends one a second) cancels it. The mode guardian
itself asked for (``expected``, set by the commander while its DO_SET_MODE is
in flight or acknowledged) is believed from the first HEARTBEAT showing it: the
autopilot's acknowledgement and its heartbeat agree.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from guardian.beliefs.machine import Belief, Transition

MODE_MIN_HEARTBEATS = 2


@dataclass(frozen=True, slots=True)
class ModeReading:
    mode: int  # HEARTBEAT.custom_mode
    armed: bool  # MAV_MODE_FLAG_SAFETY_ARMED


class ModeBelief(Belief):
    NAME = "mode"
    INITIAL = "UNKNOWN"
    EVENTS = ("heartbeat", "tick")
    TABLE = (
        Transition("UNKNOWN", "heartbeat", None, "STEADY", "adopt"),
        Transition("UNKNOWN", "tick", None, "UNKNOWN"),
        Transition("STEADY", "heartbeat", "is_believed", "STEADY"),
        Transition("STEADY", "heartbeat", "is_expected", "STEADY", "adopt"),
        Transition("STEADY", "heartbeat", None, "CHANGING", "start_candidate", refuse="mode_change_unconfirmed"),
        Transition("STEADY", "tick", None, "STEADY"),
        # The believed state is still being reported: the other one was a forgery or a late packet.
        Transition("CHANGING", "heartbeat", "is_believed", "STEADY", "drop_candidate"),
        Transition("CHANGING", "heartbeat", "is_expected", "STEADY", "adopt"),
        Transition("CHANGING", "heartbeat", "candidate_confirmed", "STEADY", "adopt_candidate"),
        Transition("CHANGING", "heartbeat", "is_candidate", "CHANGING", "count_candidate",
                   refuse="mode_change_unconfirmed"),
        Transition("CHANGING", "heartbeat", None, "CHANGING", "start_candidate", refuse="mode_change_unconfirmed"),
        Transition("CHANGING", "tick", "candidate_confirmed", "STEADY", "adopt_candidate"),
        Transition("CHANGING", "tick", None, "CHANGING"),
    )

    def __init__(self, confirm_s: float, rejected: Counter[str] | None = None,
                 min_heartbeats: int = MODE_MIN_HEARTBEATS):
        super().__init__(rejected)
        self.confirm_s = confirm_s
        self.min_heartbeats = min_heartbeats
        self.believed: ModeReading | None = None
        self.expected: int | None = None  # the mode guardian's own command asks for, while it is under way
        self.candidate: ModeReading | None = None
        self.candidate_since = 0.0
        self.candidate_heartbeats = 0

    def heartbeat(self, reading: ModeReading, now: float) -> None:
        self.fire("heartbeat", reading, now)

    def tick(self, now: float) -> None:
        self.fire("tick", None, now)

    @property
    def unsettled(self) -> bool:
        """Heartbeats disagree with the belief and the question is still open."""
        return self.state == "CHANGING"

    # guards (``reading`` is None on a tick)
    def is_believed(self, reading: ModeReading, now: float) -> bool:
        return reading == self.believed

    def is_expected(self, reading: ModeReading, now: float) -> bool:
        return (self.expected is not None and reading.mode == self.expected
                and reading.armed == self.believed.armed)

    def is_candidate(self, reading: ModeReading, now: float) -> bool:
        return reading == self.candidate

    def candidate_confirmed(self, reading: ModeReading | None, now: float) -> bool:
        count = self.candidate_heartbeats + (reading is not None)
        return ((reading is None or reading == self.candidate) and count >= self.min_heartbeats
                and now - self.candidate_since >= self.confirm_s)

    # actions
    def adopt(self, reading: ModeReading, now: float) -> None:
        self.believed, self.candidate = reading, None

    def start_candidate(self, reading: ModeReading, now: float) -> None:
        self.candidate, self.candidate_since, self.candidate_heartbeats = reading, now, 1

    def count_candidate(self, reading: ModeReading, now: float) -> None:
        self.candidate_heartbeats += 1

    def drop_candidate(self, reading: ModeReading, now: float) -> None:
        self.candidate = None

    def adopt_candidate(self, reading: ModeReading | None, now: float) -> None:
        old, self.believed, self.candidate = self.believed, self.candidate, None
        self.report("changed", old=[old.mode, old.armed], new=[self.believed.mode, self.believed.armed], link_t=now)


__all__ = ["ModeBelief", "ModeReading"]
