"""What a campaign leaves on disk: encounters.csv (one row per encounter) and summary.json (the tables).

The in-process loop (sim/campaign.py), the streamed executors (sim/executors.py) and the link
campaign (sim/link_campaign.py) write through these functions, so their files are alike byte for byte.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

from sim.metrics import RESPONSES, EncounterResult, tables

if TYPE_CHECKING:
    from sim.campaign import Campaign


CSV_FIELDS = (
    "set", "mode", "config", "outcome", "end_time_s", "final_distance_m", "min_distance_m", "behaviours",
    "behaviour_changes",
    *(f"{name}_first_s" for name in RESPONSES), "parcel_released", "parcel_taken", "escapable",
)


def write_csv(results: list[EncounterResult], path: Path) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_FIELDS)
        writer.writerows(csv_row(r) for r in results)


def csv_row(r: EncounterResult) -> list:
    """One encounter as a row of encounters.csv (CSV_FIELDS)."""
    firsts = [("" if name not in r.triggered else f"{r.triggered[name]:.1f}") for name in RESPONSES]
    return [
        r.set_index, r.mode, r.configuration, r.outcome, f"{r.end_time_s:.1f}",
        f"{r.final_distance_m:.3f}", f"{r.min_distance_m:.3f}",
        ";".join(name for name in RESPONSES if name in r.triggered), r.behaviour_changes,
        *firsts, int(r.parcel_released), int(r.parcel_taken),
        "" if r.escapable is None else int(r.escapable),
    ]


def summary(campaign: Campaign, results: list[EncounterResult], wall_s: float, workers: int) -> dict:
    return summary_of(campaign, tables(results), len(results), sum(r.end_time_s for r in results), wall_s, workers)


def summary_of(campaign: Campaign, counts: dict, encounters: int, sim_s: float, wall_s: float, workers: int) -> dict:
    """summary.json from the campaign's tables and totals (sim/executors.py streams them, keeping no results)."""
    return {
        "encounters": encounters,
        "wall_s": round(wall_s, 3),
        "sim_s": round(sim_s, 1),
        "workers": workers,
        "seed": campaign.seed,
        "sets": campaign.sets,
        "source": campaign.source,
        "tables": counts,
    }


def write_outputs(campaign: Campaign, results: list[EncounterResult], wall_s: float, workers: int, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(results, out / "encounters.csv")
    data = summary(campaign, results, wall_s, workers)
    (out / "summary.json").write_text(json.dumps(data, indent=2) + "\n")
    return data


def write_variant_outputs(
    runs: list[tuple[Campaign, list[EncounterResult], float]], workers: int, out: Path
) -> dict:
    """Several variants of one campaign: encounters-<variant>.csv each, and one summary.json whose
    ``variants`` maps each name to the summary a single campaign would have (with its ``tables``)."""
    out.mkdir(parents=True, exist_ok=True)
    variants = {}
    for campaign, results, wall_s in runs:
        write_csv(results, out / f"encounters-{campaign.variant}.csv")
        variants[campaign.variant] = summary(campaign, results, wall_s, workers)
    data = variants_summary(runs[0][0], variants, workers)
    (out / "summary.json").write_text(json.dumps(data, indent=2) + "\n")
    return data


def variants_summary(first: Campaign, variants: dict[str, dict], workers: int) -> dict:
    """One summary.json for several variants: their totals, and each variant's own summary."""
    return {
        "encounters": sum(v["encounters"] for v in variants.values()),
        "wall_s": round(sum(v["wall_s"] for v in variants.values()), 3),
        "sim_s": round(sum(v["sim_s"] for v in variants.values()), 1),
        "workers": workers,
        "seed": first.seed,
        "sets": first.sets,
        "variants": variants,
    }
