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

    from sim.campaign import default_workers, load_campaign, run_campaign, specs, write_outputs
    from sim.metrics import format_tables

    try:
        plan = load_campaign(config_path, sets=sets)
    except ConfigError as error:
        raise click.ClickException(str(error)) from None
    workers = workers or default_workers()
    total = len(specs(plan))
    with tqdm(total=total, unit="enc", disable=quiet, file=sys.stderr, desc="encounters") as bar:
        results, wall_s = run_campaign(plan, workers=workers, progress=bar.update)
    data = write_outputs(plan, results, wall_s, workers, out)
    click.echo(format_tables(data["tables"]))
    click.echo(f"{data['encounters']} encounters, {data['sim_s']:.0f} s simulated in {data['wall_s']:.2f} s wall "
               f"with {workers} worker(s); paper numbers are out of 150 sets.")
    click.echo(f"wrote {out / 'encounters.csv'} and {out / 'summary.json'}")


@main.command(name="sim")
@click.option("--listen", "listen", multiple=True, metavar="URL",
              help="Where to serve, pymavlink style: tcpin:HOST:PORT (tcp: too), udpin:HOST:PORT, udpout:HOST:PORT. "
                   "Repeatable. [default: tcpin:127.0.0.1:5760 and udpout:127.0.0.1:14550, like ArduPilot SITL]")
@click.option("--scenario", "scenario_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A scenario TOML file (rover, drone, goal, refuge in local NED metres).")
@click.option("--seed", type=click.IntRange(min=0), default=2017, show_default=True,
              help="Campaign seed: picks the initial set (unless --scenario) and seeds the world.")
@click.option("--set", "set_index", type=click.IntRange(min=0), default=0, show_default=True,
              help="Which initial set of the seeded campaign.")
@click.option("--mode", type=click.Choice(["persistent", "cautious"]), default=None,
              help="Drone pursuit mode [default: the preset's, else persistent].")
@click.option("--speed", type=click.FloatRange(min=0), default=1.0, show_default=True,
              help="Multiple of real time; 0 runs as fast as possible. Timestamps are simulated time.")
@click.option("--config", "preset", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A preset whose [world] tables set the world (e.g. config/paper-2017.toml).")
@click.option("--autostart", is_flag=True, help="Arm and set AUTO at t = 0, as in the paper.")
@click.option("--once", is_flag=True, help="Exit when the encounter ends; print its outcome as one JSON line.")
@click.option("--home", default="-35.363261,149.165230,584", show_default=True, metavar="LAT,LON[,ALT]",
              help="Home (the local origin): degrees, metres AMSL.")
@click.option("--drone-position/--no-drone-position", default=True, show_default=True,
              help="The drone's own GLOBAL_POSITION_INT (system 2).")
@click.option("--remote-id/--no-remote-id", default=False, show_default=True,
              help="The drone broadcasts Remote ID (OPEN_DRONE_ID_BASIC_ID / _LOCATION).")
@click.option("--obstacle/--no-obstacle", default=False, show_default=True,
              help="The rover's sensor reports the drone as anonymous OBSTACLE_DISTANCE_3D.")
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
def sim_command(listen, scenario_path, seed, set_index, mode, speed, preset, autostart, once, home, drone_position,
        remote_id, obstacle, signing_key, loss, latency_ms, jitter_ms, duplicate, reorder, corrupt, fault_seed,
        fault_direction) -> None:
    """Serve the simulated world over MAVLink: an ArduPilot Rover autopilot (system 1) and a drone (system 2)."""
    from sim.autopilot import SimOptions
    from sim.faults import FaultConfig
    from sim.serve import DEFAULT_LISTEN, SimRun, parse_home, serve

    try:
        run = SimRun(
            listen=tuple(listen) or DEFAULT_LISTEN, scenario_path=scenario_path, seed=seed, set_index=set_index,
            mode=mode, speed=speed, preset=preset, autostart=autostart, once=once, home=parse_home(home),
            signing_key=signing_key,
            faults=FaultConfig(loss=loss, latency_s=latency_ms / 1000, jitter_s=jitter_ms / 1000, duplicate=duplicate,
                               reorder=reorder, corrupt=corrupt),
            fault_seed=fault_seed, fault_direction=fault_direction,
            options=SimOptions(drone_position=drone_position, remote_id=remote_id, obstacle=obstacle),
        )
        serve(run)
    except (ConfigError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from None


if __name__ == "__main__":
    main()
