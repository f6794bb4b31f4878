"""``guardian sim``: build the world, the autopilot and the endpoint from command-line choices, and serve.

A scenario comes from a campaign seed and set index (the same initial set
the campaign would draw) or from a TOML file with the fields of
:class:`sim.scenarios.Scenario`::

    drone = [12.0, -5.0]      # north, east (m) from home
    goal = [3.0, 4.0]         # the delivery location
    refuge = [-6.0, 2.0]      # the hideaway (a rally point)
    # optional: rover = [0, 0], rover_heading_rad, drone_heading_rad, drone_hover_s, drone_launch_s,
    # first_reading_s, rover_start_s, index, and for a world of several drones one [[other_drones]] table each
    # (position = [n, e], heading_rad, hover_s, launch_s)

The world's parameters come from ``--config``: a campaign file (one with a
``[campaign]`` table, e.g. ``config/campaigns/efficacy/pair.toml``) gives the
world its campaign runs and the seed it draws sets from, so ``--set K`` is
the encounter the in-process campaign plays as set K; a preset gives its
``[world]`` tables (e.g. ``config/paper-2017.toml``); no file, the defaults.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from pydantic import Field

from guardian.config import ConfigError, load_config, read_toml, validate
from guardian.mavlink.units import Geodetic, valid_lat_lon
from sim.autopilot import SITL_HOME, RoverAutopilot, SimOptions
from sim.config import Frozen, WorldConfig
from sim.endpoint import SimEndpoint, realtime_factor, run as run_endpoint
from sim.faults import FaultConfig
from sim.link import EndpointSpec, parse_endpoint, signing_key
from sim.scenarios import WORLD_KEY, DroneStart, Scenario, encounter_seed, generate
from sim.world import World

DEFAULT_LISTEN = ("tcpin:127.0.0.1:5760", "udpout:127.0.0.1:14550")
DEFAULT_SEED = 2017  # the paper campaign's, when neither --seed nor a campaign file names one

Point = tuple[float, float]


class DroneStartFile(Frozen):
    position: Point
    heading_rad: float = 0.0
    hover_s: float = Field(0.0, ge=0)
    launch_s: float = Field(0.0, ge=0)


class ScenarioFile(Frozen):
    index: int = Field(0, ge=0)
    rover: Point = (0.0, 0.0)
    rover_heading_rad: float = 0.0
    drone: Point
    drone_heading_rad: float = 0.0
    goal: Point
    refuge: Point
    drone_hover_s: float = Field(0.0, ge=0)
    first_reading_s: float = Field(0.0, ge=0)
    drone_launch_s: float = Field(0.0, ge=0)
    other_drones: tuple[DroneStartFile, ...] = ()
    rover_start_s: float | None = Field(None, ge=0)  # None: the world's [world.rover] start_delay_s


def load_scenario(path: str | Path) -> Scenario:
    raw = read_toml(path)
    prefix = "scenario" if isinstance(raw.get("scenario"), dict) else ""
    spec = validate(ScenarioFile, raw[prefix] if prefix else raw, str(path), prefix)
    others = tuple(DroneStart(**other.model_dump()) for other in spec.other_drones)
    return Scenario(**(spec.model_dump() | {"other_drones": others}))


@dataclass(frozen=True)
class SimWorld:
    """The world a ``--config`` file sets, and the seed its campaign draws sets from (None: it names none)."""

    config: WorldConfig
    campaign_seed: int | None = None


def load_world(path: str | Path | None, mode: str | None = None) -> SimWorld:
    """A campaign file's world as its campaign runs it (in its first mode unless ``mode`` says otherwise),
    a preset's [world] tables, or the defaults."""
    if path is not None and "campaign" in read_toml(path):
        from sim.campaign import load_campaign  # here: only a campaign file needs the runner and guardian's core

        campaign = load_campaign(path)
        return SimWorld(campaign.world_for(mode or campaign.modes[0]), campaign.seed)
    world = WorldConfig()
    if path is not None:
        _, extra = load_config(path)
        world = validate(WorldConfig, extra.get("world", {}), str(path), "world")
    if mode is not None:
        world = world.model_copy(update={"mode": mode})
    return SimWorld(world)


def parse_home(text: str) -> Geodetic:
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        raise ValueError(f"--home '{text}': expected LAT,LON[,ALT] in degrees and metres") from None
    if len(parts) not in (2, 3) or not valid_lat_lon(parts[0], parts[1]):
        raise ValueError(f"--home '{text}': expected LAT,LON[,ALT] with a valid latitude and longitude")
    return Geodetic(parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)


@dataclass(frozen=True)
class SimRun:
    """Everything ``guardian sim`` was asked for."""

    listen: tuple[str, ...] = DEFAULT_LISTEN
    scenario_path: Path | None = None
    seed: int | None = None  # None: the campaign file's, else DEFAULT_SEED
    set_index: int = 0
    mode: str | None = None
    speed: float = 1.0
    config_path: Path | None = None  # a preset or a campaign file (load_world)
    autostart: bool = False
    once: bool = False
    linger_s: float = 0.2  # with once: wall seconds to keep serving after the outcome
    home: Geodetic = SITL_HOME
    signing_key: str | None = None
    faults: FaultConfig = FaultConfig()
    fault_seed: int = 0
    fault_direction: str = "both"
    options: SimOptions = field(default_factory=SimOptions)
    firmware: str = "ardupilot"  # the autopilot's personality: FIRMWARES


#: The firmware personalities the simulator plays.
FIRMWARES = ("ardupilot", "px4")


def autopilot_class(firmware: str) -> type[RoverAutopilot]:
    """The autopilot class for a firmware personality; ArduPilot Rover is the default."""
    if firmware == "px4":
        from sim.px4_rover import Px4RoverAutopilot

        return Px4RoverAutopilot
    if firmware != "ardupilot":
        raise ValueError(f"--firmware '{firmware}': expected one of {', '.join(FIRMWARES)}")
    return RoverAutopilot


def autopilot_for(run: SimRun) -> tuple[RoverAutopilot, int]:
    """The autopilot over the world and scenario ``run`` asks for, and the campaign seed they are drawn
    with: the same world, initial set and world randomness as the campaign's encounter of that set.
    Raises ConfigError / ValueError on bad input."""
    world = load_world(run.config_path, run.mode)
    seed = next(s for s in (run.seed, world.campaign_seed, DEFAULT_SEED) if s is not None)
    if run.scenario_path is not None:
        scenario = load_scenario(run.scenario_path)
        drones, starts = len(world.config.drone_configs()), len(scenario.drone_starts())
        if starts != drones:  # World.initial would silently serve only the drones both name
            raise ConfigError(str(run.scenario_path), "other_drones",
                              f"places {starts} drone(s), but the world has {drones}")
    else:
        scenario = generate(seed, run.set_index, world.config)
    rng = np.random.default_rng(encounter_seed(seed, scenario.index, WORLD_KEY))
    options = replace(run.options, home=run.home, autostart=run.autostart)
    return autopilot_class(run.firmware)(World(world.config), scenario, rng, options), seed


def build(run: SimRun) -> tuple[RoverAutopilot, SimEndpoint, int]:
    """The autopilot, the endpoint serving it, and the campaign seed. Raises ConfigError / ValueError on bad input."""
    specs: list[EndpointSpec] = [parse_endpoint(text) for text in run.listen]
    autopilot, seed = autopilot_for(run)
    key = signing_key(run.signing_key) if run.signing_key else None
    endpoint = SimEndpoint(autopilot, specs, run.speed, key, run.faults, run.fault_seed, run.fault_direction, run.once,
                            run.linger_s)
    return autopilot, endpoint, seed


def serve(run: SimRun, out=sys.stdout, log=sys.stderr) -> dict | None:
    autopilot, endpoint, seed = build(run)
    endpoint.log = log

    def report(outcome: dict | None) -> None:
        # Printed the moment the encounter ends (before --linger), so a supervisor can act on it.
        line = dict(outcome) if outcome is not None else {"outcome": None, "reason": "stopped before the end"}
        line["seed"], line["set"] = seed, autopilot.scenario.index
        line["counters"] = autopilot.counters.as_dict()
        print(json.dumps(line, sort_keys=True), file=out, flush=True)

    if run.once:
        endpoint.on_outcome = report
    outcome = run_endpoint(endpoint)
    stats = endpoint.stats
    print(f"guardian sim: {stats.sim_s:.1f} s simulated in {stats.wall_s:.1f} s wall "
          f"({realtime_factor(stats):.1f}x), {stats.sent} messages sent, {stats.received} received",
          file=log, flush=True)
    if run.once and outcome is None:
        report(None)
    return outcome


__all__ = ["ConfigError", "DEFAULT_LISTEN", "DEFAULT_SEED", "SimRun", "SimWorld", "autopilot_for", "build",
           "load_scenario", "load_world", "parse_home", "serve"]
