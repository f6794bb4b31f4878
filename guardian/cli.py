"""The ``guardian`` command line: a thin shell over the cores."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from guardian.config import ConfigError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="guardian")
def main() -> None:
    """Risk-triggered self-preservation for autonomous ground rovers."""


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("config/campaigns/paper.toml"), show_default=True, help="Campaign file.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes [default: all cores].")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("runs/campaign"),
              show_default=True, help="Where encounters.csv and summary.json go.")
@click.option("--sets", type=click.IntRange(min=1), default=None, help="Run only the first K initial sets.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def campaign(config_path: Path, workers: int | None, out: Path, sets: int | None, quiet: bool) -> None:
    """Run the paper's experiment: every initial set x pursuit mode x configuration."""
    from tqdm import tqdm

    from sim.campaign import default_workers, load_campaigns, run_campaign, specs, write_outputs, write_variant_outputs
    from sim.metrics import format_tables

    try:
        plans = load_campaigns(config_path, sets=sets)
    except ConfigError as error:
        raise click.ClickException(str(error)) from None
    workers = workers or default_workers()
    total = sum(len(specs(plan)) for plan in plans)
    runs = []
    with tqdm(total=total, unit="enc", disable=quiet, file=sys.stderr, desc="encounters") as bar:
        for plan in plans:
            results, wall_s = run_campaign(plan, workers=workers, progress=bar.update)
            runs.append((plan, results, wall_s))
    if len(runs) == 1 and runs[0][0].variant is None:
        plan, results, wall_s = runs[0]
        data = write_outputs(plan, results, wall_s, workers, out)
        click.echo(format_tables(data["tables"]))
        written = out / "encounters.csv"
    else:
        data = write_variant_outputs(runs, workers, out)
        for name, variant in data["variants"].items():
            click.echo(f"== variant {name} ==")
            click.echo(format_tables(variant["tables"]))
        written = out / "encounters-<variant>.csv"
    click.echo(f"{data['encounters']} encounters, {data['sim_s']:.0f} s simulated in {data['wall_s']:.2f} s wall "
               f"with {workers} worker(s); paper numbers are out of 150 sets.")
    click.echo(f"wrote {written} and {out / 'summary.json'}")

if __name__ == "__main__":
    main()
