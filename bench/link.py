"""Campaigns through the real bytes on a clean and on a faulty link: captures and goals. Last line: JSON.

    python bench/link.py [--sets 30] [--workers 2] [--conditions clean,loss20] [--worlds paper]
                                                                   (--sets 150: the paper's count)

Every encounter is GuardianService against the simulator's autopilot in
memory (sim/link_campaign.py, what `guardian campaign --link` runs), on two
worlds: the paper's (config/campaigns/paper.toml, the persistent drone,
configurations A, B and C) and the efficacy suite's ``fast`` world
(config/campaigns/efficacy/fast.toml, C and guardian's preset), under each
link condition below, beside the in-process campaign on the same seeds.

Targets (issue 12, item 7): at 20 % loss, captures within 2 per 150 sets of
the clean link in every configuration; the clean link ends at least 99 % of
encounters as the in-process campaign does. Each encounter that ends
otherwise on the clean link is listed with what differs, so it can be
explained: the first response at another time (message timing: telemetry
at stream rates, command round trips) or the same responses at the same
times (quantisation of positions to degE7 and millimetres moving a close
call).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.campaign import load_campaign, run_campaign  # noqa: E402
from sim.faults import FaultConfig, FaultCounters  # noqa: E402
from sim.link_campaign import run_link_campaign  # noqa: E402

WORLDS = {
    "paper": ("config/campaigns/paper.toml", ("A", "B", "C")),
    "fast": ("config/campaigns/efficacy/fast.toml", ("C", "preset")),
}
#: name for --conditions: (label in the table and the JSON, faults)
CONDITIONS = {
    "clean": ("clean", FaultConfig()),
    "loss10": ("loss 10%", FaultConfig(loss=0.10)),
    "loss20": ("loss 20%", FaultConfig(loss=0.20)),
    "loss30": ("loss 30%", FaultConfig(loss=0.30)),
    "jitter": ("latency 200 ms +-100", FaultConfig(latency_s=0.2, jitter_s=0.1)),
    "dupreorder": ("dup 5% + reorder 5%", FaultConfig(duplicate=0.05, reorder=0.05)),
    "corrupt1": ("corrupt 1%", FaultConfig(corrupt=0.01)),
}
PER = 150  # the paper's sets per cell: differences are scaled to it


def counts(results) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for r in results:
        cell = out.setdefault(r.configuration, {"captured": 0, "goal": 0, "timeout": 0})
        cell[r.outcome] = cell.get(r.outcome, 0) + 1
    return out


def explain(in_process, over_bytes) -> str:
    """Why one encounter ended otherwise over the bytes: which response changed, or none did."""
    firsts_a = {k: round(v, 1) for k, v in in_process.triggered.items()}
    firsts_b = {k: round(v, 1) for k, v in over_bytes.triggered.items()}
    if set(firsts_a) != set(firsts_b):
        return f"other responses (in-process {firsts_a or 'none'}, bytes {firsts_b or 'none'}): message timing"
    moved = {k: (firsts_a[k], firsts_b[k]) for k in firsts_a if abs(firsts_a[k] - firsts_b[k]) > 0.15}
    if moved:
        return f"first response at another time {moved}: message timing"
    return (f"same responses at the same times, min distance {in_process.min_distance_m:.2f} vs "
            f"{over_bytes.min_distance_m:.2f} m: quantisation of a close call")


def names_of(table: dict, what: str):
    """An argparse type: comma-separated names of ``table``'s keys, in the order given, each once."""

    def parse(text: str) -> list[str]:
        names = [name.strip() for name in text.split(",") if name.strip()]
        unknown = [name for name in names if name not in table]
        if unknown or not names:
            raise argparse.ArgumentTypeError(f"unknown {what}(s) {', '.join(unknown) or '(none given)'}; "
                                             f"choose from {', '.join(table)}")
        return list(dict.fromkeys(names))

    return parse


condition_names = names_of(CONDITIONS, "condition")
world_names = names_of(WORLDS, "world")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", type=int, default=30, help="initial sets per world (150: the paper's)")
    parser.add_argument("--workers", type=int, default=min(2, len(os.sched_getaffinity(0))))
    parser.add_argument("--conditions", type=condition_names, default=list(CONDITIONS),
                        help=f"comma-separated link conditions to run (default all: {','.join(CONDITIONS)}); "
                             "the clean-link agreement needs clean, the loss target clean and loss20")
    parser.add_argument("--worlds", type=world_names, default=list(WORLDS),
                        help=f"comma-separated worlds to run (default all: {','.join(WORLDS)})")
    args = parser.parse_args()
    started = time.perf_counter()
    report: dict = {"sets": args.sets, "workers": args.workers, "conditions": args.conditions,
                    "world_names": args.worlds, "worlds": {}}
    loss_deltas, agree, total, differences = [], 0, 0, []
    print(f"{'world':6} {'condition':22} per configuration: captured goal timeout")
    for world in args.worlds:
        path, configurations = WORLDS[world]
        campaign = replace(load_campaign(ROOT / path, sets=args.sets), modes=("persistent",),
                           configurations=configurations)
        reference, _ = run_campaign(campaign, workers=args.workers)
        rows = {"in-process": {"outcomes": counts(reference)}}
        by_condition = {}
        for name, faults in (CONDITIONS[key] for key in args.conditions):
            counters = FaultCounters()
            results, wall_s = run_link_campaign(campaign, faults, workers=args.workers, counters=counters)
            by_condition[name] = results
            rows[name] = {"outcomes": counts(results), "packets": counters.as_dict(), "wall_s": round(wall_s, 1)}
        for name, row in rows.items():
            cells = "  ".join(f"{c:>7} {v['captured']:4} {v['goal']:4} {v['timeout']:4}"
                              for c, v in row["outcomes"].items())
            print(f"{world:6} {name:22} {cells}")
        for a, b in zip(reference, by_condition.get("clean", ())):
            total += 1
            if a.outcome == b.outcome:
                agree += 1
            else:
                differences.append({"world": world, "set": a.set_index, "config": a.configuration,
                                    "in_process": a.outcome, "bytes": b.outcome, "why": explain(a, b)})
        for configuration in configurations if {"clean", "loss 20%"} <= set(rows) else ():
            delta = (rows["loss 20%"]["outcomes"][configuration]["captured"]
                     - rows["clean"]["outcomes"][configuration]["captured"])
            loss_deltas.append({"world": world, "config": configuration, "captures_delta": delta,
                                "per_150": round(delta * PER / args.sets, 1)})
        report["worlds"][world] = rows
    for d in differences:
        print(f"differs: {d['world']} set {d['set']} {d['config']}: in-process {d['in_process']}, "
              f"bytes {d['bytes']} ({d['why']})")
    if loss_deltas:
        worst = max(abs(d["per_150"]) for d in loss_deltas)
        print(f"20 % loss vs clean, captures per {PER} sets: "
              + ", ".join(f"{d['world']}/{d['config']} {d['per_150']:+}" for d in loss_deltas)
              + f" (target within 2: {'met' if worst <= 2 else 'NOT met'})")
        report.update({"loss20_captures_vs_clean": loss_deltas, "loss20_worst_per_150": worst,
                       "loss20_target_met": worst <= 2})
    if total:
        agreement = agree / total
        print(f"clean link agrees with the in-process campaign on {agree} of {total} encounters "
              f"({100 * agreement:.1f} %, target 99 %: {'met' if agreement >= 0.99 else 'NOT met'})")
        report.update({"clean_agreement": round(agreement, 4), "clean_agreement_target_met": agreement >= 0.99,
                       "clean_differences": differences})
    wall_s = time.perf_counter() - started
    print(f"wall {wall_s:.0f} s with {args.workers} worker(s)")
    report.update({"wall_s": round(wall_s, 1), "cpu": os.cpu_count()})
    print(json.dumps(report))


if __name__ == "__main__":
    main()
