"""The paper's success criteria and its Tables 2 and 3 (section 5.2; PAPER_MODEL.md).

- strong success: the delivery goal was reached;
- success (distance increased): among encounters not captured, the final
  distance is larger than under configuration C for the same initial set;
- strong failure: captured; inconclusive: neither by the time limit;
- relative success: goal reached, among the sets captured under C;
- relative failure: captured, among the sets that reached the goal under C.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

RESPONSES = ("flee", "protean", "refuge", "thanatosis", "autotomy", "evade")
PAPER_TRIGGERED = ("flee", "protean", "refuge")


@dataclass(frozen=True, slots=True)
class EncounterResult:
    set_index: int
    mode: str
    configuration: str
    outcome: str  # goal | captured | timeout
    end_time_s: float
    final_distance_m: float  # d(t) at the end, 3D as the paper's eq. 3
    min_distance_m: float  # smallest horizontal distance, the capture criterion
    triggered: Mapping[str, float] = field(default_factory=dict)  # response -> first time entered
    parcel_released: bool = False
    parcel_taken: bool = False
    escapable: bool | None = None  # the escape oracle's verdict for this set and mode (sim/oracle.py)
    behaviour_changes: int = 0  # how often the trigger changed the behaviour (oscillation shows here)


#: The paper's Table 2 and Table 3, out of 150 sets per cell.
PAPER_TABLES: dict = {
    "persistent": {
        "A": {"goal_reached": 116, "distance_increased": [97, 118], "captured": 32, "inconclusive": 2,
              "relative_success": [8, 11], "relative_failure": [29, 138],
              "triggered": {"flee": 148, "protean": 59, "refuge": 25, "none": 2}},
        "B": {"goal_reached": 138, "distance_increased": [114, 138], "captured": 12, "inconclusive": 0,
              "relative_success": [6, 11], "relative_failure": [7, 138],
              "triggered": {"flee": 148, "protean": None, "refuge": None, "none": 2}},
        "C": {"goal_reached": 138, "distance_increased": None, "captured": 11, "inconclusive": 1,
              "relative_success": None, "relative_failure": None, "triggered": None},
    },
    "cautious": {
        "A": {"goal_reached": 143, "distance_increased": [87, 144], "captured": 6, "inconclusive": 1,
              "relative_success": [5, 5], "relative_failure": [6, 145],
              "triggered": {"flee": 141, "protean": 41, "refuge": 2, "none": 9}},
        "B": {"goal_reached": 145, "distance_increased": [60, 148], "captured": 2, "inconclusive": 3,
              "relative_success": [5, 5], "relative_failure": [2, 145],
              "triggered": {"flee": 142, "protean": None, "refuge": None, "none": 8}},
        "C": {"goal_reached": 145, "distance_increased": None, "captured": 5, "inconclusive": 0,
              "relative_success": None, "relative_failure": None, "triggered": None},
    },
}

BASELINE = "C"

#: A delivery is "clear" when no threat came within this horizontal distance: its time is the cost of
#: false alarms (a guardian that flees from nothing delivers late).
CLEAR_DISTANCE_M = 5.0


def tables(results: Iterable[EncounterResult]) -> dict:
    """Table 2 and Table 3 counts per mode and configuration, in the summary.json shape."""
    cells: dict[str, dict[str, dict[int, EncounterResult]]] = {}
    for result in results:
        cells.setdefault(result.mode, {}).setdefault(result.configuration, {})[result.set_index] = result
    out: dict = {}
    for mode, by_config in cells.items():
        baseline = by_config.get(BASELINE)
        out[mode] = {name: _cell(runs, baseline if name != BASELINE else None) for name, runs in by_config.items()}
    return out


def _cell(runs: dict[int, EncounterResult], baseline: dict[int, EncounterResult] | None) -> dict:
    outcomes = [r.outcome for r in runs.values()]
    cell: dict = {
        "encounters": len(runs),
        "goal_reached": outcomes.count("goal"),
        "captured": outcomes.count("captured"),
        "inconclusive": outcomes.count("timeout"),
        # Captures where some open-loop policy survived (sim/oracle.py); None when the oracle did not run.
        "captured_escapable": None if any(r.escapable is None for r in runs.values()) else sum(
            1 for r in runs.values() if r.outcome == "captured" and r.escapable),
        "median_clear_delivery_s": median_clear_delivery(runs.values()),
        "mean_behaviour_changes": round(sum(r.behaviour_changes for r in runs.values()) / max(1, len(runs)), 2),
        "distance_increased": None,
        "relative_success": None,
        "relative_failure": None,
    }
    triggered = {name: sum(1 for r in runs.values() if name in r.triggered) for name in RESPONSES}
    triggered["none"] = sum(1 for r in runs.values() if not r.triggered)
    cell["triggered"] = triggered
    if baseline is None:
        return cell
    paired = [(r, baseline[k]) for k, r in runs.items() if k in baseline]
    not_captured = [(r, c) for r, c in paired if r.outcome != "captured"]
    cell["distance_increased"] = [sum(1 for r, c in not_captured if r.final_distance_m > c.final_distance_m), len(not_captured)]
    captured_under_c = [(r, c) for r, c in paired if c.outcome == "captured"]
    cell["relative_success"] = [sum(1 for r, _ in captured_under_c if r.outcome == "goal"), len(captured_under_c)]
    goal_under_c = [(r, c) for r, c in paired if c.outcome == "goal"]
    cell["relative_failure"] = [sum(1 for r, _ in goal_under_c if r.outcome == "captured"), len(goal_under_c)]
    return cell


def median_clear_delivery(runs: Iterable[EncounterResult]) -> float | None:
    """Median end time of the encounters that reached the goal with no threat ever within CLEAR_DISTANCE_M."""
    times = [r.end_time_s for r in runs if r.outcome == "goal" and r.min_distance_m > CLEAR_DISTANCE_M]
    return round(statistics.median(times), 2) if times else None


EFFICACY_COLUMNS = (
    ("captured", "captured"),
    ("captured_escapable", "escapable"),
    ("relative_failure", "rel.fail"),
    ("goal_reached", "goal"),
    ("median_clear_delivery_s", "clear s"),
    ("mean_behaviour_changes", "changes"),
)


def format_efficacy(summary_tables: dict) -> str:
    """Per mode and configuration: captures (all, and where an escape existed), relative failures,
    goals, and the median delivery time of clear encounters."""
    lines = ["Efficacy: captured (where an escape existed), relative failures, goals, median clear delivery (s),"
             " behaviour changes per encounter"]
    for mode, by_config in summary_tables.items():
        lines.append(f"  {mode + ' pursuit':<22}" + "".join(f"{label:>11}" for _, label in EFFICACY_COLUMNS))
        for name, cell in by_config.items():
            values = []
            for key, _ in EFFICACY_COLUMNS:
                value = cell.get(key)
                values.append("--" if value is None else (f"{value:.1f}" if isinstance(value, float) else _show(value)))
            lines.append(f"  {name:<22}" + "".join(f"{v:>11}" for v in values))
        lines.append("")
    return "\n".join(lines)


TABLE2_ROWS = (
    ("goal_reached", "Delivery goal reached (strong success)"),
    ("distance_increased", "Distance increased (success)"),
    ("captured", "Rover was captured (strong failure)"),
    ("inconclusive", "Not captured, goal not reached (inconclusive)"),
    ("relative_success", "Goal reached, of captured with C (rel. success)"),
    ("relative_failure", "Captured, of goal reached with C (rel. failure)"),
)
TABLE3_ROWS = (
    ("flee", "Use of simple fleeing"),
    ("protean", "Use of fleeing with proteanism"),
    ("refuge", "Use of refuge seeking"),
    ("thanatosis", "Use of thanatosis"),
    ("autotomy", "Use of autotomy"),
    ("evade", "Use of evade (not in the paper)"),
    ("none", "No behaviours triggered"),
)


def _show(value) -> str:
    if value is None:
        return "--"
    if isinstance(value, (list, tuple)):
        return f"{value[0]}/{value[1]}"
    return str(value)


def format_tables(summary_tables: dict, paper: dict = PAPER_TABLES) -> str:
    """Table 2 and Table 3 in the paper's layout: for each configuration, ours then the paper's."""
    lines: list[str] = []
    label_width = 50
    for title, rows, pick in (
        ("Table 2: outcomes", TABLE2_ROWS, lambda cell, key: cell.get(key)),
        ("Table 3: behaviours triggered", TABLE3_ROWS, lambda cell, key: (cell.get("triggered") or {}).get(key)),
    ):
        lines.append(title)
        for mode, by_config in summary_tables.items():
            configs = sorted(by_config)
            header = f"  {mode + ' pursuit':<{label_width - 2}}" + "".join(f"{c:>18}" for c in configs)
            lines.append(header)
            lines.append(f"  {'':<{label_width - 2}}" + "".join(f"{'ours':>9}{'paper':>9}" for _ in configs))
            for key, label in rows:
                ours = [pick(by_config[c], key) for c in configs]
                theirs = [pick(paper.get(mode, {}).get(c) or {}, key) for c in configs]
                if key in ("thanatosis", "autotomy", "evade") and not any(ours):
                    continue
                cells = "".join(f"{_show(o):>9}{_show(p):>9}" for o, p in zip(ours, theirs))
                lines.append(f"  {label:<{label_width - 2}}{cells}")
            lines.append("")
    return "\n".join(lines)
