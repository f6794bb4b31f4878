"""``guardian sim``: build the world, the autopilot and the endpoint from command-line choices, and serve.

A scenario comes from a campaign seed and set index (the same initial set
the campaign would draw) or from a TOML file with the fields of
:class:`sim.scenarios.Scenario`::

    drone = [12.0, -5.0]      # north, east (m) from home
    goal = [3.0, 4.0]         # the delivery location
    refuge = [-6.0, 2.0]      # the hideaway (a rally point)
    # optional: rover = [0, 0], rover_heading_rad, drone_heading_rad, drone_hover_s, first_reading_s, index

The world's parameters come from a preset's ``[world]`` tables (e.g.
``config/paper-2017.toml``), else the defaults.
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
from sim.scenarios import WORLD_KEY, Scenario, encounter_seed, generate
from sim.world import World

DEFAULT_LISTEN = ("tcpin:127.0.0.1:5760", "udpout:127.0.0.1:14550")

Point = tuple[float, float]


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


def load_scenario(path: str | Path) -> Scenario:
    raw = read_toml(path)
    prefix = "scenario" if isinstance(raw.get("scenario"), dict) else ""
    spec = validate(ScenarioFile, raw[prefix] if prefix else raw, str(path), prefix)
    return Scenario(**spec.model_dump())


def load_world(preset: str | Path | None, mode: str | None = None) -> WorldConfig:
    world = WorldConfig()
    if preset is not None:
        _, extra = load_config(preset)
        world = validate(WorldConfig, extra.get("world", {}), str(preset), "world")
    if mode is not None:
        world = world.model_copy(update={"mode": mode})
    return world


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
    seed: int = 2017
    set_index: int = 0
    mode: str | None = None
    speed: float = 1.0
    preset: Path | None = None
    autostart: bool = False
    once: bool = False
    home: Geodetic = SITL_HOME
    signing_key: str | None = None
    faults: FaultConfig = FaultConfig()
    fault_seed: int = 0
    fault_direction: str = "both"
    options: SimOptions = field(default_factory=SimOptions)


def build(run: SimRun) -> tuple[RoverAutopilot, SimEndpoint]:
    """The autopilot over its world, and the endpoint serving it. Raises ConfigError / ValueError on bad input."""
    specs: list[EndpointSpec] = [parse_endpoint(text) for text in run.listen]
    world_config = load_world(run.preset, run.mode)
    if run.scenario_path is not None:
        scenario = load_scenario(run.scenario_path)
    else:
        scenario = generate(run.seed, run.set_index, world_config)
    rng = np.random.default_rng(encounter_seed(run.seed, scenario.index, WORLD_KEY))
    options = replace(run.options, home=run.home, autostart=run.autostart)
    autopilot = RoverAutopilot(World(world_config), scenario, rng, options)
    key = signing_key(run.signing_key) if run.signing_key else None
    endpoint = SimEndpoint(autopilot, specs, run.speed, key, run.faults, run.fault_seed, run.fault_direction, run.once)
    return autopilot, endpoint


def serve(run: SimRun, out=sys.stdout, log=sys.stderr) -> dict | None:
    autopilot, endpoint = build(run)
    endpoint.log = log
    outcome = run_endpoint(endpoint)
    stats = endpoint.stats
    print(f"guardian sim: {stats.sim_s:.1f} s simulated in {stats.wall_s:.1f} s wall "
          f"({realtime_factor(stats):.1f}x), {stats.sent} messages sent, {stats.received} received",
          file=log, flush=True)
    if run.once:
        line = dict(outcome) if outcome is not None else {"outcome": None, "reason": "stopped before the end"}
        line["seed"], line["set"] = run.seed, autopilot.scenario.index
        line["counters"] = autopilot.counters.as_dict()
        print(json.dumps(line, sort_keys=True), file=out, flush=True)
    return outcome


__all__ = ["ConfigError", "DEFAULT_LISTEN", "SimRun", "build", "load_scenario", "load_world", "parse_home", "serve"]
