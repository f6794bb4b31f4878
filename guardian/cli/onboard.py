"""The commands that face a rover: ``guardian run`` (the service), ``guardian check`` and ``guardian demo``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from guardian.cli.root import load_guardian_config, read_log, main
from guardian.config import ConfigError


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
    config = load_guardian_config(config_path, configuration)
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

    config = load_guardian_config(config_path, None).advisory()
    status, service = _on_links(connect, threats, lambda: run_for(config, connect, threats, seconds))
    if status != 0:
        raise click.ClickException("the check stopped on an error; see the log above")
    report = readiness(service, seconds)
    click.echo(format_readiness(report))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
    sys.exit(0 if report["ready"] else 1)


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
        load_guardian_config(plan.preset, None)  # a bad preset is refused here, with its key and reason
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
    records = read_log(log) if log.exists() else []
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
