"""The ``guardian`` command group and what its commands share: loading a preset, reading a decision log."""

from __future__ import annotations

from pathlib import Path

import click

from guardian.config import ConfigError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="rover-guardian")
def main() -> None:
    """Risk-triggered self-preservation for autonomous ground rovers."""


def load_guardian_config(config_path: Path | None, configuration: str | None):
    from guardian.config import GuardianConfig, load_config
    from guardian.resources import shipped_file

    try:
        config = load_config(shipped_file(config_path))[0] if config_path else GuardianConfig()
        return config.with_configuration(configuration) if configuration else config
    except ConfigError as error:
        raise click.ClickException(str(error)) from None


def read_log(log: Path) -> list[dict]:
    from guardian.logs.decisions import read_decisions

    records, bad = read_decisions(log)
    for line in bad:
        click.echo(f"{log}:{line.line}: skipped: {line.reason}", err=True)
    return records
