"""The paper's success criteria and its Tables 2 and 3 (section 5.2; docs/paper-model.md, "Success criteria").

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
    tally = TableTally()
    for result in results:
        cells.setdefault(result.mode, {}).setdefault(result.configuration, {})[result.set_index] = result
        tally.declare(result.mode, result.configuration)  # cells in the order they first appear
    by_set: dict[tuple[str, int], list[EncounterResult]] = {}
    for mode, by_config in cells.items():
        for runs in by_config.values():
            for set_index, result in runs.items():
                by_set.setdefault((mode, set_index), []).append(result)
    for group in by_set.values():
        tally.add_set(group)
    return tally.tables()


@dataclass(slots=True)
class _CellTally:
    encounters: int = 0
    goal_reached: int = 0
    captured: int = 0
    inconclusive: int = 0
    oracle_missing: bool = False  # some encounter carried no oracle verdict
    captured_escapable: int = 0
    clear_delivery_s: list[float] = field(default_factory=list)
    behaviour_changes: int = 0
    triggered: dict[str, int] = field(default_factory=lambda: dict.fromkeys((*RESPONSES, "none"), 0))
    distance_increased: list[int] = field(default_factory=lambda: [0, 0])
    relative_success: list[int] = field(default_factory=lambda: [0, 0])
    relative_failure: list[int] = field(default_factory=lambda: [0, 0])


class TableTally:
    """Table 2 and Table 3 built up one initial set at a time, so that a campaign's summary does not
    need its encounters kept: what it holds grows with the number of cells, not of encounters (but
    for one float per clear delivery, which the median needs)."""

    def __init__(self) -> None:
        self._cells: dict[str, dict[str, _CellTally]] = {}

    def declare(self, mode: str, configuration: str) -> _CellTally:
        return self._cells.setdefault(mode, {}).setdefault(configuration, _CellTally())

    def add_set(self, results: Iterable[EncounterResult]) -> None:
        """Every configuration's result on one initial set and mode (paired with the baseline's there)."""
        results = list(results)
        baseline = next((r for r in results if r.configuration == BASELINE), None)
        for r in results:
            cell = self.declare(r.mode, r.configuration)
            cell.encounters += 1
            if r.outcome == "goal":
                cell.goal_reached += 1
            elif r.outcome == "captured":
                cell.captured += 1
            elif r.outcome == "timeout":
                cell.inconclusive += 1
            if r.escapable is None:
                cell.oracle_missing = True
            elif r.outcome == "captured" and r.escapable:
                cell.captured_escapable += 1
            if r.outcome == "goal" and r.min_distance_m > CLEAR_DISTANCE_M:
                cell.clear_delivery_s.append(r.end_time_s)
            cell.behaviour_changes += r.behaviour_changes
            for name in RESPONSES:
                if name in r.triggered:
                    cell.triggered[name] += 1
            if not r.triggered:
                cell.triggered["none"] += 1
            if baseline is None or r.configuration == BASELINE:
                continue
            if r.outcome != "captured":
                cell.distance_increased[1] += 1
                cell.distance_increased[0] += r.final_distance_m > baseline.final_distance_m
            if baseline.outcome == "captured":
                cell.relative_success[1] += 1
                cell.relative_success[0] += r.outcome == "goal"
            if baseline.outcome == "goal":
                cell.relative_failure[1] += 1
                cell.relative_failure[0] += r.outcome == "captured"

    def tables(self) -> dict:
        """The summary.json shape (as :func:`tables` of all the encounters added)."""
        out: dict = {}
        for mode, by_config in self._cells.items():
            paired = BASELINE in by_config
            out[mode] = {name: _cell(cell, paired and name != BASELINE) for name, cell in by_config.items()}
        return out


def _cell(tally: _CellTally, paired: bool) -> dict:
    times = tally.clear_delivery_s
    return {
        "encounters": tally.encounters,
        "goal_reached": tally.goal_reached,
        "captured": tally.captured,
        "inconclusive": tally.inconclusive,
        # Captures where some open-loop policy survived (sim/oracle.py); None when the oracle did not run.
        "captured_escapable": None if tally.oracle_missing else tally.captured_escapable,
        "median_clear_delivery_s": _median(times),
        "mean_behaviour_changes": round(tally.behaviour_changes / max(1, tally.encounters), 2),
        "distance_increased": list(tally.distance_increased) if paired else None,
        "relative_success": list(tally.relative_success) if paired else None,
        "relative_failure": list(tally.relative_failure) if paired else None,
        "triggered": dict(tally.triggered),
    }


def median_clear_delivery(runs: Iterable[EncounterResult]) -> float | None:
    """Median end time of the encounters that reached the goal with no threat ever within CLEAR_DISTANCE_M."""
    return _median([r.end_time_s for r in runs if r.outcome == "goal" and r.min_distance_m > CLEAR_DISTANCE_M])


def _median(times: list[float]) -> float | None:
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
