"""What guardian believes about its autopilot, as explicit state machines (h11-style tables).

One module per belief: identity (who the autopilot is), clock (its time and
reboots), mode (its mode and arming), places (home, goal, refuges),
own_position (whether the rover's position is fresh) and battery. Each table
names, per row, the event, the guard and the next state, so printing it
(``python -m guardian.beliefs``) shows the behaviour. No single frame moves a
belief, and every refusal is counted by reason.
"""

from guardian.beliefs.battery import BatteryBelief
from guardian.beliefs.clock import ClockBelief
from guardian.beliefs.identity import IdentityBelief
from guardian.beliefs.machine import Belief, TableError, Transition, render
from guardian.beliefs.mode import ModeBelief
from guardian.beliefs.own_position import OwnPositionBelief
from guardian.beliefs.places import HomeBelief

BELIEFS: tuple[type[Belief], ...] = (IdentityBelief, ClockBelief, ModeBelief, HomeBelief, OwnPositionBelief,
                                     BatteryBelief)


def tables() -> str:
    """Every belief's table, as text."""
    return "\n\n".join(render(belief) for belief in BELIEFS)


__all__ = ["BELIEFS", "Belief", "TableError", "Transition", "render", "tables"]
