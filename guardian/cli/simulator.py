"""``guardian sim``: the simulated world served over MAVLink."""

from __future__ import annotations

from pathlib import Path

import click

from guardian.cli.root import main
from guardian.config import ConfigError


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
                   "(e.g. config/campaigns/efficacy/pair.toml): the world its campaign runs, and its seed. "
                   "Shipped files can be named without the path (paper-2017, campaigns/efficacy/pair).")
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

    from guardian.resources import shipped_file

    config_path = config_path and shipped_file(config_path)  # a shipped world by name, e.g. campaigns/efficacy/pair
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
