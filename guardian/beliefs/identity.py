"""Who the autopilot is: (MAV_AUTOPILOT, MAV_TYPE) from its HEARTBEAT, latched at first contact.

Anyone on the link can send a HEARTBEAT with the autopilot's system and
component ids. What it claims to be decides how guardian reads its mode
numbers (custom_mode 4 is HOLD on ArduPilot Rover, GUIDED on ArduCopter), and
an unknown kind makes guardian advisory, so one forged frame used to switch
protection off for good. Now the first identity seen is kept; another one is
believed only from a sustained, consistent stream (``min_heartbeats`` over
``change_s``) during which the latched identity has gone silent. Until then its
heartbeats are refused and tell guardian nothing (mode, arming).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from guardian.beliefs.machine import Belief, Transition

IDENTITY_MIN_HEARTBEATS = 5


@dataclass(frozen=True, slots=True)
class Identity:
    autopilot: int  # MAV_AUTOPILOT
    vehicle_type: int  # MAV_TYPE


class IdentityBelief(Belief):
    NAME = "identity"
    INITIAL = "UNKNOWN"
    EVENTS = ("heartbeat",)
    TABLE = (
        Transition("UNKNOWN", "heartbeat", None, "LATCHED", "latch"),
        Transition("LATCHED", "heartbeat", "is_latched", "LATCHED"),
        Transition("LATCHED", "heartbeat", None, "CHALLENGED", "start_challenger",
                   refuse="heartbeat_from_another_identity"),
        # The latched autopilot is still there: the other stream was not a replacement.
        Transition("CHALLENGED", "heartbeat", "is_latched", "LATCHED", "drop_challenger"),
        Transition("CHALLENGED", "heartbeat", "challenger_sustained", "LATCHED", "adopt_challenger"),
        Transition("CHALLENGED", "heartbeat", "is_challenger", "CHALLENGED", "count_challenger",
                   refuse="heartbeat_from_another_identity"),
        Transition("CHALLENGED", "heartbeat", None, "CHALLENGED", "start_challenger",
                   refuse="heartbeat_from_another_identity"),
    )

    def __init__(self, change_s: float, rejected: Counter[str] | None = None,
                 min_heartbeats: int = IDENTITY_MIN_HEARTBEATS):
        super().__init__(rejected)
        self.change_s = change_s
        self.min_heartbeats = min_heartbeats
        self.latched: Identity | None = None
        self.challenger: Identity | None = None
        self.challenger_since = 0.0
        self.challenger_heartbeats = 0

    def observe(self, identity: Identity, now: float) -> bool:
        """One HEARTBEAT's claim; True if it comes from the identity guardian believes."""
        self.fire("heartbeat", identity, now)
        return identity == self.latched

    # guards
    def is_latched(self, identity: Identity, now: float) -> bool:
        return identity == self.latched

    def is_challenger(self, identity: Identity, now: float) -> bool:
        return identity == self.challenger

    def challenger_sustained(self, identity: Identity, now: float) -> bool:
        return (identity == self.challenger and self.challenger_heartbeats + 1 >= self.min_heartbeats
                and now - self.challenger_since >= self.change_s)

    # actions
    def latch(self, identity: Identity, now: float) -> None:
        self.latched = identity

    def start_challenger(self, identity: Identity, now: float) -> None:
        self.challenger, self.challenger_since, self.challenger_heartbeats = identity, now, 1

    def count_challenger(self, identity: Identity, now: float) -> None:
        self.challenger_heartbeats += 1

    def drop_challenger(self, identity: Identity, now: float) -> None:
        self.challenger = None

    def adopt_challenger(self, identity: Identity, now: float) -> None:
        old, self.latched, self.challenger = self.latched, identity, None
        self.report("changed", old=[old.autopilot, old.vehicle_type], new=[identity.autopilot, identity.vehicle_type],
                    link_t=now)


__all__ = ["Identity", "IdentityBelief"]
