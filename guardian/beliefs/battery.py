"""The rover's battery level: one source of truth per autopilot, and no implausible jumps.

ArduPilot reports the remaining charge in SYS_STATUS (always, extended-status
stream) and in BATTERY_STATUS (one per battery monitor, ``id`` 0 the first;
EXTRA3 stream). guardian used to switch to BATTERY_STATUS on the first one it
saw and ignore SYS_STATUS for good, and take any value: one forged
BATTERY_STATUS at 0 % meant a permanent flee with no threat.

Now the source is the message the autopilot actually *streams*: BATTERY_STATUS
(id 0) once it has come ``SOURCE_READINGS`` times over ``SOURCE_SPAN_S`` with no
gap longer than ``SOURCE_TIMEOUT_S``, else SYS_STATUS likewise; readings of the
other message are not used. Until either streams, any reading may serve; once one
does, it overrules a level read from a message that does not, but only with a reading
that agrees with its own last one (the reading that completes a stream may be forged:
live, a BATTERY_STATUS at 0 % did so at start-up and was believed). A
level further from the believed one than a battery can drain (``MAX_STEP_PCT``
plus ``MAX_RATE_PCT_S`` for each second since) is refused, and held as a
candidate: believed once readings near it have come for ``confirm_s`` with none
near the old level between (a battery swapped, or a monitor recalibrated).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from guardian.beliefs.machine import Belief, Transition

SOURCES = ("BATTERY_STATUS", "SYS_STATUS")  # in order of preference: BATTERY_STATUS is per monitor, finer
SOURCE_READINGS = 3
SOURCE_SPAN_S = 1.5
SOURCE_TIMEOUT_S = 5.0
MAX_STEP_PCT = 3.0  # integer percentages, and a voltage-based estimate sags under load
MAX_RATE_PCT_S = 5.0  # the paper's world drains 1.7 %/s; a real rover battery far slower
CANDIDATE_READINGS = 3


@dataclass
class _Stream:
    first_at: float
    last_at: float
    readings: int = 1
    pct: float = 0.0  # its latest reading
    previous: tuple[float, float] | None = None  # (level, time) of the one before


class BatteryBelief(Belief):
    NAME = "battery"
    INITIAL = "NONE"
    EVENTS = ("reading",)
    TABLE = (
        Transition("NONE", "reading", "from_other_source", "NONE"),
        Transition("NONE", "reading", None, "STEADY", "adopt"),
        Transition("STEADY", "reading", "from_other_source", "STEADY"),
        Transition("STEADY", "reading", "plausible", "STEADY", "adopt"),
        # What a streaming source says outweighs a level read from a message that does not stream.
        Transition("STEADY", "reading", "overrules_unstreamed", "STEADY", "adopt"),
        Transition("STEADY", "reading", None, "JUMP", "start_candidate", refuse="battery_jump_unconfirmed"),
        Transition("JUMP", "reading", "from_other_source", "JUMP"),
        Transition("JUMP", "reading", "plausible", "STEADY", "adopt"),
        Transition("JUMP", "reading", "overrules_unstreamed", "STEADY", "adopt"),
        Transition("JUMP", "reading", "candidate_confirmed", "STEADY", "adopt_candidate"),
        Transition("JUMP", "reading", "near_candidate", "JUMP", "count_candidate", refuse="battery_jump_unconfirmed"),
        Transition("JUMP", "reading", None, "JUMP", "start_candidate", refuse="battery_jump_unconfirmed"),
    )

    def __init__(self, confirm_s: float, rejected: Counter[str] | None = None):
        super().__init__(rejected)
        self.confirm_s = confirm_s
        self.pct: float | None = None
        self.pct_at = 0.0
        self.pct_source: str | None = None
        self.streams: dict[str, _Stream] = {}
        self.candidate = 0.0
        self.candidate_since = 0.0
        self.candidate_readings = 0

    def observe(self, source: str, pct: float, now: float) -> None:
        stream = self.streams.get(source)
        if stream is None or now - stream.last_at > SOURCE_TIMEOUT_S:
            self.streams[source] = _Stream(now, now, pct=pct)
        else:
            stream.previous = (stream.pct, stream.last_at)
            stream.last_at, stream.readings, stream.pct = now, stream.readings + 1, pct
        self.fire("reading", source, pct, now)

    def source(self, now: float) -> str | None:
        """The message the autopilot streams its battery in, or None while neither does."""
        for name in SOURCES:
            if self._streaming(name, now):
                return name
        return None

    def _streaming(self, name: str, now: float) -> bool:
        stream = self.streams.get(name)
        return (stream is not None and stream.readings >= SOURCE_READINGS
                and stream.last_at - stream.first_at >= SOURCE_SPAN_S and now - stream.last_at <= SOURCE_TIMEOUT_S)

    # guards
    def from_other_source(self, source: str, pct: float, now: float) -> bool:
        truth = self.source(now)
        return truth is not None and source != truth

    def plausible(self, source: str, pct: float, now: float) -> bool:
        return _drains_to(self.pct, self.pct_at, pct, now)

    def overrules_unstreamed(self, source: str, pct: float, now: float) -> bool:
        """The source streams and the believed level does not come from one; the reading agrees with its own
        stream's last (one forged reading can be what makes the source stream: it does not carry the switch)."""
        previous = self.streams[source].previous
        return (self.source(now) == source and not self._streaming(self.pct_source, now)
                and previous is not None and _drains_to(*previous, pct, now))

    def near_candidate(self, source: str, pct: float, now: float) -> bool:
        return _drains_to(self.candidate, self.candidate_since, pct, now)

    def candidate_confirmed(self, source: str, pct: float, now: float) -> bool:
        return (self.near_candidate(source, pct, now) and self.candidate_readings + 1 >= CANDIDATE_READINGS
                and now - self.candidate_since >= self.confirm_s)

    # actions
    def adopt(self, source: str, pct: float, now: float) -> None:
        self.pct, self.pct_at, self.pct_source = pct, now, source

    def start_candidate(self, source: str, pct: float, now: float) -> None:
        self.candidate, self.candidate_since, self.candidate_readings = pct, now, 1

    def count_candidate(self, source: str, pct: float, now: float) -> None:
        self.candidate_readings += 1

    def adopt_candidate(self, source: str, pct: float, now: float) -> None:
        self.report("jumped", old=self.pct, new=pct, link_t=now)
        self.adopt(source, pct, now)


def _drains_to(level: float, at: float, pct: float, now: float) -> bool:
    """Whether a battery at ``level`` at ``at`` can read ``pct`` at ``now``."""
    return abs(pct - level) <= MAX_STEP_PCT + MAX_RATE_PCT_S * (now - at)


__all__ = ["BatteryBelief"]
