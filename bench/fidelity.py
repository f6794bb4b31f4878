"""The paper's campaign against the authors' published logs, distribution by distribution. Last line: one JSON object.

    python bench/fidelity.py [--sets K] [--logs PATH] [--workers N] [--config FILE]

Runs the persistent-pursuit half of ``config/campaigns/paper.toml`` (K sets,
default the file's 150; configurations A, B, C). It reads the authors' logs of
the same experiment (``bench/data/paper_persistent_runs.json`` unless --logs
says otherwise; see bench/data/README.md). For each configuration it prints the
counts and the distributions below. Each distribution gets its 10th, 50th and
90th percentile on both sides and the two-sample Kolmogorov-Smirnov statistic.
The logs always count in full (their 150 runs are other initial conditions than
our sets, so they are not paired with them). Both sides reduce an encounter to
the same thing, a list of rows, and one function (``quantities``) computes every
quantity from those rows. So each quantity is defined once, as follows.

Rows. The logs hold one row per ``Execute`` line of the authors' rover, about
one a second: (printed time in whole seconds, behaviour, distance, r_TOTAL).
Their behaviour ``move_to_goal`` is the delivery task (ours: ``goal``). A
distance of 0 means no reading yet (ours: None). C's logs have no r_TOTAL.
For our side the encounter runs with a decision trace (sim.campaign.run_encounter
with ``trace=``). A row is the decision record at each whole second of simulated
time: t = 0, 1, 2, ... s. This is a 1 Hz log like theirs, so an episode shorter
than a second can be missed on both sides in the same way. Its distance is the
3D rover-threat distance the decision used, from the record's ``own`` and
``threats`` (None before the first reading). The record after the encounter's
end (behaviour ``done``) is not a row. An event of ours is therefore timed at the
first whole second at or after it, at most 1 s later than the exact time. The
logs' rounding of their printed times is unknown; docs/fidelity.md says how
much the exact times would change.

Quantities (the JSON key, if it has one, in brackets):
- responses: flee, protean, refuge (the paper's three; only flee in B).
- flee triggered [flee]: the encounter has at least one row in flee. This is Table 3's
  "use of simple fleeing" and the logs' ``behaviour_episodes.flee > 0``.
- first trigger time [first_trigger_s]: the time of the first row in any response,
  i.e. the first time the rover leaves its task. In A this can be protean (5 of
  the logs' 150 runs). Encounters with no such row do not count.
- distance at first trigger [first_trigger_distance_m]: that row's distance.
- largest r_TOTAL [max_risk]: the largest r_TOTAL over all rows of the encounter.
- first distance reading: the time of the first row with a distance, and that
  row's r_TOTAL (risk at the first reading).
- the rover's first row: the first row with a distance at or after the rover's
  drive came up, its time, distance and r_TOTAL. The authors' rover logged nothing
  between its row at t = 0 and its drive's start, so on their side this is the first
  reading's row; ours is the world's start (the set's drawn start, else
  [world.rover] start_delay_s), whenever the drone was first read.
- episodes [episodes]: the number of maximal runs of consecutive rows in one
  response, summed over the responses. flee, protean, flee counts 3, and a row of
  the task ends a run. It is the logs' ``behaviour_episodes`` summed.
- captured [captured]: ours, the world's outcome ``captured``. Logs: ``outcome ==
  "captured"``, i.e. the drone logged ``Captured at:``. That includes the logs'
  start-up artefacts (every value 0.0), as the paper's tables do. The table
  gives how many of the logs' captures those are.
- C's delivery time of goal runs [goal_end_s]: among encounters whose outcome is
  goal, the end time. Ours is the end time of the encounter (the step that
  reached the goal), put on the same whole-second grid (rounded up). Logs:
  ``end_time``, the time of the run's last line (``Simulation Finished``).

Statistics: percentiles are numpy's (linear interpolation). The KS statistic is
scipy.stats.ks_2samp's D, the largest gap between the two empirical CDFs.
``flee`` and ``captured`` in the JSON are our counts; the logs' are in the table.
A, B and C run on all sets, each in its own process pool task. Only A and B run
with a trace (about twice as slow). C's quantities come from its result alone.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import ks_2samp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.campaign import default_workers, load_campaign, run_encounter  # noqa: E402
from sim.scenarios import generate  # noqa: E402

CAMPAIGN = ROOT / "config/campaigns/paper.toml"
LOGS = ROOT / "bench/data/paper_persistent_runs.json"
MODE = "persistent"
CONFIGURATIONS = ("A", "B", "C")
TRACED = ("A", "B")  # C computes no risk and takes no decision: its result is enough
TASK = "goal"
RESPONSES = ("flee", "protean", "refuge")
LOG_BEHAVIOURS = {"move_to_goal": TASK, **{name: name for name in RESPONSES}}
RUN_KEYS = ("config", "run", "outcome", "end_time", "steps")


@dataclass(frozen=True, slots=True)
class Row:
    t: float
    behaviour: str  # TASK or one of RESPONSES
    distance_m: float | None  # None: no reading yet
    risk: float | None  # None: not computed (configuration C)


@dataclass(frozen=True, slots=True)
class Encounter:
    configuration: str
    index: int  # our set index, or the logs' run number
    outcome: str  # goal | captured | anything else (timeout, inconclusive)
    end_s: float
    rows: tuple[Row, ...]
    startup_capture: bool = False  # logs: a capture whose every value is 0.0 (a start-up artefact)
    drive_start_s: float | None = None  # when the rover's drive came up; None: at its first row after t = 0


@dataclass(frozen=True, slots=True)
class Quantities:
    flee: bool
    captured: bool
    first_trigger_s: float | None
    first_trigger_distance_m: float | None
    max_risk: float | None
    first_reading_s: float | None
    first_reading_risk: float | None
    drive_row_s: float | None
    drive_row_distance_m: float | None
    drive_row_risk: float | None
    episodes: int
    goal_end_s: float | None


# ------------------------------------------------------------------ quantities


def episodes(rows: Sequence[Row]) -> int:
    """Maximal runs of consecutive rows in one response, summed over the responses."""
    count, previous = 0, TASK
    for row in rows:
        if row.behaviour in RESPONSES and row.behaviour != previous:
            count += 1
        previous = row.behaviour
    return count


def quantities(encounter: Encounter) -> Quantities:
    """Every compared quantity of one encounter (the module docstring defines each)."""
    rows = encounter.rows
    trigger = next((row for row in rows if row.behaviour in RESPONSES), None)
    reading = next((row for row in rows if row.distance_m is not None), None)
    start = 1e-9 if encounter.drive_start_s is None else encounter.drive_start_s - 1e-6
    drive = next((row for row in rows if row.distance_m is not None and row.t >= start), None)
    risks = [row.risk for row in rows if row.risk is not None]
    return Quantities(
        flee=any(row.behaviour == "flee" for row in rows),
        captured=encounter.outcome == "captured",
        first_trigger_s=None if trigger is None else trigger.t,
        first_trigger_distance_m=None if trigger is None else trigger.distance_m,
        max_risk=max(risks) if risks else None,
        first_reading_s=None if reading is None else reading.t,
        first_reading_risk=None if reading is None else reading.risk,
        drive_row_s=None if drive is None else drive.t,
        drive_row_distance_m=None if drive is None else drive.distance_m,
        drive_row_risk=None if drive is None else drive.risk,
        episodes=episodes(rows),
        goal_end_s=encounter.end_s if encounter.outcome == "goal" else None,
    )


# ------------------------------------------------------------------ the logs


class LogError(ValueError):
    """A logs file that cannot be read as the published runs; the message names the file."""


def read_logs(path: str | Path) -> list[Encounter]:
    """The runs of a logs file (bench/data/README.md), each as rows; a bad file raises LogError naming it."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise LogError(f"{path}: cannot read ({error.strerror or error})") from error
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise LogError(f"{path}: not valid JSON, truncated or corrupt ({error})") from error
    runs = data.get("runs") if isinstance(data, dict) else None
    if not isinstance(runs, list):
        raise LogError(f"{path}: no list of runs under 'runs'")
    return [_log_encounter(path, k, run) for k, run in enumerate(runs)]


def _log_encounter(path: Path, k: int, run) -> Encounter:
    where = f"{path}: runs[{k}]"
    if not isinstance(run, dict):
        raise LogError(f"{where}: not an object")
    missing = [key for key in RUN_KEYS if key not in run]
    if missing:
        raise LogError(f"{where}: missing {', '.join(missing)}")
    if not isinstance(run["steps"], list):
        raise LogError(f"{where}: steps is not a list")
    rows = []
    for j, step in enumerate(run["steps"]):
        try:
            t, behaviour, distance, risk = step
            rows.append(Row(float(t), LOG_BEHAVIOURS[behaviour], float(distance) or None,
                            None if risk is None else float(risk)))
        except (TypeError, ValueError, KeyError) as error:
            raise LogError(f"{where}.steps[{j}]: expected [t, behaviour, distance, r_TOTAL], got {step!r}"
                           f" ({type(error).__name__}: {error})") from error
    try:
        return Encounter(str(run["config"]), int(run["run"]), str(run["outcome"]), float(run["end_time"]),
                         tuple(rows), startup_capture=run.get("drone_capture_kind") == "startup_zero_only")
    except (TypeError, ValueError) as error:
        raise LogError(f"{where}: run or end_time is not a number ({error})") from error


# ------------------------------------------------------------------ our campaign


def is_whole_second(t: float) -> bool:
    return abs(t - round(t)) < 1e-6


def rows_from_trace(trace: Iterable[dict]) -> tuple[Row, ...]:
    """Our decision records at whole seconds of simulated time, as rows (a 1 Hz log like the authors')."""
    rows = []
    for record in trace:
        if record.get("kind") != "decision" or not is_whole_second(record["t"]):
            continue
        if record["behaviour"] != TASK and record["behaviour"] not in RESPONSES:
            continue  # "done": the encounter is over
        own, threats = record["own"], record["threats"]
        distance = None
        if own is not None and threats:
            distance = min(math.dist(own, position) for position in threats.values())
        rows.append(Row(float(round(record["t"])), record["behaviour"], distance, record["risk"]))
    return tuple(rows)


@functools.lru_cache(maxsize=4)
def _campaign(config: str, sets: int):
    return load_campaign(config, sets=sets)


def our_encounter(spec: tuple[str, int, int, str]) -> Encounter:
    """One persistent encounter of the campaign file, traced when its configuration decides anything."""
    config, sets, set_index, configuration = spec
    campaign = _campaign(config, sets)
    trace: list[dict] | None = [] if configuration in TRACED else None
    result = run_encounter(campaign, set_index, MODE, configuration, trace=trace)
    rows = rows_from_trace(trace) if trace is not None else ()
    end_s = float(math.ceil(result.end_time_s - 1e-6))  # on the rows' whole-second grid
    return Encounter(configuration, set_index, result.outcome, end_s, rows,
                     drive_start_s=drive_start(campaign, set_index))


def drive_start(campaign, set_index: int) -> float:
    """When the rover's drive comes up in our set: the start drawn for it, else the world's fixed delay."""
    world = campaign.world_for(MODE)
    drawn = generate(campaign.seed, set_index, world).rover_start_s
    return float(world.rover.start_delay_s) if drawn is None else drawn  # a fixed delay when none was drawn


def run_ours(config: Path, sets: int | None, workers: int) -> tuple[list[Encounter], int]:
    """Every persistent encounter of the campaign, in (set, configuration) order, and the number of sets."""
    sets = load_campaign(config, sets=sets).sets
    todo = [(str(config), sets, k, name) for k in range(sets) for name in CONFIGURATIONS]
    if workers <= 1:
        return [our_encounter(spec) for spec in todo], sets
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(our_encounter, todo, chunksize=max(1, len(todo) // (workers * 8)))), sets


# ------------------------------------------------------------------ statistics


def ks_statistic(a: Sequence[float], b: Sequence[float]) -> float | None:
    """Two-sample Kolmogorov-Smirnov D = sup_x |F_a(x) - F_b(x)| (empirical CDFs); None if a side is empty."""
    if len(a) == 0 or len(b) == 0:
        return None
    return float(ks_2samp(a, b, method="asymp").statistic)


def percentiles(values: Sequence[float]) -> list[float] | None:
    """[p10, p50, p90] (numpy's linear interpolation), rounded to 0.01; None for no values."""
    if len(values) == 0:
        return None
    return [round(float(v), 2) for v in np.percentile(values, [10, 50, 90])]


# Quantities field (and JSON key) -> label. A and B have all of them, C only its delivery time.
DISTRIBUTIONS = {
    "first_trigger_s": "first trigger time (s)",
    "first_trigger_distance_m": "distance at first trigger (m)",
    "max_risk": "largest r_TOTAL in the encounter",
    "episodes": "behaviour episodes per encounter",
}
PRINTED_ONLY = {  # printed, not in the JSON line (the shape)
    "first_reading_s": "time of the first distance reading (s)",
    "first_reading_risk": "r_TOTAL at the first distance reading",
    "drive_row_s": "time of the rover's first row (s)",
    "drive_row_distance_m": "distance at the rover's first row (m)",
    "drive_row_risk": "r_TOTAL at the rover's first row",
}
C_DISTRIBUTIONS = {"goal_end_s": "delivery time of goal runs (s)"}


def labels(configuration: str) -> dict[str, str]:
    return DISTRIBUTIONS | PRINTED_ONLY if configuration in TRACED else C_DISTRIBUTIONS


def distribution(ours: list[Quantities], logs: list[Quantities], field: str) -> dict:
    a = [v for q in ours if (v := getattr(q, field)) is not None]
    b = [v for q in logs if (v := getattr(q, field)) is not None]
    ks = ks_statistic(a, b)
    return {"ours": percentiles(a), "logs": percentiles(b), "ks": None if ks is None else round(ks, 3),
            "n": [len(a), len(b)]}


def compare(ours: list[Encounter], logs: list[Encounter]) -> tuple[dict, dict]:
    """(the JSON object's per-configuration part, everything the table prints)."""
    out, shown = {}, {}
    for name in CONFIGURATIONS:
        mine = [quantities(e) for e in ours if e.configuration == name]
        theirs_runs = [e for e in logs if e.configuration == name]
        theirs = [quantities(e) for e in theirs_runs]
        counts = {
            "captured": (sum(q.captured for q in mine), sum(q.captured for q in theirs)),
            "encounters": (len(mine), len(theirs)),
            "startup_captures": sum(e.startup_capture for e in theirs_runs),
        }
        dists = {field: distribution(mine, theirs, field) for field in labels(name)}
        if name in TRACED:
            counts["flee"] = (sum(q.flee for q in mine), sum(q.flee for q in theirs))
            out[name] = {"flee": counts["flee"][0], "captured": counts["captured"][0]}
        else:
            out[name] = {"captured": counts["captured"][0]}
        out[name] |= {key: {k: v for k, v in dists[key].items() if k != "n"}
                      for key in dists if key not in PRINTED_ONLY}
        shown[name] = {"counts": counts, "distributions": dists}
    return out, shown


# ------------------------------------------------------------------ output


def _spread(values: list[float] | None, n: int) -> str:
    if values is None:
        return "--"
    p10, p50, p90 = values
    return f"{p50:.1f} [{p10:.1f}..{p90:.1f}] n={n}"


def table(shown: dict, sets: int, source: str) -> str:
    lines = [f"Persistent pursuit: our {sets} sets ({source}) against the logs' runs;"
             " median [p10..p90], n, and the two-sample KS statistic"]
    for name, cell in shown.items():
        counts = cell["counts"]
        n_ours, n_logs = counts["encounters"]
        artefacts = f" ({counts['startup_captures']} start-up)" if counts["startup_captures"] else ""
        lines.append(f"  {name:<40}{'ours':>26}{'logs':>26}{'KS':>7}")
        for label, key, note in (("flee triggered", "flee", ""), ("captured", "captured", artefacts)):
            if key in counts:
                ours, theirs = counts[key]
                lines.append(f"    {label:<38}{f'{ours} of {n_ours}':>26}{f'{theirs} of {n_logs}{note}':>26}")
        for key, label in labels(name).items():
            d = cell["distributions"][key]
            ks = "--" if d["ks"] is None else f"{d['ks']:.3f}"
            ours, theirs = _spread(d["ours"], d["n"][0]), _spread(d["logs"], d["n"][1])
            lines.append(f"    {label:<38}{ours:>26}{theirs:>26}{ks:>7}")
    return "\n".join(lines)


def shown_path(path: str | Path) -> str:
    """A path as the table shows it: relative to the repository when inside it."""
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", type=int, default=None, help="our initial sets (default: the campaign file's)")
    parser.add_argument("--logs", default=str(LOGS), help=f"the authors' runs (default: {shown_path(LOGS)})")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--config", default=str(CAMPAIGN),
                        help=f"the campaign file, run in persistent mode (default: {shown_path(CAMPAIGN)})")
    args = parser.parse_args()
    try:
        logs = read_logs(args.logs)
    except LogError as error:
        parser.exit(2, f"fidelity: {error}\n")
    started = time.perf_counter()
    ours, sets = run_ours(Path(args.config), args.sets, args.workers)
    wall_s = time.perf_counter() - started
    per_config, shown = compare(ours, logs)
    print(table(shown, sets, shown_path(args.config)))
    traced = sum(e.configuration in TRACED for e in ours)
    print(f"({len(ours)} encounters, {traced} of them traced, in {wall_s:.1f} s wall with {args.workers} workers)")
    print(json.dumps(per_config | {"sets": sets, "wall_s": round(wall_s, 2), "workers": args.workers}))


if __name__ == "__main__":
    main()
