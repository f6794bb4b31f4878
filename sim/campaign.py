"""The paper's experiment as a plain loop: seeded world + GuardianCore, in worker processes.

This module and the simulator's MAVLink endpoint are the only places where
``sim`` and ``guardian`` meet. Results are ordered by (set, mode,
configuration) whatever the number of workers, and every encounter is a pure
function of (campaign seed, set index, mode, configuration).
"""

from __future__ import annotations

import importlib
import math
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import closing
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from guardian.config import (
    CONFIGURATIONS,
    GUARDIAN_SECTIONS,
    PRESET_CONFIGURATION,
    ConfigError,
    GuardianConfig,
    deep_merge,
    read_toml,
    split_sections,
    validate,
)
from guardian.core import GuardianCore
from guardian.events import (
    Event, GoTo, Hold, Intent, MissionGoal, OwnState, Refuges, ReleaseParcel, ResumeTask, ThreatDetection,
    ThreatPosition,
)
from guardian.trigger import DONE
from sim import oracle
from sim.config import Frozen, WorldConfig
from sim.lockstep import Guarded, parted, shares_core
from sim.metrics import EncounterResult
from sim.scenarios import GUARDIAN_KEY, WORLD_KEY, encounter_seed, generate
from sim.vehicles import RoverControl
from sim.world import Observation, World

Mode = Literal["persistent", "cautious"]
THREAT_ID = "drone"


class CampaignSection(Frozen):
    preset: str | None = None  # a preset file, relative to the campaign file
    guardian_preset: str | None = None  # take the guardian's sections from this preset instead (world from preset)
    seed: int = Field(2017, ge=0)
    sets: int = Field(150, ge=1, le=1_000_000)
    modes: tuple[Mode, ...] = ("persistent", "cautious")
    configurations: tuple[str, ...] = ("A", "B", "C")
    # Named overrides of the guardian's sections or of [world], each run as a campaign of its own
    # on the same seeds (e.g. raw readings vs tracks); empty: one campaign.
    variants: dict[str, dict[str, Any]] = {}
    # Configurations of their own beyond A, B, C: name -> a preset file (relative to the campaign file),
    # or a table {file = "...", <guardian sections>...} overriding that preset. Each runs its preset's own
    # trigger.enabled, with this campaign file's guardian sections applied over it (e.g. [tracking]).
    presets: dict[str, str | dict[str, Any]] = {}


@dataclass(frozen=True)
class Campaign:
    """Everything an encounter needs; picklable, so workers receive it once."""

    seed: int
    sets: int
    modes: tuple[str, ...]
    configurations: tuple[str, ...]
    guardian: GuardianConfig
    world: WorldConfig
    source: str = "<inline>"
    variant: str | None = None  # its name among the file's [campaign.variants], if any
    presets: tuple[tuple[str, GuardianConfig], ...] = ()  # configurations from [campaign.presets]

    def guardian_for(self, configuration: str) -> GuardianConfig:
        for name, guardian in self.presets:
            if name == configuration:
                return guardian
        return self.guardian.with_configuration(configuration)

    def world_for(self, mode: str) -> WorldConfig:
        return self.world.model_copy(update={"mode": mode})


def load_campaign(
    path: str | Path, sets: int | None = None, variant: str | None = None, seed: int | None = None
) -> Campaign:
    """A campaign file: a ``[campaign]`` table, a preset it names, and overrides of either's sections.

    ``variant`` applies that entry of ``[campaign.variants]`` over the rest;
    ``sets`` and ``seed`` override the file's.
    """
    section, data, presets, source = _read_campaign(path, seed)
    return _build(section, data, presets, source, sets, variant)


def load_campaigns(path: str | Path, sets: int | None = None, seed: int | None = None) -> list[Campaign]:
    """One campaign per variant the file names, in its order; the file's one campaign if it names none."""
    section, data, presets, source = _read_campaign(path, seed)
    return [_build(section, data, presets, source, sets, name) for name in (section.variants or [None])]


def _read_campaign(path: str | Path, seed: int | None = None) -> tuple[CampaignSection, dict, dict, str]:
    """The [campaign] table, the merged sections, the campaign file's own guardian sections, and a source label."""
    source = str(path)
    data = read_toml(path)
    section = data.pop("campaign", {})
    if seed is not None:
        section = {**section, "seed": seed}
    campaign = validate(CampaignSection, section, source, "campaign")
    base: dict = {}
    if campaign.preset is not None:
        preset_path = Path(path).parent / campaign.preset
        base = read_toml(preset_path)
        source = f"{source} (preset {preset_path})"
    if campaign.guardian_preset is not None:
        guardian_path = Path(path).parent / campaign.guardian_preset
        ours, _ = split_sections(read_toml(guardian_path), str(guardian_path), frozenset({"world"}))
        base = {key: value for key, value in base.items() if key not in GUARDIAN_SECTIONS} | ours
        source = f"{source} (guardian {guardian_path})"
    own = {key: value for key, value in data.items() if key in GUARDIAN_SECTIONS}
    data = deep_merge(base, data)
    for name in campaign.configurations:
        if name not in CONFIGURATIONS and name != PRESET_CONFIGURATION and name not in campaign.presets:
            raise ConfigError(source, "campaign.configurations",
                              f"unknown configuration '{name}', expected A, B, C, '{PRESET_CONFIGURATION}' "
                              "or a name of [campaign.presets]")
    presets = {name: _preset_sections(Path(path).parent, name, entry, own, source)
               for name, entry in campaign.presets.items()}
    return campaign, data, presets, source


def _preset_sections(folder: Path, name: str, entry: str | dict, own: dict, source: str) -> dict:
    """A [campaign.presets] entry's guardian sections: its file, its overrides, then the campaign's own."""
    overrides: dict = {}
    if isinstance(entry, dict):
        overrides = {key: value for key, value in entry.items() if key != "file"}
        entry = entry.get("file")
        if not isinstance(entry, str):
            raise ConfigError(source, f"campaign.presets.{name}", "a table entry needs file = \"<preset>.toml\"")
    preset_path = folder / entry
    sections, _ = split_sections(read_toml(preset_path), str(preset_path), frozenset({"world"}))
    return deep_merge(deep_merge(sections, overrides), own)


def _build(
    campaign: CampaignSection, data: dict, presets: dict[str, dict], source: str, sets: int | None,
    variant: str | None,
) -> Campaign:
    if variant is not None:
        if variant not in campaign.variants:
            raise ConfigError(source, "campaign.variants", f"no variant '{variant}' (has {sorted(campaign.variants)})")
        data = deep_merge(data, campaign.variants[variant])
        changes = {key: value for key, value in campaign.variants[variant].items() if key in GUARDIAN_SECTIONS}
        presets = {name: deep_merge(sections, changes) for name, sections in presets.items()}
        source = f"{source} [variant {variant}]"
    ours, extra = split_sections(data, source, frozenset({"world"}))
    guardian = validate(GuardianConfig, ours, source)
    world = validate(WorldConfig, extra.get("world", {}), source, "world")
    own_presets = tuple((name, validate(GuardianConfig, sections, f"{source} [campaign.presets.{name}]"))
                        for name, sections in presets.items())
    return Campaign(
        seed=campaign.seed,
        sets=campaign.sets if sets is None else sets,
        modes=campaign.modes,
        configurations=campaign.configurations,
        guardian=guardian,
        world=world,
        source=source,
        variant=variant,
        presets=own_presets,
    )


# ---------------------------------------------------------------- encounter


def control_after(control: RoverControl, intents: list[Intent]) -> RoverControl:
    """The autopilot command the core's intents amount to (what a MAVLink adapter would send)."""
    release = False
    for intent in intents:
        if isinstance(intent, ResumeTask):
            control = RoverControl("auto")
        elif isinstance(intent, GoTo):
            control = RoverControl("guided", intent.target, intent.speed_mps)
        elif isinstance(intent, Hold):
            control = RoverControl("hold")
        elif isinstance(intent, ReleaseParcel):
            release = True  # the gripper acts whatever navigation comes with it (autotomy, then flee)
    if release:
        control = RoverControl(control.mode, control.target, control.speed_mps, release_parcel=True)
    return control


def threat_id(drone_index: int) -> str:
    """What an identified reading names drone k by: "drone", then "drone2", "drone3", ..."""
    return THREAT_ID if drone_index == 0 else f"{THREAT_ID}{drone_index + 1}"


def telemetry(observation: Observation) -> list[Event]:
    """One telemetry cycle as guardian's events: the readings that arrived, then own state (which
    triggers the decision).

    An identified reading names the drone; an anonymous one arrives as an
    offset from where the rover was when it was taken, as an obstacle sensor
    reports it (OBSTACLE_DISTANCE_3D in MAV_FRAME_LOCAL_OFFSET_NED).
    """
    events: list[Event] = []
    for reading in observation.readings:
        if reading.identified:
            events.append(ThreatPosition(reading.t, threat_id(reading.target), reading.position, reading.source))
        else:
            offset = tuple(p - r for p, r in zip(reading.position, reading.rover))
            events.append(ThreatDetection(reading.t, offset, "local_offset_ned", reading.source))
    events.append(OwnState(
        observation.t, observation.rover_position, observation.rover_velocity, observation.rover_heading_rad,
        observation.battery_pct,
    ))
    return events


def feed(core: GuardianCore, observation: Observation, events: list[Event] | None = None) -> list[Intent]:
    """One telemetry cycle into ``core``: the intents of its decision. ``events``: telemetry(observation),
    built once when several cores are fed the same cycle (events are values, so they can be shared)."""
    t = observation.t
    if events is None:
        events = telemetry(observation)
    for event in events[:-1]:
        core.handle(event, t)
    return core.handle(events[-1], t)


def run_encounter(
    campaign: Campaign, set_index: int, mode: str, configuration: str, trace: list[dict] | None = None,
    escapable: bool | None = None,
) -> EncounterResult:
    """One encounter to its end. With ``trace``, appends decision-log records (with ground truth) to it.

    ``escapable`` is the oracle's verdict for the set and mode, carried into the result.
    """
    return run_encounters(campaign, set_index, mode, (configuration,), None if trace is None else [trace],
                          escapable)[0]


def run_encounters(
    campaign: Campaign, set_index: int, mode: str, configurations: tuple[str, ...] | list[str],
    traces: list[list[dict]] | None = None, escapable: bool | None = None,
) -> list[EncounterResult]:
    """Several configurations on one initial set and mode, each to its end, in the order given; with
    ``traces``, one decision log per configuration.

    They run in lockstep, sharing the world while their controls agree and (without traces) one core
    among guardians that differ only in their triggers, while the triggers agree (sim/lockstep.py).
    Each result is the one its configuration gives alone.
    """
    world_config = campaign.world_for(mode)
    world = World(world_config)
    scenario = generate(campaign.seed, set_index, world_config)
    world_rng = np.random.default_rng(encounter_seed(campaign.seed, set_index, WORLD_KEY))
    start: list[Event] = [MissionGoal(0.0, scenario.goal), Refuges(0.0, (scenario.refuge,))]

    def new_core(guardian: GuardianConfig) -> GuardianCore:
        core_rng = np.random.default_rng(encounter_seed(campaign.seed, set_index, GUARDIAN_KEY))
        return GuardianCore(guardian, core_rng, start_t=0.0)

    guarded: list[Guarded] = []
    for k, configuration in enumerate(configurations):
        trace = None if traces is None else traces[k]
        guardian = campaign.guardian_for(configuration)
        # With no response enabled the core only ever resumes the task the rover is already on, so the
        # control never changes: without a trace to write, the encounter is the world alone (C runs 2x faster).
        g = Guarded(configuration, guardian, trace is None and not guardian.trigger.enabled, trace)
        leader = None if trace is not None or g.passive else next(
            (o for o in guarded if o.leader is None and o.trace is None and not o.passive
             and shares_core(o.guardian, guardian)), None)
        if leader is not None:
            g.follow(leader)
        else:
            g.core = new_core(guardian)
            g.trigger = g.core.trigger
            g.log.append((start, 0.0))
            for event in start:
                g.core.handle(event, 0.0)
            if trace is not None:
                trace.append(encounter_header(campaign, scenario, mode, configuration))
        guarded.append(g)
    results: list[EncounterResult | None] = [None] * len(guarded)
    state, observation = world.initial(scenario, world_rng)
    worlds = [(state, observation, world_rng, guarded)]  # each shared by the configurations listed with it
    while worlds:
        going_on = []
        for state, observation, rng, sharing in worlds:
            events = None  # built once, for the first core that decides
            for g in sharing:
                if g.leader is None and not g.passive:  # a passive one's control never changes
                    if events is None:
                        events = telemetry(observation)
                    _decide(g, state, observation, events, new_core)
            for part_rng, part in parted(sharing, rng):
                if all(g.passive for g in part):  # nobody will read what the rover is told: the state alone
                    new_state, new_observation = world.advance(state, part[0].control, part_rng), None
                else:
                    step = world.step(state, part[0].control, part_rng)
                    new_state, new_observation = step.state, step.observation
                for g in part:
                    if g.control.release_parcel:
                        g.control = RoverControl(g.control.mode, g.control.target, g.control.speed_mps)
                if new_state.outcome is None:  # neither terminated (goal, captured) nor truncated (time limit)
                    going_on.append((new_state, new_observation, part_rng, part))
                    continue
                end = new_state
                for g in part:
                    if g.leader is None:
                        g.core.end(end.t)  # a leader's trigger ends its followers' too
                    if g.trace is not None:
                        g.trace.append(g.core.record(end.t, []) | {"truth": truth(end)})
                        g.trace.append({"kind": "outcome", "t": end.t, "outcome": end.outcome,
                                        "final_distance_m": final_distance(end)})
                for g in part:
                    results[guarded.index(g)] = encounter_result(
                        set_index, mode, g.configuration, end, g.trigger, escapable)
        worlds = going_on
    return results


def _decide(g: Guarded, state, observation: Observation, events: list[Event] | None, new_core) -> None:
    """``g``'s core takes one telemetry cycle; its control, and its followers', follow the intents. A
    follower whose trigger left the leader's gets a core of its own, whose last decision it takes instead."""
    intents = feed(g.core, observation, events)
    g.control = control_after(g.control, intents)
    if g.trace is not None:
        g.trace.append(g.core.record(observation.t, intents) | {"truth": truth(state)})
    if not g.followers:
        return
    g.log.append((events, observation.t))
    for follower in list(g.followers):
        own = intents if follower.still_follows() else follower.part(new_core)
        follower.control = control_after(follower.control, own)


def final_distance(state) -> float:
    """d(t) at the end to the nearest drone, 3D (paper eq. 3)."""
    rover = state.rover
    return min(math.sqrt((rover.n - d.n) ** 2 + (rover.e - d.e) ** 2 + d.altitude**2) for d in state.drones)


def encounter_result(
    set_index: int, mode: str, configuration: str, state, trigger, escapable: bool | None, started_s: float = 0.0,
) -> EncounterResult:
    """The row of one ended encounter: its world's end ``state`` and the guardian's ``trigger``.

    ``started_s``: when the encounter began on the trigger's clock (over the bytes, guardian's clock
    starts at its boot, before the delivery); trigger times are reported on the encounter's clock.
    """
    rover = state.rover
    triggered = trigger.triggered().items()
    return EncounterResult(
        set_index=set_index,
        mode=mode,
        configuration=configuration,
        outcome=state.outcome or "timeout",
        end_time_s=round(state.t, 6),
        final_distance_m=final_distance(state),
        min_distance_m=state.min_distance_m,
        triggered={str(b): max(0.0, t - started_s) for b, t in triggered},
        # the last change is the encounter's end (to DONE), not a decision
        behaviour_changes=sum(1 for change in trigger.changes if change.current is not DONE),
        parcel_released=not rover.has_parcel,
        parcel_taken=state.parcel_taken,
        escapable=escapable,
    )


def run_set(campaign: Campaign, set_index: int, mode: str) -> list[EncounterResult]:
    """Every configuration on one initial set and mode, with the escape oracle run once for them all."""
    world_config = campaign.world_for(mode)
    verdict = oracle.escapable(world_config, campaign.seed, generate(campaign.seed, set_index, world_config))
    return run_encounters(campaign, set_index, mode, campaign.configurations, escapable=verdict)


def encounter_header(campaign: Campaign, scenario, mode: str, configuration: str) -> dict:
    return {
        "kind": "encounter",
        "t": 0.0,
        "seed": campaign.seed,
        "set": scenario.index,
        "mode": mode,
        "configuration": configuration,
        "goal": list(scenario.goal),
        "refuges": [list(scenario.refuge)],
        "home": list(scenario.rover),
        "thresholds": campaign.guardian_for(configuration).trigger.thresholds.model_dump(),
        "enabled": [str(b) for b in campaign.guardian_for(configuration).trigger.enabled],
    }


def truth(state) -> dict:
    """Where the vehicles really are (a trace's ground truth, beside what the guardian believed)."""
    rover, drone = state.rover, state.drone
    out = {"rover": [rover.n, rover.e, 0.0], "drone": [drone.n, drone.e, -drone.altitude], "parcel": state.parcel}
    if len(state.drones) > 1:
        out["drones"] = [[d.n, d.e, -d.altitude] for d in state.drones]
    return out


def write_trace(records: list[dict], path: Path) -> None:
    from guardian.logs.decisions import DecisionLog

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    log = DecisionLog.open(path)
    for record in records:
        log.write(record)
    log.close()


# ------------------------------------------------------------------ running

_WORKER_ARGS: tuple | None = None  # per worker process: what map_sets gave every call


def _init_worker(*args: Any) -> None:
    global _WORKER_ARGS
    _WORKER_ARGS = args


def _run_in_worker(run: Callable[..., Any], spec: tuple[int, str]) -> Any:
    assert _WORKER_ARGS is not None
    return run(*_WORKER_ARGS, *spec)


def map_sets(run: Callable[..., Any], args: tuple, todo: list[tuple[int, str]], workers: int) -> Iterator[Any]:
    """``run(*args, set_index, mode)`` for each (set, mode) of ``todo``, in that order: in this process for
    one worker, else in a process pool whose workers get ``args`` once (a campaign pickles to kilobytes, a
    spec to bytes). ``run`` is a module-level function, so that it pickles; the pool is shut down however
    the caller stops (close the iterator, e.g. with contextlib.closing)."""
    if workers <= 1:
        for spec in todo:
            yield run(*args, *spec)
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=args)
    try:
        yield from pool.map(partial(_run_in_worker, run), todo, chunksize=max(1, len(todo) // (workers * 8)))
    finally:
        pool.shutdown(cancel_futures=True)


def specs(campaign: Campaign) -> list[tuple[int, str, str]]:
    return [(k, mode, config) for k in range(campaign.sets) for mode in campaign.modes for config in campaign.configurations]


def set_specs(campaign: Campaign) -> list[tuple[int, str]]:
    """The units of work: one per initial set and mode (the oracle runs once for all its configurations)."""
    return [(k, mode) for k in range(campaign.sets) for mode in campaign.modes]


def run_campaign(campaign: Campaign, workers: int = 1, progress=None) -> tuple[list[EncounterResult], float]:
    """All encounters, in spec order, and the wall time they took. ``progress(n)`` is called as n encounters finish."""
    todo = set_specs(campaign)
    started = time.perf_counter()
    results: list[EncounterResult] = []
    if workers > 1 and (campaign.guardian.tracking.enabled or any(g.tracking.enabled for _, g in campaign.presets)):
        # Loaded here, forked workers start with it (filterpy and scipy: ~0.7 s each, per campaign).
        importlib.import_module("guardian.tracking.tracker")
    with closing(map_sets(run_set, (campaign,), todo, workers)) as batches:
        for batch in batches:
            results.extend(batch)
            if progress:
                progress(len(batch))
    return results, time.perf_counter() - started


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)))
