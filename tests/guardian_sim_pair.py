"""The tests' name for sim/guardian_pair.py (GuardianService against the simulator's autopilot, in memory).

The pairing lives in sim/ so that `guardian campaign --link` can use it too; the tests import it from here.
"""

from sim.guardian_pair import GUARDIAN_CHANNEL, OPERATOR_CHANNEL, GuardianSimPair, PairError  # noqa: F401
