"""``guardian campaign`` and ``guardian tune``: many encounters, in-process, through the bytes or on Dask."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from guardian.cli.root import main
from guardian.config import ConfigError


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("config/campaigns/paper.toml"), show_default=True, help="Campaign file.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes [default: all cores].")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("runs/campaign"),
              show_default=True, help="Where encounters.csv and summary.json go.")
@click.option("--sets", type=click.IntRange(min=1), default=None, help="Run only the first K initial sets.")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Campaign seed instead of the file's (held-out evaluation: a seed nothing was tuned on).")
@click.option("--trace", "traces", type=click.IntRange(min=0), multiple=True,
              help="Also write the decision log of initial set K, every mode and configuration (repeatable).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--dask", "dask", metavar="local[:N]|tcp://HOST:PORT", default=None,
              help="Run on Dask: a local cluster of N worker processes [default N: all cores], or the running "
                   "scheduler at this address (dask scheduler / dask worker). Same files as the process pool.")
@click.option("--link", is_flag=True,
              help="Play every encounter through the real bytes: guardian's service against the simulator's "
                   "autopilot, in memory, with the link faults below (seeded from the campaign seed).")
@click.option("--loss", type=click.FloatRange(0, 1), default=0.0, help="With --link: packet loss probability.")
@click.option("--latency-ms", type=click.FloatRange(0, 60000), default=0.0, help="With --link: one-way delay.")
@click.option("--jitter-ms", type=click.FloatRange(0, 60000), default=0.0, help="With --link: delay spread (+-).")
@click.option("--duplicate", type=click.FloatRange(0, 1), default=0.0, help="With --link: duplication probability.")
@click.option("--reorder", type=click.FloatRange(0, 1), default=0.0, help="With --link: reordering probability.")
@click.option("--corrupt", type=click.FloatRange(0, 1), default=0.0,
              help="With --link: probability one byte of a packet is changed.")
def campaign(config_path: Path, workers: int | None, out: Path, sets: int | None, seed: int | None,
             traces: tuple[int, ...], quiet: bool, dask: str | None, link: bool, loss: float, latency_ms: float,
             jitter_ms: float, duplicate: float, reorder: float, corrupt: float) -> None:
    """Run the paper's experiment: every initial set x pursuit mode x configuration."""
    from tqdm import tqdm

    from guardian.plots import plot_campaign, plot_encounter
    from sim.campaign import load_campaigns, run_encounter, specs, write_trace
    from sim.campaign_outputs import variants_summary
    from sim.executors import ExecutorError, open_executor, stream_campaign
    from sim.metrics import PAPER_TABLES, format_efficacy, format_tables

    from guardian.resources import shipped_file

    try:
        plans = load_campaigns(shipped_file(config_path), sets=sets, seed=seed)
    except ConfigError as error:
        raise click.ClickException(str(error)) from None
    if dask is not None and workers is not None:
        raise click.UsageError("--workers and --dask exclude each other (local:N sets a local cluster's workers)")
    if dask is not None and link:
        raise click.UsageError("--link plays the bytes in the process pool; it does not take --dask")
    faults = _link_faults(link, loss, latency_ms, jitter_ms, duplicate, reorder, corrupt)
    total = sum(len(specs(plan)) for plan in plans)
    plain = len(plans) == 1 and plans[0].variant is None  # a plain campaign: the files as they always were
    csv_names = ["encounters.csv"] if plain else [f"encounters-{plan.variant}.csv" for plan in plans]
    if link:
        from sim.campaign import default_workers
        from sim.campaign_outputs import write_outputs, write_variant_outputs
        from sim.link_campaign import run_link_campaign

        workers = workers or default_workers()
        played = []
        with tqdm(total=total, unit="enc", disable=quiet, file=sys.stderr, desc="encounters") as bar:
            for plan in plans:
                results, wall_s = run_link_campaign(plan, faults, workers=workers, progress=bar.update)
                played.append((plan, results, wall_s))
        if plain:
            data = write_outputs(*played[0], workers, out)
            summaries = [data]
        else:
            data = write_variant_outputs(played, workers, out)
            summaries = list(data["variants"].values())
        description = f"{workers} worker process{'es' if workers > 1 else ''}, through the bytes"
    else:
        try:
            executor = open_executor(dask, workers)
        except ExecutorError as error:
            raise click.ClickException(str(error)) from None
        with executor, tqdm(total=total, unit="enc", disable=quiet, file=sys.stderr, desc="encounters") as bar:
            out.mkdir(parents=True, exist_ok=True)
            try:
                runs = [stream_campaign(plan, executor, out / name, bar.update)
                        for plan, name in zip(plans, csv_names)]
            except ExecutorError as error:
                raise click.ClickException(str(error)) from None
        workers = executor.workers
        summaries = [run.summary(workers) for run in runs]
        data = summaries[0] if plain else variants_summary(
            plans[0], {p.variant: s for p, s in zip(plans, summaries)}, workers)
        (out / "summary.json").write_text(json.dumps(data, indent=2) + "\n")
        description = executor.description
    written = ", ".join(str(out / name) for name in csv_names)
    for plan, summary in zip(plans, summaries):
        if plan.variant is not None:
            click.echo(f"== variant {plan.variant} ==")
        click.echo(format_tables(summary["tables"]))
        click.echo(format_efficacy(summary["tables"]))
    click.echo(f"{data['encounters']} encounters, {data['sim_s']:.0f} s simulated in {data['wall_s']:.2f} s wall "
               f"with {description}; paper numbers are out of 150 sets.")
    click.echo(f"wrote {written} and {out / 'summary.json'}")
    for plan, summary in zip(plans, summaries):
        suffix = "" if plan.variant is None else f"-{plan.variant}"
        click.echo(f"plot: {plot_campaign(summary, out / f'campaign{suffix}.png', PAPER_TABLES)}")
        for set_index in traces:
            for mode in plan.modes:
                for configuration in plan.configurations:
                    records: list[dict] = []
                    run_encounter(plan, set_index, mode, configuration, records)
                    log = out / "traces" / f"set{set_index:03d}{suffix}-{mode}-{configuration}.jsonl"
                    write_trace(records, log)
                    click.echo(f"trace: {log}  plot: {plot_encounter(records, log.with_suffix('.png'))}")


def _link_faults(link: bool, loss: float, latency_ms: float, jitter_ms: float, duplicate: float, reorder: float,
                 corrupt: float):
    """The link campaign's faults; fault options without --link are a mistake worth saying."""
    from sim.faults import FaultConfig

    faults = FaultConfig(loss=loss, latency_s=latency_ms / 1000, jitter_s=jitter_ms / 1000, duplicate=duplicate,
                         reorder=reorder, corrupt=corrupt)
    if faults.active and not link:
        raise click.UsageError("--loss, --latency-ms, --jitter-ms, --duplicate, --reorder and --corrupt "
                               "need --link (the in-process campaign has no link)")
    return faults


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="A tune file (config/tune/), or the name of a shipped one (tune/guardian-efficacy).")
@click.option("--trials", type=click.IntRange(min=1), default=20, show_default=True,
              help="Trials to add to the study (a stored study resumes: its trials count towards the best).")
@click.option("--storage", "storage_url", metavar="URL", default=None,
              help="An Optuna storage URL, e.g. postgresql://user:pass@host/db for a study shared by many "
                   "machines [default: sqlite:///OUT/study.db].")
@click.option("--dask", "dask", metavar="local[:N]|tcp://HOST:PORT", default=None,
              help="Run the trials' encounters on Dask, one trial per worker at a time.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Without --dask: worker processes for each trial's encounters [default: all cores].")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where best.toml, trials.csv, history.png and held_out.json go [default: runs/tune/NAME].")
def tune(config_path: Path, trials: int, storage_url: str | None, dask: str | None, workers: int | None,
         out: Path | None) -> None:
    """Tune a preset's parameters with Optuna on campaigns; compare the best with the base on a held-out seed."""
    from guardian.resources import shipped_file
    from sim.executors import ExecutorError, open_executor
    from sim.tuning.spec import load_tune
    from sim.tuning.study import TuneError, tune as run_tune

    try:
        plan = load_tune(shipped_file(config_path))
    except ConfigError as error:
        raise click.ClickException(str(error)) from None
    if dask is not None and workers is not None:
        raise click.UsageError("--workers and --dask exclude each other (local:N sets a local cluster's workers)")
    try:
        with open_executor(dask, workers) as executor:
            run_tune(plan, trials, storage_url, executor, out or Path("runs/tune") / plan.name, click.echo)
    except (ExecutorError, TuneError) as error:
        raise click.ClickException(str(error)) from None
