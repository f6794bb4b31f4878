"""evade: a predictive escape for behaviour ``evade`` (not in the paper), sans-I/O and vectorised.

The paper's responses do not look ahead: flee drives at the goal even with the drone in
the way, protean sub-goals are random, refuge is the nearest hideaway. evade predicts:

- models.py: the rover (turn in place, then drive: sim/vehicles.py's rover) and the threats
  (an assumed top speed, optionally a turn limit);
- race.py: who gets first to every point of a straight path (the dominance region of
  pursuit-evasion, Isaacs, *Differential Games*);
- refuge.py: hideaways the rover wins the race to; the Apollonius circle;
- bands.py: escape headings scored by their predicted separation from pursuing threats
  (after DAIDALUS track bands, Muñoz et al., NASA);
- planner.py: EvadePlanner, which puts them together and holds its choice with hysteresis.
"""

from guardian.evasion import bands, race, refuge
from guardian.evasion.models import RoverModel, ThreatEstimate, ThreatModel
from guardian.evasion.planner import REASONS, EvadeChoice, EvadePlanner

__all__ = ["REASONS", "EvadeChoice", "EvadePlanner", "RoverModel", "ThreatEstimate", "ThreatModel", "bands", "race",
           "refuge"]
