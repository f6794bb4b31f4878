"""Wall time of the paper's campaign (900 encounters). Last line: one JSON object.

    python bench/campaign.py [--config FILE] [--workers N] [--repeat K]

Prints the best of K runs (default 3) so a busy machine skews it less.
Target on a 2-core machine: all 900 encounters in at most 10 s wall.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.campaign import default_workers, load_campaign, run_campaign  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "config/campaigns/paper.toml"))
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    campaign = load_campaign(args.config)
    best = None
    for attempt in range(args.repeat):
        results, wall_s = run_campaign(campaign, workers=args.workers)
        print(f"run {attempt + 1}: {len(results)} encounters in {wall_s:.2f} s", file=sys.stderr)
        best = wall_s if best is None else min(best, wall_s)
    sim_s = sum(r.end_time_s for r in results)
    print(json.dumps({
        "encounters": len(results),
        "wall_s": round(best, 3),
        "sim_s": round(sim_s, 1),
        "encounters_per_s": round(len(results) / best, 1),
        "workers": args.workers,
    }))


if __name__ == "__main__":
    main()
