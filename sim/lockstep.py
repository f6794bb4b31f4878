"""The configurations of one initial set, stepped together: what they share, and how they part (sans-I/O).

sim/campaign.run_encounters runs every configuration of a set and mode in lockstep, and shares

- the world, among configurations that have kept the rover under exactly the same control at every
  step so far: world states are values, and the world's generator is copied when they part, so
  each part draws what it would have drawn alone (C, with no response, shares A's and B's world
  until they first respond);
- the guardian core, among configurations whose guardians differ only in which responses the
  trigger enables (the paper's A and B): one core, the leader's, decides for all of them, and
  each follower keeps a trigger of its own, fed the same risk at the same time. While every
  trigger is in the leader's state, a follower's own core would have been the leader's (the same
  events, the same behaviours, so the same intents and the same state). Once a follower's trigger
  leaves the leader's state, the follower gets a core of its own, rebuilt by replaying every event
  so far (a core is a function of its events: guardian/core.py), whose last decision is its own.

Each configuration's result is the one it gives alone, to the last bit; the world and the core
each run once where they would have run the same several times.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from guardian.config import GuardianConfig, TriggerConfig
from guardian.core import GuardianCore
from guardian.events import Behaviour, Event, Intent
from guardian.trigger import END, State, Trigger, TriggerEvent
from sim.vehicles import RoverControl


class SharedTrigger(Trigger):
    """A leader core's trigger that moves its followers' triggers too: each gets every risk, and the end."""

    def __init__(self, config: TriggerConfig):
        super().__init__(config)
        self.followers: list[Trigger] = []

    def update(self, t: float, risk: float) -> State:
        for trigger in self.followers:
            trigger.update(t, risk)
        return super().update(t, risk)

    def send(self, event: TriggerEvent, t: float, risk: float) -> State:
        if event is END:  # update() sends the levels itself; only the core's end comes here from outside
            for trigger in self.followers:
                trigger.send(END, t, risk)
        return super().send(event, t, risk)


def shares_core(leader: GuardianConfig, other: GuardianConfig) -> bool:
    """Whether ``other``'s core decides as ``leader``'s while their behaviours agree: the guardians differ at
    most in the trigger, and both or neither evade (evade changes what the core computes)."""
    evades = Behaviour.EVADE in leader.trigger.enabled
    return (evades == (Behaviour.EVADE in other.trigger.enabled)
            and other.model_copy(update={"trigger": leader.trigger}) == leader)


@dataclass(slots=True, eq=False)
class Guarded:
    """One configuration in the lockstep: its guardian, the control it has the rover under, what it shares."""

    configuration: str
    guardian: GuardianConfig
    passive: bool  # no response enabled and no trace: the core is never asked (the world alone)
    trace: list[dict] | None
    core: GuardianCore | None = None  # None while a leader's core decides for it
    trigger: Trigger | None = None  # its own core's, or its own beside its leader's
    control: RoverControl = RoverControl()
    leader: Guarded | None = None
    followers: list[Guarded] = field(default_factory=list)
    # A leader's every event so far with its time, one entry per telemetry cycle, for a follower's replay.
    log: list[tuple[list[Event], float]] = field(default_factory=list)
    # repr(control), kept while the control object is the same: the world is shared only under exactly
    # the same control (repr tells -0.0 from 0.0, which == does not and atan2 does).
    keyed: RoverControl | None = None
    key: str = ""

    def control_key(self) -> str:
        if self.keyed is not self.control:
            self.keyed, self.key = self.control, repr(self.control)
        return self.key

    def follow(self, leader: Guarded) -> None:
        """Decide by ``leader``'s core from now on (both before their first decision)."""
        if not isinstance(leader.trigger, SharedTrigger):
            # Before any decision: as fresh as the trigger it replaces.
            leader.trigger = leader.core.trigger = SharedTrigger(leader.guardian.trigger)
        self.leader, self.trigger = leader, Trigger(self.guardian.trigger)
        leader.followers.append(self)
        leader.trigger.followers.append(self.trigger)

    def still_follows(self) -> bool:
        """Whether this follower's trigger has stayed with its leader's through the last decision."""
        ours, theirs = self.trigger, self.leader.trigger
        return ours.state is theirs.state and len(ours.changes) == len(theirs.changes)

    def part(self, new_core: Callable[[GuardianConfig], GuardianCore]) -> list[Intent]:
        """Leave the leader for a core of one's own, replaying the leader's events; the last decision's intents."""
        leader = self.leader
        leader.followers.remove(self)
        leader.trigger.followers.remove(self.trigger)
        core = new_core(self.guardian)
        intents: list[Intent] = []
        for events, t in leader.log:
            for event in events:
                intents = core.handle(event, t)
        self.core, self.trigger, self.leader = core, core.trigger, None
        return intents


def parted(sharing: list[Guarded], rng: np.random.Generator) -> list[tuple[np.random.Generator, list[Guarded]]]:
    """``sharing`` split by control, each part with its generator: the first keeps ``rng``, the others
    get copies of it taken before any part steps (so each draws what it would have drawn alone)."""
    if len(sharing) == 1:
        return [(rng, sharing)]
    keys = [g.control_key() for g in sharing]
    if keys.count(keys[0]) == len(keys):
        return [(rng, sharing)]  # the common case, without building the parts
    parts: dict[str, list[Guarded]] = {}
    for g, key in zip(sharing, keys):
        parts.setdefault(key, []).append(g)
    groups = list(parts.values())
    return [(rng, groups[0]), *((copy.deepcopy(rng), group) for group in groups[1:])]


__all__ = ["Guarded", "SharedTrigger", "parted", "shares_core"]
