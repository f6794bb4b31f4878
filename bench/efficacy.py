"""How well each configuration protects the rover, world by world, on held-out seeds. Last line: one JSON object.

    python bench/efficacy.py [--seed S] [--sets K] [--workers N] [--worlds fast,pair,...] [--evade-speed V]
                             [--dwell-backoff FACTOR,WINDOW_S,MAX_DWELL_S]

Runs every campaign of config/campaigns/efficacy/ (C, the paper's A and B,
guardian's own preset) on seed S, which no preset was tuned on (the
campaign files carry the tuning seed, 2017), and prints per world and
configuration: captured, captured where an escape existed (sim/oracle.py),
relative failures (captured where C reached the goal), goals, and the
median delivery time of encounters no threat came within 5 m of, and the
mean number of behaviour changes per encounter. ``--evade-speed 1.0`` runs
guardian's preset with evade capped at the paper's 2v instead of the rover's
maximum (2 m/s). ``--dwell-backoff 2,20,30`` runs it with trigger.dwell_backoff on (off in the preset).
Target on a 2-core machine: all seven worlds at 1,000 sets within 3 minutes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pydantic import ValidationError  # noqa: E402

from guardian.config import GuardianConfig  # noqa: E402
from sim.campaign import Campaign, default_workers, load_campaign, run_campaign  # noqa: E402
from sim.metrics import tables  # noqa: E402

SUITE = ROOT / "config/campaigns/efficacy"
WORLDS = ("paper", "fast", "faster", "intercept", "ambush", "pair", "noisy")
HELD_OUT_SEED = 20261221  # no preset or parameter was tuned on it, nor was anything run on it before the report
# (20261217, 20261218, 20261219 and 20261220 each measured an earlier version of the preset once)


def with_preset_changes(campaign: Campaign, evade_speed: float | None, dwell_backoff: dict | None) -> Campaign:
    """The campaign with its own presets' evade speed and dwell backoff set (validated as the file would be)."""
    presets = []
    for name, guardian in campaign.presets:
        data = guardian.model_dump()
        if evade_speed is not None:
            data["behaviours"]["evade"]["speed_mps"] = evade_speed
        if dwell_backoff is not None:
            data["trigger"]["dwell_backoff"] = dwell_backoff
        presets.append((name, GuardianConfig.model_validate(data)))
    return replace(campaign, presets=tuple(presets))


def dwell_backoff(text: str) -> dict:
    """``FACTOR,WINDOW_S,MAX_DWELL_S`` as trigger.dwell_backoff."""
    try:
        factor, window, longest = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"want FACTOR,WINDOW_S,MAX_DWELL_S (e.g. 2,20,30), not {text!r}") from None
    return {"factor": factor, "window_s": window, "max_dwell_s": longest}


def world_row(cells: dict) -> dict:
    out = {}
    for name, cell in cells.items():
        failures = cell["relative_failure"]
        out[name] = {
            "captured": cell["captured"],
            "captured_escapable": cell["captured_escapable"],
            "goal_reached": cell["goal_reached"],
            "relative_failures": None if failures is None else failures[0],
            "median_clear_delivery_s": cell["median_clear_delivery_s"],
            "mean_behaviour_changes": cell["mean_behaviour_changes"],
        }
    return out


def show(world: str, row: dict) -> str:
    lines = [f"{world:<10}{'config':<9}{'captured':>9}{'escapable':>10}{'rel.fail':>9}{'goal':>6}{'clear s':>9}"
             f"{'changes':>9}"]
    for name, cell in row.items():
        clear = cell["median_clear_delivery_s"]
        failures = cell["relative_failures"]
        lines.append(
            f"{'':<10}{name:<9}{cell['captured']:>9}{cell['captured_escapable']:>10}"
            f"{'--' if failures is None else failures:>9}{cell['goal_reached']:>6}"
            f"{'--' if clear is None else f'{clear:.1f}':>9}{cell['mean_behaviour_changes']:>9.2f}"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED)
    parser.add_argument("--sets", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--worlds", default=",".join(WORLDS), help="comma-separated subset of the suite")
    parser.add_argument("--evade-speed", type=float, default=None,
                        help="behaviours.evade.speed_mps for the preset (default: the preset's, the rover's maximum)")
    parser.add_argument("--dwell-backoff", type=dwell_backoff, default=None, metavar="FACTOR,WINDOW_S,MAX_DWELL_S",
                        help="trigger.dwell_backoff for the preset (default: the preset's, off)")
    args = parser.parse_args()
    names = [w for w in args.worlds.split(",") if w]
    unknown = [w for w in names if not (SUITE / f"{w}.toml").exists()]
    if unknown:
        parser.error(f"no such world in {SUITE}: {', '.join(unknown)}")
    started = time.perf_counter()
    worlds = {}
    for name in names:
        campaign = load_campaign(SUITE / f"{name}.toml", sets=args.sets, seed=args.seed)
        if args.evade_speed is not None or args.dwell_backoff is not None:
            try:
                campaign = with_preset_changes(campaign, args.evade_speed, args.dwell_backoff)
            except ValidationError as error:
                parser.error(f"the preset refuses --evade-speed / --dwell-backoff: "
                             f"{error.errors()[0]['msg']} ({'.'.join(map(str, error.errors()[0]['loc']))})")
        results, wall_s = run_campaign(campaign, workers=args.workers)
        worlds[name] = world_row(tables(results)["persistent"])
        print(show(name, worlds[name]) + f"\n{'':<10}({len(results)} encounters in {wall_s:.1f} s)\n", flush=True)
    print(json.dumps({"seed": args.seed, "sets": args.sets, "evade_speed_mps": args.evade_speed,
                      "dwell_backoff": args.dwell_backoff, "worlds": worlds,
                      "wall_s": round(time.perf_counter() - started, 1), "workers": args.workers}))


if __name__ == "__main__":
    main()
