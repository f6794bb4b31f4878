"""Cost of one evade decision with 1, 2, 4 and 8 tracked threats. Last line: one JSON object.

    python bench/evade.py [--calls N] [--repeats R]

Times ``EvadePlanner.plan`` (guardian/evasion/planner.py) on the worst path through it: the
race to the goal is lost, the race to the one hideaway is lost, so all the candidate headings
are rolled out over the horizon. ``force_replan`` makes every call do that, where the
planner would otherwise hold its choice for ``replan_s`` and re-check only that one heading.
Threats carry a velocity, as tracks do: one across the path to the goal, the others round the rover.
Each figure is the best of R repeats of the mean over N calls (the best: the least disturbed
by the rest of the machine). Target: <= 500 us with one threat, growing no worse than linearly.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from guardian.config import BehaviourConfig  # noqa: E402
from guardian.evasion import EvadePlanner, ThreatEstimate  # noqa: E402
from guardian.evasion.bands import horizon_steps  # noqa: E402

COUNTS = (1, 2, 4, 8)
GOAL, REFUGES = (30.0, 0.0), ((6.0, 6.0),)


def threats(count: int) -> tuple[ThreatEstimate, ...]:
    """``count`` threats closing at 1.2 m/s: the first 8 m ahead, on the way to the goal and near the
    hideaway (it wins both races), the others spread evenly round the rover, each 1 m further out."""
    out = []
    for index in range(count):
        angle = 2.0 * math.pi * index / count
        distance = 8.0 + index
        position = (distance * math.cos(angle), distance * math.sin(angle))
        velocity = (-1.2 * math.cos(angle), -1.2 * math.sin(angle))
        out.append(ThreatEstimate(position, velocity))
    return tuple(out)


def time_decisions(planner: EvadePlanner, given: tuple[ThreatEstimate, ...], calls: int, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        for k in range(calls):
            planner.plan(0.1 * k, (0.0, 0.0), 0.0, GOAL, REFUGES, given, force_replan=True)
        best = min(best, (time.perf_counter() - started) / calls)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    config = BehaviourConfig()
    evade = config.evade
    results = {}
    print(f"{'threats':>8}{'us/decision':>13}{'reason':>14}")
    for count in COUNTS:
        given = threats(count)
        planner = EvadePlanner(evade, config.evade_speed_mps)
        planner.plan(0.0, (0.0, 0.0), 0.0, GOAL, REFUGES, given, force_replan=True)
        reason = planner.last_reason
        if reason not in ("band", "no_safe_band"):
            raise SystemExit(f"the benchmark scene with {count} threat(s) did not reach the heading bands ({reason})")
        us = time_decisions(planner, given, args.calls, args.repeats)
        results[str(count)] = {"us_per_decision": round(us, 1)}
        print(f"{count:>8}{us:>13.1f}{reason:>14}")
    print(json.dumps({"threats": results, "headings": evade.headings,
                      "horizon_steps": horizon_steps(evade.horizon_s, evade.step_s)}))


if __name__ == "__main__":
    main()
