"""Whether guardian knows where its own rover is: fresh, stale, or never known.

An own position reaches this belief only after the clock belief accepted its
stamp (guardian/beliefs/clock.py) and the core accepted its values (finite,
within range of home). A refused own state is *no* telemetry: it does not keep
the position fresh. A forged home used to make every real position land far
away and be refused by the core, while the refused states still counted as
fresh telemetry and nothing degraded; now they let the belief go STALE, and
the service degrades (and holds the rover) as it does when telemetry stops.
"""

from __future__ import annotations

from collections import Counter

from guardian.beliefs.machine import Belief, Transition


class OwnPositionBelief(Belief):
    NAME = "own_position"
    INITIAL = "NONE"
    EVENTS = ("accepted", "refused", "tick")
    TABLE = (
        Transition("NONE", "accepted", None, "FRESH", "note"),
        Transition("NONE", "refused", None, "NONE"),
        Transition("NONE", "tick", None, "NONE"),
        Transition("FRESH", "accepted", None, "FRESH", "note"),
        Transition("FRESH", "refused", None, "FRESH"),  # the last good one ages on
        Transition("FRESH", "tick", "stale", "STALE"),
        Transition("FRESH", "tick", None, "FRESH"),
        Transition("STALE", "accepted", None, "FRESH", "note"),
        Transition("STALE", "refused", None, "STALE"),
        Transition("STALE", "tick", None, "STALE"),
    )

    def __init__(self, stale_s: float, rejected: Counter[str] | None = None):
        super().__init__(rejected)
        self.stale_s = stale_s
        self.first_at: float | None = None  # link time of the first accepted own state
        self.last_at: float | None = None
        self.accepted = 0

    # guards
    def stale(self, now: float) -> bool:
        return now - self.last_at > self.stale_s

    # actions
    def note(self, now: float) -> None:
        if self.first_at is None:
            self.first_at = now
        self.last_at = now
        self.accepted += 1


__all__ = ["OwnPositionBelief"]
