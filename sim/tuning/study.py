"""Running a tune file's Optuna study and writing what it found.

A trial is the tuned preset, with the values Optuna suggests, run on every training campaign;
its score comes from the campaigns' tables (escapable captures and the median clear-path
delivery time). The study lives in an Optuna storage (a SQLite file in the output folder unless
told otherwise), so running the same command again adds trials to it. Only this process talks
to the storage: with ``--dask`` the trials' encounters run on the cluster and several trials run
at once, one per worker, but Optuna asks and is told here.

Outputs: ``best.toml`` (extends the base preset, overrides only the tuned keys), ``trials.csv``,
``history.png``, and ``held_out.json`` with the best and base presets on a held-out seed.
"""

from __future__ import annotations

import csv
import json
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from guardian.config import ConfigError
from sim.campaign import Campaign
from sim.executors import DaskExecutor, PoolExecutor, StreamedRun, stream_campaign
from sim.metrics import CLEAR_DISTANCE_M, EncounterResult, median_clear_delivery
from sim.tuning.spec import Dimension, TunePlan

TUNED = "tuned"  # the best preset's configuration name in the held-out comparison


class TuneError(RuntimeError):
    """A study that cannot be opened or has nothing to report."""


@dataclass(frozen=True)
class Score:
    escapable: int  # captures where an escape existed (sim/oracle.py), over every campaign and mode
    captured: int
    # The median end time of the clear-path deliveries (no threat within 5 m) of every campaign
    # pooled: a world where such deliveries are rare (ambush) moves it little when one appears.
    delivery_s: float
    undelivered: int = 0  # encounters that ended at the time limit: neither delivered nor captured

    def objective(self, plan: TunePlan) -> float | tuple[float, float]:
        failures = self.escapable + plan.undelivered_weight * self.undelivered
        if plan.objective == "pareto":
            return float(failures), self.delivery_s
        return failures + plan.delivery_weight * self.delivery_s


@dataclass
class CampaignsRun:
    """Campaigns run side by side: each one's tables, and their clear-path deliveries."""

    runs: list[StreamedRun]
    clear: list[EncounterResult]  # only these are kept: the pooled median needs them

    def score(self, configuration: str) -> Score:
        escapable = captured = undelivered = 0
        for run in self.runs:
            for cells in run.tables.values():
                escapable += cells[configuration]["captured_escapable"] or 0
                captured += cells[configuration]["captured"]
                undelivered += cells[configuration]["inconclusive"]
        median = median_clear_delivery(r for r in self.clear if r.configuration == configuration)
        # No clear delivery anywhere is the worst there is: as slow as the longest time limit.
        worst = max(run.campaign.world.time_limit_s for run in self.runs)
        return Score(escapable, captured, worst if median is None else median, undelivered)


def run_all(campaigns: list[Campaign], executor: PoolExecutor | DaskExecutor) -> CampaignsRun:
    """The campaigns at once on the executor (its workers stay busy across their ends), in their order."""
    clear: list[EncounterResult] = []

    def keep_clear(unit: list[EncounterResult]) -> None:
        clear.extend(r for r in unit if r.outcome == "goal" and r.min_distance_m > CLEAR_DISTANCE_M)

    with ThreadPoolExecutor(max_workers=len(campaigns)) as threads:
        runs = list(threads.map(lambda c: stream_campaign(c, executor, None, on_set=keep_clear), campaigns))
    return CampaignsRun(runs, clear)


def suggest(trial, key: str, dimension: Dimension) -> Any:
    if dimension.kind == "choice":
        return trial.suggest_categorical(key, list(dimension.choices))
    if dimension.kind == "int":
        return trial.suggest_int(key, int(dimension.low), int(dimension.high), step=int(dimension.step or 1),
                                 log=dimension.log)
    return trial.suggest_float(key, dimension.low, dimension.high, step=dimension.step, log=dimension.log)


def open_storage(url: str):
    import optuna

    try:
        return optuna.storages.RDBStorage(url)
    except Exception as error:  # SQLAlchemy and drivers raise many kinds; each means the same here
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise TuneError(f"--storage {url}: cannot be opened ({reason})") from None


def open_study(plan: TunePlan, storage):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    directions = ["minimize", "minimize"] if plan.objective == "pareto" else ["minimize"]
    try:
        study = optuna.create_study(study_name=plan.name, storage=storage, load_if_exists=True,
                                    directions=directions, sampler=optuna.samplers.TPESampler(seed=plan.sampler_seed))
    except ValueError as error:  # e.g. a stored study of this name with other directions
        raise TuneError(f"study '{plan.name}': {error}") from None
    if len(study.directions) != len(directions):
        raise TuneError(f"study '{plan.name}' in this storage has {len(study.directions)} objective(s), "
                        f"the tune file {len(directions)}: name another study ([tune] name) or storage")
    return study


def optimise(plan: TunePlan, study, trials: int, executor: PoolExecutor | DaskExecutor, parallel: int,
             echo: Callable[[str], Any]) -> None:
    """``trials`` more trials, ``parallel`` at a time."""

    def objective(trial):
        overrides = {key: suggest(trial, key, dimension) for key, dimension in plan.space.items()}
        result = run_all(plan.trial_campaigns(overrides), executor).score(plan.configuration)
        for name, value in (("escapable", result.escapable), ("captured", result.captured),
                            ("undelivered", result.undelivered), ("delivery_s", result.delivery_s)):
            trial.set_user_attr(name, value)
        return result.objective(plan)

    def report(study, trial) -> None:
        if trial.values is None:
            echo(f"trial {trial.number}: {trial.state.name.lower()}")
            return
        attrs = trial.user_attrs
        echo(f"trial {trial.number}: escapable {attrs['escapable']}, captured {attrs['captured']}, undelivered "
             f"{attrs.get('undelivered', '--')}, clear delivery {attrs['delivery_s']:.1f} s -> {_values(trial.values)}")

    # A suggested combination the preset refuses (e.g. an evade speed over max_speed_mps) fails
    # that trial alone; the study goes on.
    study.optimize(objective, n_trials=trials, n_jobs=parallel, catch=(ConfigError,), callbacks=[report])


def best_trial(plan: TunePlan, study):
    complete = [t for t in study.trials if t.values is not None]
    if not complete:
        raise TuneError(f"study '{plan.name}': no trial has finished")
    if plan.objective == "pareto":  # of the Pareto front, the fewest failures, then the fastest
        return min(study.best_trials, key=lambda t: (t.values[0], t.values[1], t.number))
    return study.best_trial


# ------------------------------------------------------------------ outputs


def best_preset_toml(plan: TunePlan, trial, out: Path) -> str:
    """The best trial as a preset: ``extends`` the base, then the tuned keys, by table."""
    base = os.path.relpath(plan.base.resolve(), out.resolve())
    lines = [
        f"# Tuned by guardian tune --config {plan.source}: study '{plan.name}', trial {trial.number}",
        f"# ({_values(trial.values)}; escapable {trial.user_attrs.get('escapable')}, "
        f"clear delivery {trial.user_attrs.get('delivery_s')} s)",
        f"# on seed {plan.seed}, {plan.sets} sets per campaign. Only the tuned keys; the rest is the base preset's.",
        f"extends = {json.dumps(base)}",
    ]
    tables: dict[str, dict[str, Any]] = {}
    for key in plan.space:
        table, _, leaf = key.rpartition(".")
        tables.setdefault(table, {})[leaf] = trial.params[key]
    for table, values in sorted(tables.items()):  # a table before its sub-tables, for the reader
        lines.append("")
        lines.append(f"[{table}]")
        lines.extend(f"{leaf} = {_toml_value(value)}" for leaf, value in values.items())
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return json.dumps(str(value))  # a JSON string is a TOML basic string


def _values(values) -> str:
    return ", ".join(f"{v:.3f}" for v in values)


def write_trials_csv(plan: TunePlan, study, path: Path) -> None:
    objectives = ["objective"] if len(study.directions) == 1 else ["failures_objective", "delivery_objective"]
    measured = ("escapable", "captured", "undelivered", "delivery_s")
    fields = ["trial", "state", *objectives, *plan.space, *measured, "duration_s"]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(fields)
        for trial in sorted(study.trials, key=lambda t: t.number):
            values = trial.values or [""] * len(objectives)
            duration = "" if trial.duration is None else round(trial.duration.total_seconds(), 2)
            writer.writerow([trial.number, trial.state.name, *values, *(trial.params.get(k, "") for k in plan.space),
                             *(trial.user_attrs.get(k, "") for k in measured),
                             duration])


def write_history_png(plan: TunePlan, study, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization.matplotlib import plot_optimization_history

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optuna marks its matplotlib plots experimental
        if plan.objective == "pareto":
            axes = plot_optimization_history(study, target=lambda t: t.values[0],
                                             target_name="escapable captures + weighted undelivered")
        else:
            axes = plot_optimization_history(study)
    axes.set_title(f"guardian tune: {plan.name}")
    axes.figure.set_size_inches(8, 4.5)
    axes.figure.tight_layout()
    axes.figure.savefig(path, dpi=100)
    plt.close(axes.figure)


def held_out(plan: TunePlan, trial, executor: PoolExecutor | DaskExecutor) -> dict:
    """The base and the best preset on the held-out seed, campaign by campaign, on the same sets."""
    overrides = {key: trial.params[key] for key in plan.space}
    both = run_all(plan.held_out_campaigns(overrides, TUNED), executor)
    worlds = {}
    for path, run in zip(plan.campaign_files, both.runs):
        worlds[path.stem] = {
            name: {mode: _brief(cells[configuration]) for mode, cells in run.tables.items()}
            for name, configuration in (("base", plan.configuration), ("best", TUNED))
        }
    totals = {name: both.score(configuration).__dict__
              for name, configuration in (("base", plan.configuration), ("best", TUNED))}
    return {"seed": plan.held_out_seed, "sets": plan.held_out_sets, "trial": trial.number, "params": overrides,
            "worlds": worlds, "totals": totals}


def _brief(cell: dict) -> dict:
    return {key: cell[key] for key in ("captured", "captured_escapable", "goal_reached", "inconclusive",
                                       "median_clear_delivery_s")}


def format_held_out(report: dict) -> str:
    lines = [f"Held-out seed {report['seed']} ({report['sets']} sets per campaign, never trained on): "
             "base preset vs best trial " + str(report["trial"]),
             f"  {'campaign':<12}{'':>6}{'captured':>10}{'escapable':>11}{'goal':>7}{'undelivered':>13}"
             f"{'clear s':>9}"]
    for world, by_preset in report["worlds"].items():
        for name in ("base", "best"):
            for mode, cell in by_preset[name].items():
                clear = cell["median_clear_delivery_s"]
                lines.append(f"  {world:<12}{name:>6}{cell['captured']:>10}{cell['captured_escapable']:>11}"
                             f"{cell['goal_reached']:>7}{cell['inconclusive']:>13}"
                             f"{'--' if clear is None else f'{clear:.1f}':>9}")
    for name in ("base", "best"):
        total = report["totals"][name]
        lines.append(f"  {'all':<12}{name:>6}{total['captured']:>10}{total['escapable']:>11}{'':>7}"
                     f"{total['undelivered']:>13}{total['delivery_s']:>9.1f}")
    return "\n".join(lines)


# ------------------------------------------------------------------ the whole run


def tune(plan: TunePlan, trials: int, storage_url: str | None, executor: PoolExecutor | DaskExecutor, out: Path,
         echo: Callable[[str], Any]) -> dict:
    """Open (or resume) the study, add ``trials`` trials, write the outputs; returns the held-out report.

    A storage named by URL is opened before the output folder is made, so that a URL that cannot
    be opened leaves nothing behind.
    """
    storage = None if storage_url is None else open_storage(storage_url)
    out.mkdir(parents=True, exist_ok=True)
    if storage is None:
        storage = open_storage(f"sqlite:///{(out / 'study.db').resolve()}")
    study = open_study(plan, storage)
    before = len(study.trials)
    parallel = executor.workers if isinstance(executor, DaskExecutor) else 1
    echo(f"study '{plan.name}': {before} trial(s) stored; {trials} more on {executor.description}"
         f"{f', {parallel} at a time' if parallel > 1 else ''}")
    if before == 0:
        # The first trial is the base preset itself, so the study's best is never worse than it on
        # the training sets, and the trials table shows what the search gained.
        point = plan.base_point()
        if point is not None:
            study.enqueue_trial(point)
            echo("trial 0 is the base preset")
        else:
            echo("the base preset's values are not all in the space: every trial is sampled")
    optimise(plan, study, trials, executor, parallel, echo)
    best = best_trial(plan, study)
    (out / "best.toml").write_text(best_preset_toml(plan, best, out))
    write_trials_csv(plan, study, out / "trials.csv")
    write_history_png(plan, study, out / "history.png")
    report = held_out(plan, best, executor)
    (out / "held_out.json").write_text(json.dumps(report, indent=2) + "\n")
    echo(f"best: trial {best.number} of {len(study.trials)} ({_values(best.values)}): "
         + ", ".join(f"{k} = {v!r}" for k, v in best.params.items()))
    echo(format_held_out(report))
    echo(f"wrote {out / 'best.toml'}, {out / 'trials.csv'}, {out / 'history.png'}, {out / 'held_out.json'}")
    return report
