"""The ``guardian`` command line: a thin shell over the cores."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from guardian.config import ConfigError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="rover-guardian")
def main() -> None:
    """Risk-triggered self-preservation for autonomous ground rovers."""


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
    from sim.campaign import load_campaigns, run_encounter, specs, variants_summary, write_trace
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
        from sim.campaign import default_workers, write_outputs, write_variant_outputs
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
            runs = [stream_campaign(plan, executor, out / name, bar.update) for plan, name in zip(plans, csv_names)]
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


@main.command()
@click.option("--connect", required=True, metavar="URL",
              help="The autopilot link, pymavlink style: tcp:HOST:PORT (connect), tcpin:HOST:PORT (listen), "
                   "udpin:HOST:PORT or udp: (listen), udpout:HOST:PORT (send), serial:DEV:BAUD.")
@click.option("--threats", metavar="URL", default=None,
              help="A second link for threat sources only (ADS-B, Remote ID, radar); it never speaks for the rover.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A preset (TOML), or the name of a shipped one (guardian, paper-fixed, rover, ...); "
                   "its [world] section, if any, is ignored.")
@click.option("--configuration", type=click.Choice(["A", "B", "C"]), default=None,
              help="Restrict the trigger to the paper's configuration A, B or C.")
@click.option("--log-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write guardian.tlog and decisions.jsonl here.")
@click.option("--advisory", is_flag=True,
              help="Decide, log and report, but never command the autopilot (daemon.commands.advisory).")
@click.option("-v", "--verbose", is_flag=True, help="Log at debug level.")
def run(connect: str, threats: str | None, config_path: Path | None, configuration: str | None,
        log_dir: Path | None, advisory: bool, verbose: bool) -> None:
    """The onboard service: MAVLink in, risk and behaviours, rover modes out."""
    import logging

    from guardian.daemon.runner import run_daemon

    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    config = _load_guardian_config(config_path, configuration)
    if advisory:
        config = config.advisory()
    sys.exit(_on_links(connect, threats, lambda: run_daemon(config, connect, threats, log_dir)))


def _on_links(connect: str, threats: str | None, start):
    """``start()`` once both link strings parse; a link that cannot be opened is a clear error, not a traceback."""
    from guardian.daemon.transport import parse_endpoint

    for url in filter(None, (connect, threats)):
        try:
            parse_endpoint(url)
        except ValueError as error:
            raise click.BadParameter(str(error)) from None
    try:
        return start()
    except OSError as error:  # a port that cannot be opened or bound (pyserial's errors are OSErrors too)
        hint = ""
        if any(url.strip().lower().startswith("udp:") for url in filter(None, (connect, threats))):
            hint = " (udp: listens on HOST:PORT, as in pymavlink and MAVProxy; to send there, write udpout:)"
        raise click.ClickException(f"cannot open the link: {error}{hint}") from None


@main.command()
@click.option("--connect", required=True, metavar="URL", help="The autopilot's MAVLink endpoint, as for `guardian run`.")
@click.option("--threats", metavar="URL", default=None, help="A second link that carries threat sources.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A preset file (the link, streams and signing settings matter here).")
@click.option("--seconds", type=click.FloatRange(min=1, max=600), default=5.0, show_default=True,
              help="How long to listen.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the findings as JSON here.")
def check(connect: str, threats: str | None, config_path: Path | None, seconds: float, json_path: Path | None) -> None:
    """Listen to a rover's link without commanding it; say whether guardian could protect it (exit 1 if not)."""
    from guardian.check import format_readiness, readiness
    from guardian.daemon.runner import run_for

    config = _load_guardian_config(config_path, None).advisory()
    status, service = _on_links(connect, threats, lambda: run_for(config, connect, threats, seconds))
    if status != 0:
        raise click.ClickException("the check stopped on an error; see the log above")
    report = readiness(service, seconds)
    click.echo(format_readiness(report))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    sys.exit(0 if report["ready"] else 1)


def _load_guardian_config(config_path: Path | None, configuration: str | None):
    from guardian.config import GuardianConfig, load_config
    from guardian.resources import shipped_file

    try:
        config = load_config(shipped_file(config_path))[0] if config_path else GuardianConfig()
        return config.with_configuration(configuration) if configuration else config
    except ConfigError as error:
        raise click.ClickException(str(error)) from None


@main.command()
@click.option("--seed", type=click.IntRange(min=0), default=2017, show_default=True, help="Campaign seed of the initial set.")
@click.option("--set", "set_index", type=click.IntRange(min=0), default=None,
              help="Which initial set of that seed [default: 9 for guardian's preset, 7 for A, B, C].")
@click.option("--mode", type=click.Choice(["persistent", "cautious"]), default="persistent", show_default=True)
@click.option("--config", "config", default="guardian", show_default=True, metavar="guardian|A|B|C|FILE",
              help="guardian's own preset (config/guardian.toml); the paper's configuration A, B or C of "
                   "config/paper-2017.toml, in the paper's world; or a preset file.")
@click.option("--world", "world", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="The world the simulator serves: a preset's or campaign file's [world] "
                   "[default: config/campaigns/efficacy/fast.toml for guardian's preset, else the preset's].")
@click.option("--speed", type=click.FloatRange(min=0.1, max=100), default=10.0, show_default=True,
              help="Simulated seconds per wall second.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("runs/demo"), show_default=True,
              help="Where the logs go.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the summary as JSON here.")
@click.option("--firmware", type=click.Choice(["ardupilot", "px4"]), default="ardupilot", show_default=True,
              help="The simulated autopilot: ArduPilot Rover, or a PX4 rover.")
def demo(seed: int, set_index: int | None, mode: str, config: str, world: Path | None, speed: float, out: Path,
         json_path: Path | None, firmware: str) -> None:
    """One encounter end to end: the simulator and the guardian daemon as two processes on loopback.

    With no options: guardian's own preset on an encounter that doing nothing loses, with what
    doing nothing (configuration C) gives on the same set, computed in-process, beside it.
    """
    from guardian.demo import DEMO_SET, DEMO_WORLD, GUARDIAN_PRESET, PAPER_PRESET, PAPER_SET, DemoError, DemoPlan, \
        format_summary, run_demo
    from guardian.resources import shipped_file

    world = world and shipped_file(world)  # a shipped campaign's world by name, e.g. efficacy/pair
    if config == "guardian":
        plan = DemoPlan(preset=GUARDIAN_PRESET, configuration=None, world=world or DEMO_WORLD,
                        set_index=DEMO_SET if set_index is None else set_index)
    elif config in ("A", "B", "C"):
        plan = DemoPlan(preset=PAPER_PRESET, configuration=config, world=world,
                        set_index=PAPER_SET if set_index is None else set_index)
    else:
        plan = DemoPlan(preset=shipped_file(config).resolve(), configuration=None, world=world,
                        set_index=PAPER_SET if set_index is None else set_index)
        _load_guardian_config(plan.preset, None)  # a bad preset is refused here, with its key and reason
    plan.seed, plan.mode, plan.speed, plan.out, plan.firmware = seed, mode, speed, out, firmware
    try:
        baseline = _doing_nothing(plan.world_file, seed, plan.set_index, mode)
    except ConfigError as error:
        raise click.ClickException(str(error)) from None
    click.echo(f"starting the simulator and the guardian (seed {seed}, set {plan.set_index}, {mode} drone, "
               f"x{speed:g})...")
    try:
        summary = run_demo(plan)
    except DemoError as error:
        raise click.ClickException(f"demo failed: {error} (see {out}/sim.log and {out}/guardian.log)") from None
    summary["doing_nothing"] = baseline
    click.echo(format_summary(summary))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(summary, indent=2) + "\n")
        click.echo(f"summary: {json_path}")
    log = Path(summary["decision_log"])
    records = _read_log(log) if log.exists() else []
    if records:
        from guardian.plots import plot_encounter

        click.echo(f"plot:      {plot_encounter(records, out / 'encounter.png')}")


def _doing_nothing(world_file: Path, seed: int, set_index: int, mode: str) -> dict:
    """Configuration C on the demo's set, in-process: what the rover would have met without guardian."""
    from guardian.config import GuardianConfig
    from sim.campaign import Campaign, run_encounter
    from sim.serve import load_world

    world = load_world(world_file, mode).config
    campaign = Campaign(seed=seed, sets=set_index + 1, modes=(mode,), configurations=("C",), guardian=GuardianConfig(),
                        world=world)
    result = run_encounter(campaign, set_index, mode, "C")
    return {"outcome": result.outcome, "end_time_s": result.end_time_s, "min_distance_m": round(result.min_distance_m, 3)}


EXIT_SKIPPED = 3  # replay finished, but some log records were skipped


@main.command()
@click.argument("tlog", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Replay with this preset [default: the one recorded in decisions.jsonl beside the log].")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write the replayed decisions.jsonl here.")
@click.option("--compare", "compare_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also replay with this preset and print where and when the decisions differ.")
def replay(tlog: Path, config_path: Path | None, out: Path | None, compare_path: Path | None) -> None:
    """Re-run a telemetry log (.tlog) through the decision core. Exit status 3 if records were skipped."""
    from guardian.logs.decisions import DecisionLog
    from guardian.replay import differences, recorded_config, replay as replay_log

    seed = 0
    if config_path is None and (recorded := recorded_config(tlog.parent)) is not None:
        config, seed = recorded
        click.echo(f"configuration: as recorded in {tlog.parent / 'decisions.jsonl'}")
    else:
        config = _load_guardian_config(config_path, None)
    data = tlog.read_bytes()
    result = replay_log(data, config, seed)
    for skipped in result.skipped:
        click.echo(f"{tlog}: byte {skipped.offset}: skipped: {skipped.reason}", err=True)
    click.echo(f"{result.messages} messages replayed, {len(result.skipped)} skipped")
    for t, behaviour in result.behaviours():
        click.echo(f"  t={t:8.2f} s  {behaviour}")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        log = DecisionLog(open(out / "decisions.jsonl", "w", encoding="utf-8"))
        for record in result.records:
            log.write(record)
        log.close()
        click.echo(f"decision log: {out / 'decisions.jsonl'}")
    if compare_path is not None:
        other = replay_log(data, _load_guardian_config(compare_path, None), seed)
        lines = differences(result.records, other.records)
        click.echo(f"compared with {compare_path}: " + (f"{len(lines)} difference(s)" if lines else "no difference"))
        for line in lines:
            click.echo(f"  {line}")
    if result.skipped:
        sys.exit(EXIT_SKIPPED)


@main.group()
def plot() -> None:
    """Draw encounters and campaigns as PNG pictures."""


@plot.command("encounter")
@click.argument("source", type=click.Path(exists=True, path_type=Path))
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="For a .tlog: replay it with this preset [default: as recorded beside it].")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="PNG to write [default: beside the log, .png].")
def plot_encounter_command(source: Path, config_path: Path | None, out: Path | None) -> None:
    """Paths and risk timeline of one encounter: a decision log (.jsonl), a telemetry log (.tlog), or a directory of them."""
    from guardian.plots import plot_encounter

    if source.is_dir():
        logs = sorted(source.glob("*.jsonl")) or sorted(source.glob("*.tlog"))
    else:
        logs = [source]
    if not logs:
        raise click.ClickException(f"{source}: no decision log (*.jsonl) or telemetry log (*.tlog) here")
    if out is not None and len(logs) > 1:
        raise click.ClickException(f"{source}: holds {len(logs)} logs; name one, or drop --out")
    for log in logs:
        records = _tlog_decisions(log, config_path) if log.suffix == ".tlog" else _read_log(log)
        try:
            written = plot_encounter(records, out or log.with_suffix(".png"))
        except ValueError as error:
            raise click.ClickException(f"{log}: {error}") from None
        click.echo(f"plot: {written}")


def _read_log(log: Path) -> list[dict]:
    from guardian.logs.decisions import read_decisions

    records, bad = read_decisions(log)
    for line in bad:
        click.echo(f"{log}:{line.line}: skipped: {line.reason}", err=True)
    return records


def _tlog_decisions(log: Path, config_path: Path | None) -> list[dict]:
    """A telemetry log's decisions, by replaying it (any .tlog: guardian's, MAVProxy's, QGroundControl's)."""
    from guardian.replay import recorded_config, replay as replay_log

    seed = 0
    if config_path is None and (recorded := recorded_config(log.parent)) is not None:
        config, seed = recorded
    else:
        config = _load_guardian_config(config_path, None)
    result = replay_log(log.read_bytes(), config, seed)
    for skipped in result.skipped:
        click.echo(f"{log}: byte {skipped.offset}: skipped: {skipped.reason}", err=True)
    return [{"kind": "config", "seed": seed, "config": config.model_dump(mode="json")}, *result.records]


@plot.command("campaign")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="PNG to write [default: DIRECTORY/campaign.png].")
def plot_campaign_command(directory: Path, out: Path | None) -> None:
    """Table 2 and Table 3 of a campaign's summary.json as bar charts beside the paper's numbers."""
    from guardian.plots import plot_campaign
    from sim.metrics import PAPER_TABLES

    summary_path = directory / "summary.json"
    try:
        data = json.loads(summary_path.read_text())
        data["tables"]
    except FileNotFoundError:
        raise click.ClickException(f"{summary_path}: no such file (run 'guardian campaign --out {directory}')") from None
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise click.ClickException(f"{summary_path}: not a campaign summary ({error})") from None
    click.echo(f"plot: {plot_campaign(data, out or directory / 'campaign.png', PAPER_TABLES)}")


@main.command(name="sim")
@click.option("--listen", "listen", multiple=True, metavar="URL",
              help="Where to serve, pymavlink style: tcpin:HOST:PORT, udpin:HOST:PORT (udp: too), udpout:HOST:PORT. "
                   "Repeatable. [default: tcpin:127.0.0.1:5760 and udpout:127.0.0.1:14550, like ArduPilot SITL]")
@click.option("--scenario", "scenario_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A scenario TOML file (rover, drone, goal, refuge in local NED metres).")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Campaign seed: picks the initial set (unless --scenario) and seeds the world "
                   "[default: the campaign file's seed, else 2017].")
@click.option("--set", "set_index", type=click.IntRange(min=0), default=0, show_default=True,
              help="Which initial set of the seeded campaign.")
@click.option("--mode", type=click.Choice(["persistent", "cautious"]), default=None,
              help="Drone pursuit mode [default: the campaign file's first mode, the preset's, else persistent].")
@click.option("--speed", type=click.FloatRange(min=0), default=1.0, show_default=True,
              help="Multiple of real time; 0 runs as fast as possible. Timestamps are simulated time.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A preset whose [world] tables set the world (e.g. config/paper-2017.toml), or a campaign file "
                   "(e.g. config/campaigns/efficacy/pair.toml): the world its campaign runs, and its seed.")
@click.option("--autostart", is_flag=True, help="Arm and set AUTO at t = 0, as in the paper.")
@click.option("--once", is_flag=True, help="Exit when the encounter ends; print its outcome as one JSON line.")
@click.option("--linger", "linger_s", type=click.FloatRange(0, 60), default=0.2, show_default=True,
              help="With --once: wall seconds to keep serving after the outcome (clients winding down).")
@click.option("--home", default="-35.363261,149.165230,584", show_default=True, metavar="LAT,LON[,ALT]",
              help="Home (the local origin): degrees, metres AMSL.")
@click.option("--drone-position/--no-drone-position", default=True, show_default=True,
              help="Each drone's own GLOBAL_POSITION_INT (systems 2, 3, ...) while the world would sense it.")
@click.option("--streams/--no-streams", "default_streams", default=True, show_default=True,
              help="Stream the rover's telemetry unasked; off: HEARTBEAT only until asked, as a port with SRn_* = 0.")
@click.option("--remote-id/--no-remote-id", default=False, show_default=True,
              help="The drones broadcast Remote ID (OPEN_DRONE_ID_BASIC_ID / _LOCATION).")
@click.option("--obstacle/--no-obstacle", default=False, show_default=True,
              help="The rover's sensor reports each drone it sees as anonymous OBSTACLE_DISTANCE_3D.")
@click.option("--signing-key", envvar="GUARDIAN_SIM_SIGNING_KEY", default=None, metavar="KEY",
              help="MAVLink 2 signing: 64 hex digits, or a passphrase (SHA-256). Unsigned commands are then refused.")
@click.option("--loss", type=click.FloatRange(0, 1), default=0.0, help="Link fault: packet loss probability.")
@click.option("--latency-ms", type=click.FloatRange(0, 60000), default=0.0, help="Link fault: one-way delay.")
@click.option("--jitter-ms", type=click.FloatRange(0, 60000), default=0.0, help="Link fault: delay spread (+-).")
@click.option("--duplicate", type=click.FloatRange(0, 1), default=0.0, help="Link fault: duplication probability.")
@click.option("--reorder", type=click.FloatRange(0, 1), default=0.0, help="Link fault: reordering probability.")
@click.option("--corrupt", type=click.FloatRange(0, 1), default=0.0, help="Link fault: one-byte corruption probability.")
@click.option("--fault-seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seeds the link faults.")
@click.option("--fault-direction", type=click.Choice(["both", "out", "in"]), default="both", show_default=True,
              help="Which way the faults apply: to what the sim sends (out), receives (in), or both.")
@click.option("--firmware", type=click.Choice(["ardupilot", "px4"]), default="ardupilot", show_default=True,
              help="The autopilot's personality: ArduPilot Rover, or a PX4 rover.")
def sim_command(listen, scenario_path, seed, set_index, mode, speed, config_path, autostart, once, linger_s, home,
        drone_position, default_streams, remote_id, obstacle, signing_key, loss, latency_ms, jitter_ms, duplicate,
        reorder, corrupt, fault_seed, fault_direction, firmware) -> None:
    """Serve the simulated world over MAVLink: a rover autopilot (system 1) and its drones (2, 3, ...)."""
    from sim.autopilot import SimOptions
    from sim.faults import FaultConfig
    from sim.serve import DEFAULT_LISTEN, SimRun, parse_home, serve

    try:
        run = SimRun(
            listen=tuple(listen) or DEFAULT_LISTEN, scenario_path=scenario_path, seed=seed, set_index=set_index,
            mode=mode, speed=speed, config_path=config_path, autostart=autostart, once=once, linger_s=linger_s,
            home=parse_home(home), signing_key=signing_key,
            faults=FaultConfig(loss=loss, latency_s=latency_ms / 1000, jitter_s=jitter_ms / 1000, duplicate=duplicate,
                               reorder=reorder, corrupt=corrupt),
            fault_seed=fault_seed, fault_direction=fault_direction,
            options=SimOptions(drone_position=drone_position, remote_id=remote_id, obstacle=obstacle,
                               default_streams=default_streams),
            firmware=firmware,
        )
        serve(run)
    except (ConfigError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from None


if __name__ == "__main__":
    main()
