"""A campaign through the real bytes: every encounter is GuardianService against the simulator's autopilot.

Where sim/campaign.py feeds the sans-I/O core the world's observations
directly, here each encounter runs the whole daemon protocol object
(sim/guardian_pair.py): telemetry encoded as MAVLink, streams requested, the
mission and rally points downloaded, modes and targets commanded and
confirmed, over an in-memory link that can lose, delay, duplicate, reorder
and corrupt packets (sim/faults.py). No sockets and no clock: an encounter is
a pure function of (campaign seed, set, mode, configuration, faults), so the
same seed gives the same CSV, and the results are the in-process campaign's
EncounterResult, written by the same writers (encounters.csv, summary.json).

What the bytes add, on a clean link, is what the closing note of
bench/link.py counts: positions quantised to degE7 and millimetres, telemetry
at its stream rates rather than every world step, and commands that take a
round trip (and are re-sent until confirmed) before the rover obeys.
"""

from __future__ import annotations

import time
from contextlib import closing

import numpy as np

from sim.ardupilot_rover import RoverMode  # the simulator's own copy of the firmware's numbers
from sim import oracle
from sim.campaign import Campaign, encounter_result, map_sets, set_specs
from sim.faults import FaultConfig, FaultCounters
from sim.guardian_pair import GuardianSimPair, PairError
from sim.link import mavlink
from sim.metrics import EncounterResult
from sim.scenarios import GUARDIAN_KEY, encounter_seed, generate

#: encounter_seed's role for the link faults, beside the scenario's, the world's and the guardian's (0, 1, 2).
LINK_KEY = 3
#: How long the operator waits for the guardian to be ready (mission and rally points loaded, home
#: believed, own positions trusted) before starting the delivery anyway: a person does not wait for
#: the companion computer for ever. At 30 % loss home alone can take tens of seconds (it must be
#: reported twice alike, asked for once a second), and a guardian not ready when the rover sets off
#: holds it (daemon.safety.degraded_action) once its own positions are stale.
READY_WAIT_S = 60.0
#: A rover that an unready guardian held before the encounter began (daemon.safety.degraded_action)
#: waits in HOLD; the operator sets AUTO again every so often, as a person at the ground station would.
OPERATOR_RETRY_S, OPERATOR_RETRIES = 5.0, 6
#: Simulated time allowed beyond the world's limit (the wait for the mission, command round trips).
END_MARGIN_S = 10.0


def link_seed(campaign_seed: int, set_index: int) -> np.random.SeedSequence:
    """The faults' seed for one initial set: the same for every mode and configuration played on it
    (common random numbers), independent of the world's and the guardian's generators."""
    return encounter_seed(campaign_seed, set_index, LINK_KEY)


def run_link_encounter(
    campaign: Campaign, set_index: int, mode: str, configuration: str, faults: FaultConfig = FaultConfig(),
    escapable: bool | None = None, counters: FaultCounters | None = None,
) -> EncounterResult:
    """One encounter over the bytes, to its end. ``counters``, if given, adds up the faults met."""
    world_config = campaign.world_for(mode)
    scenario = generate(campaign.seed, set_index, world_config)
    # The core draws from the generator the in-process campaign gives it, so protean flight
    # takes the same turns; only what the link does to the messages differs.
    core_rng = np.random.default_rng(encounter_seed(campaign.seed, set_index, GUARDIAN_KEY))
    pair = GuardianSimPair(campaign.guardian_for(configuration), world_config, scenario, campaign.seed,
                           core_rng=core_rng, faults=faults, fault_seed=link_seed(campaign.seed, set_index))
    while not pair.guardian_ready() and pair.now < READY_WAIT_S:
        pair.step()
    start_encounter(pair)
    pair.run_encounter(limit_s=pair.now + world_config.time_limit_s + END_MARGIN_S)
    if counters is not None:
        for link_faults in pair.faults.values():
            for name, value in link_faults.counters.as_dict().items():
                setattr(counters, name, getattr(counters, name) + value)
    return encounter_result(set_index, mode, configuration, pair.autopilot.world_state, pair.service.core.trigger,
                            escapable, started_s=pair.autopilot.encounter_start or 0.0)


def start_encounter(pair: GuardianSimPair) -> None:
    """Arm and set AUTO, and set AUTO again while the rover is still held before the encounter began."""
    pair.start_delivery()
    for _ in range(OPERATOR_RETRIES):
        deadline = pair.now + OPERATOR_RETRY_S
        while pair.autopilot.phase == "pre" and pair.now < deadline:
            pair.step()
        if pair.autopilot.phase != "pre":
            return
        pair.operator_command(mavlink.MAV_CMD_DO_SET_MODE, 1, RoverMode.AUTO)
    raise PairError(f"the encounter never began: the rover stayed in mode {pair.autopilot.mode} "
                    f"(guardian degraded: {pair.service.degraded})")


def run_link_set(campaign: Campaign, set_index: int, mode: str, faults: FaultConfig = FaultConfig(),
                 counters: FaultCounters | None = None) -> list[EncounterResult]:
    """Every configuration on one initial set and mode, the escape oracle run once for them all."""
    world_config = campaign.world_for(mode)
    verdict = oracle.escapable(world_config, campaign.seed, generate(campaign.seed, set_index, world_config))
    return [run_link_encounter(campaign, set_index, mode, name, faults, verdict, counters)
            for name in campaign.configurations]


def run_link_campaign(
    campaign: Campaign, faults: FaultConfig = FaultConfig(), workers: int = 1, progress=None,
    counters: FaultCounters | None = None,
) -> tuple[list[EncounterResult], float]:
    """All encounters over the bytes, in the in-process campaign's order, and the wall time they took.

    ``progress(n)`` is called as n encounters finish; ``counters`` adds up the faults met.
    """
    todo = set_specs(campaign)
    started = time.perf_counter()
    results: list[EncounterResult] = []
    with closing(map_sets(_run_one, (campaign, faults), todo, workers)) as batches:
        for batch, met in batches:
            results.extend(batch)
            if counters is not None:
                for name, value in met.items():
                    setattr(counters, name, getattr(counters, name) + value)
            if progress:
                progress(len(batch))
    return results, time.perf_counter() - started


def _run_one(campaign: Campaign, faults: FaultConfig, set_index: int, mode: str):
    """One set's encounters over the bytes, and the faults they met (a worker's counters are its own)."""
    counters = FaultCounters()
    return run_link_set(campaign, set_index, mode, faults, counters), counters.as_dict()


__all__ = ["LINK_KEY", "PairError", "link_seed", "run_link_campaign", "run_link_encounter",
           "run_link_set"]
