"""Pictures of encounters and campaigns, written as PNG (matplotlib's Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BEHAVIOUR_COLOURS = {
    "goal": "#4c72b0",
    "flee": "#dd8452",
    "protean": "#c44e52",
    "refuge": "#55a868",
    "thanatosis": "#8172b3",
    "autotomy": "#937860",
    "evade": "#da8bc3",
    "done": "#999999",
}
FACTOR_COLOURS = {"distance": "#4c72b0", "sound": "#55a868", "approach_speed": "#dd8452", "battery": "#8c8c8c",
                  "closing": "#c44e52"}
OTHER_FACTOR_COLOUR = "#937860"  # a factor with no colour of its own (matplotlib refuses None)
THRESHOLD_NAMES = {"flee": "γ_flee", "protean": "γ_prot", "refuge": "γ_ref", "thanatosis": "γ_than", "autotomy": "γ_auto",
                   "evade": "γ_evade"}


def _segments(decisions: list[dict]) -> list[tuple[str, int, int]]:
    """Runs of equal behaviour as (behaviour, first index, last index)."""
    runs: list[tuple[str, int, int]] = []
    for index, record in enumerate(decisions):
        behaviour = record["behaviour"]
        if runs and runs[-1][0] == behaviour:
            runs[-1] = (behaviour, runs[-1][1], index)
        else:
            runs.append((behaviour, index, index))
    return runs


def _rover_path(record: dict) -> list[float] | None:
    truth = record.get("truth")
    return truth["rover"] if truth else record.get("own")


def _threat_points(record: dict) -> list[list[float]]:
    """Where each drone is in this record: the truth of a campaign trace (every drone), else the
    daemon's belief about the threat that dominates the risk."""
    truth = record.get("truth")
    if truth:
        return truth.get("drones") or [truth["drone"]]
    threat = record.get("threat") or next(iter(record.get("threats") or {}), None)
    point = (record.get("threats") or {}).get(threat) if threat else None
    return [] if point is None else [point]


def plot_encounter(records: list[dict], path: str | Path, title: str | None = None) -> Path:
    """Ground-plane paths coloured by behaviour above a stacked risk timeline with thresholds."""
    header = dict(next((r for r in records if r.get("kind") == "encounter"), {}))
    # A daemon's log (or a replay) names the places and thresholds in its own records.
    mission = next((r for r in records if r.get("kind") == "mission"), None)
    rally = next((r for r in records if r.get("kind") == "refuges"), None)
    config = next((r for r in records if r.get("kind") == "config"), None)
    if mission is not None:
        header.setdefault("goal", mission["goal"])
    if rally is not None:
        header.setdefault("refuges", rally["refuges"])
    if config is not None:
        trigger = config["config"]["trigger"]
        header.setdefault("thresholds", trigger["thresholds"])
        header.setdefault("enabled", trigger["enabled"])
    outcome = next((r for r in records if r.get("kind") == "outcome"), {})
    decisions = [r for r in records if r.get("kind") == "decision" and r.get("own") is not None]
    if not decisions:
        raise ValueError("no decision records to plot")
    figure, (ground, timeline) = plt.subplots(2, 1, figsize=(8, 10), gridspec_kw={"height_ratios": [3, 2]})

    for behaviour, first, last in _segments(decisions):
        points = [_rover_path(r) for r in decisions[first : last + 2]]
        ground.plot([p[1] for p in points], [p[0] for p in points], color=BEHAVIOUR_COLOURS.get(behaviour, "black"),
                    linewidth=2.5, solid_capstyle="round")
    points = [_threat_points(r) for r in decisions]
    for k in range(max((len(p) for p in points), default=0)):
        drone = [p[k] for p in points if len(p) > k]
        ground.plot([p[1] for p in drone], [p[0] for p in drone], color="black", linestyle="--", linewidth=1.2,
                    label="drone" if k == 0 else None)
        ground.scatter([drone[0][1]], [drone[0][0]], marker="^", color="black", zorder=5)
    start = _rover_path(decisions[0])
    ground.scatter([start[1]], [start[0]], marker="o", color=BEHAVIOUR_COLOURS["goal"], zorder=5, label="rover start")
    if header.get("goal"):
        ground.scatter([header["goal"][1]], [header["goal"][0]], marker="*", s=250, color="gold", edgecolor="black",
                       zorder=6, label="delivery goal")
    for refuge in header.get("refuges") or []:
        ground.scatter([refuge[1]], [refuge[0]], marker="s", s=120, color=BEHAVIOUR_COLOURS["refuge"],
                       edgecolor="black", zorder=6, label="refuge")
    if outcome.get("outcome") == "captured":
        end = _rover_path(decisions[-1])
        ground.scatter([end[1]], [end[0]], marker="X", s=200, color="red", zorder=7, label="capture")
    for behaviour in dict.fromkeys(r["behaviour"] for r in decisions):
        ground.plot([], [], color=BEHAVIOUR_COLOURS.get(behaviour, "black"), linewidth=2.5, label=f"rover: {behaviour}")
    ground.set_xlabel("east (m)")
    ground.set_ylabel("north (m)")
    ground.set_aspect("equal", adjustable="datalim")
    ground.grid(alpha=0.3)
    ground.legend(loc="best", fontsize=8)
    ground.set_title(title or _encounter_title(header, outcome))

    times = [r["t"] for r in decisions]
    names = list(dict.fromkeys(name for r in decisions for name in r.get("factors", {})))
    stacks = [[(r.get("factors", {}).get(name) or 0.0) for r in decisions] for name in names]
    if names:
        timeline.stackplot(times, stacks, labels=names, colors=[FACTOR_COLOURS.get(n, OTHER_FACTOR_COLOUR) for n in names], alpha=0.8)
    for behaviour, first, last in _segments(decisions):
        if behaviour != "goal":
            timeline.axvspan(times[first], times[last], color=BEHAVIOUR_COLOURS.get(behaviour, "grey"), alpha=0.15)
    for name, value in (header.get("thresholds") or {}).items():
        if value is not None and name in (header.get("enabled") or [name]):
            timeline.axhline(value, color=BEHAVIOUR_COLOURS.get(name, "grey"), linestyle=":", linewidth=1.2)
            timeline.annotate(THRESHOLD_NAMES.get(name, name), (times[0], value), fontsize=8, va="bottom")
    timeline.set_xlabel("time (s)")
    timeline.set_ylabel("risk r_TOTAL (stacked factors)")
    timeline.grid(alpha=0.3)
    timeline.legend(loc="upper left", fontsize=8)
    figure.tight_layout()
    return _save(figure, path)


def _encounter_title(header: dict, outcome: dict) -> str:
    parts = []
    if "set" in header:
        parts.append(f"set {header['set']}, {header.get('mode', '?')} drone, configuration {header.get('configuration', '?')}")
    if outcome:
        parts.append(f"{outcome.get('outcome')} at {outcome.get('t', 0):.1f} s")
    return ": ".join(parts) or "encounter"


TABLE2_KEYS = ("goal_reached", "distance_increased", "captured", "inconclusive", "relative_success", "relative_failure")
TABLE3_KEYS = ("flee", "protean", "refuge", "none")


def _percent(value, sets: int) -> float | None:
    if value is None:
        return None
    if isinstance(value, (list, tuple)):
        return 100.0 * value[0] / value[1] if value[1] else None
    return 100.0 * value / sets


def plot_campaign(summary: dict, path: str | Path, paper: dict | None = None) -> Path:
    """Table 2 and Table 3 as grouped bars per pursuit mode, ours solid and the paper's hatched beside."""
    tables = summary["tables"]
    modes = list(tables)
    figure, axes = plt.subplots(len(modes), 2, figsize=(14, 4.5 * len(modes)), squeeze=False)
    for row, mode in enumerate(modes):
        configs = sorted(tables[mode])
        for col, (keys, title, pick) in enumerate((
            (TABLE2_KEYS, "Table 2: outcomes", lambda cell, key: cell.get(key)),
            (TABLE3_KEYS, "Table 3: behaviours triggered", lambda cell, key: (cell.get("triggered") or {}).get(key)),
        )):
            axis = axes[row][col]
            width = 0.8 / (2 * len(configs))
            for index, config in enumerate(configs):
                cell = tables[mode][config]
                sets = cell.get("encounters") or summary.get("sets") or 150
                ours = [_percent(pick(cell, key), sets) for key in keys]
                theirs_cell = ((paper or {}).get(mode) or {}).get(config) or {}
                theirs = [_percent(pick(theirs_cell, key), 150) for key in keys]
                colour = f"C{index}"
                x0 = [k - 0.4 + (2 * index + 0.5) * width for k in range(len(keys))]
                axis.bar(x0, [v or 0 for v in ours], width, color=colour, label=f"{config} ours")
                if paper:
                    axis.bar([x + width for x in x0], [v or 0 for v in theirs], width, color=colour, alpha=0.35,
                             hatch="//", edgecolor=colour, label=f"{config} paper")
            axis.set_xticks(range(len(keys)), [k.replace("_", "\n") for k in keys], fontsize=8)
            axis.set_ylabel("% of sets (or of the criterion's base)")
            axis.set_ylim(0, 105)
            axis.set_title(f"{title}, {mode} pursuit")
            axis.grid(axis="y", alpha=0.3)
            axis.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    return _save(figure, path)


def _save(figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
