"""The commands that read logs back: ``guardian replay`` and ``guardian plot``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from guardian.cli.root import load_guardian_config, read_log, main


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
        config = load_guardian_config(config_path, None)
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
        other = replay_log(data, load_guardian_config(compare_path, None), seed)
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
        records = _tlog_decisions(log, config_path) if log.suffix == ".tlog" else read_log(log)
        try:
            written = plot_encounter(records, out or log.with_suffix(".png"))
        except ValueError as error:
            raise click.ClickException(f"{log}: {error}") from None
        click.echo(f"plot: {written}")


def _tlog_decisions(log: Path, config_path: Path | None) -> list[dict]:
    """A telemetry log's decisions, by replaying it (any .tlog: guardian's, MAVProxy's, QGroundControl's)."""
    from guardian.replay import recorded_config, replay as replay_log

    seed = 0
    if config_path is None and (recorded := recorded_config(log.parent)) is not None:
        config, seed = recorded
    else:
        config = load_guardian_config(config_path, None)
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
