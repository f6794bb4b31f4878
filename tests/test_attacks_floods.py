"""Attacks on guardian's resources and threat picture (issue 12, items 3 and 5), in memory.

Each test plays the encounter guardian saves (tests/test_attacks_beliefs.py: the efficacy suite's fast
world, set 0) once clean and once with a third party on the link, and checks the outcome and beliefs stay
as without the attack, and that what the attack costs is bounded by counts and sizes (never by time).
"""

from collections import Counter
from functools import cache

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned, mm_from_m

from sim.link import Out

from .guardian_sim_pair import GuardianSimPair
from .test_attacks_beliefs import FAST, SET, beliefs, forged, in_encounter

ADSB_FLAGS = mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_ALTITUDE
RECEIVER = (1, 156)  # an ADS-B receiver on the rover (MAV_COMP_ID_ADSB): reports from it are always taken


def with_link(config, **link):
    daemon = config.daemon
    return config.model_copy(update={"daemon": daemon.model_copy(update={"link": daemon.link.model_copy(update=link)})})


def run(config, each_step=None):
    pair = GuardianSimPair.for_set(config, FAST.world_for("persistent"), SET, seed=FAST.seed)
    pair.each_step = each_step
    pair.run_until_mission_loaded()
    pair.start_delivery()
    end = pair.run_encounter()
    return pair, end


@cache
def clean(configuration="preset", **link):
    pair, end = run(with_link(FAST.guardian_for(configuration), **link))
    return pair, beliefs(pair, end)


def place(pair, north_m, east_m):
    return geodetic_from_ned(north_m, east_m, 0.0, pair.autopilot.home)


def adsb(pair, icao, north_m, east_m, height_m=30.0):
    where = place(pair, north_m, east_m)
    return mavlink.MAVLink_adsb_vehicle_message(
        icao, degE7_from_deg(where.lat_deg), degE7_from_deg(where.lon_deg), 0, mm_from_m(where.alt_m + height_m),
        0, 0, 0, b"FORGED", 14, 1, ADSB_FLAGS, 0)


def drone_position(pair, north_m, east_m, height_m=5.0):
    where = place(pair, north_m, east_m)
    return mavlink.MAVLink_global_position_int_message(
        int(pair.now * 1000), degE7_from_deg(where.lat_deg), degE7_from_deg(where.lon_deg),
        mm_from_m(where.alt_m + height_m), mm_from_m(height_m), 0, 0, 0, 0)


def test_a_flood_of_ten_thousand_forged_threats_is_bounded_and_the_near_drone_still_answered():
    config = FAST.guardian_for("preset")
    cap = config.risk.max_threats
    rng = np.random.default_rng(5)
    sent, largest, collisions, seen = [0], Counter(), Counter(), [0]

    def flood(pair):  # 200 new ADS-B addresses a step (10,000 a second), 200 m to 2 km away, for 1 s
        service = pair.service
        largest["tracks"] = max(largest["tracks"], len(service.core.threats.tracks))
        largest["risk"] = max(largest["risk"], len(service.core.risk.threats))
        collisions[int(pair.now)] += sum(m.get_type() == "COLLISION" for m in pair.guardian_sent[seen[0]:])
        seen[0] = len(pair.guardian_sent)
        if not in_encounter(0.5)(pair) or sent[0] >= 10_000:
            return []
        frames = []
        for _ in range(200):
            distance, bearing = rng.uniform(200.0, 2000.0), rng.uniform(0.0, 2 * np.pi)
            frames.append(forged(adsb(pair, 0x100000 + sent[0], distance * np.cos(bearing),
                                      distance * np.sin(bearing)), *RECEIVER))
            sent[0] += 1
        return frames

    pair, end = run(config, flood)
    assert sent[0] == 10_000
    assert beliefs(pair, end) == clean()[1]  # the outcome, the behaviours, the commands: as without the flood
    # Memory: the tracks and the risk model's threats never exceed the cap; the others were dropped, counted.
    assert largest["tracks"] <= cap and largest["risk"] <= cap
    service = pair.service
    assert service.core.rejected["beyond_max_threats"] > 9_000
    # Per decision, the risk model and the log see at most the cap; COLLISION goes out for the riskiest few.
    records = [r for r in service.records if r.get("kind") == "decision"]
    assert max(len(r["threats"]) for r in records) <= cap
    assert max(collisions.values()) <= config.daemon.link.collision_max_threats / config.daemon.link.collision_period_s
    # The flood was over more than 10 s before the encounter ended: everything it brought has expired.
    assert set(service.core.threats.tracks) == {"mavlink:2"} and set(service.core.risk.threats) <= {"mavlink:2"}


def test_the_decision_log_keeps_its_budget_under_a_flood_of_changes():
    """A forged threat circling the rover, reported every millisecond: each report changes the risk."""
    config = FAST.guardian_for("preset")
    pair = GuardianSimPair.for_set(config, FAST.world_for("persistent"), SET, seed=FAST.seed)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    while not in_encounter(0.5)(pair):
        pair.step()
    flood_start = pair.now
    pair.each_step = lambda pair: [forged(adsb(pair, 0xF00D, 6.0 * np.cos(pair.now), 6.0 * np.sin(pair.now), 3.0),
                                          *RECEIVER)]
    while pair.now < flood_start + 3.0:
        pair.step(0.001)  # 1,000 reports a second, each at its own time
    decisions = [r for r in pair.service.records if r.get("kind") == "decision" and r["t"] >= flood_start]
    per_second = Counter(int(r["t"] - flood_start) for r in decisions)
    budget = config.daemon.decision_log_max_per_s
    assert per_second[1] <= budget + 1 and per_second[2] <= budget + 1  # past the first second's burst: the rate
    held_back = pair.service.counters["decision_records_held_back"]
    assert held_back > 1000 and sum(r.get("unrecorded", 0) for r in decisions) >= held_back - budget
    assert any("unrecorded" in r for r in decisions)  # the record after a gap says how many were held back


def without_tracking(config):
    return config.model_copy(update={"tracking": config.tracking.model_copy(update={"enabled": False})})


@cache
def clean_with(tracking: bool):
    config = FAST.guardian_for("preset")
    pair, end = run(config if tracking else without_tracking(config))
    return pair, beliefs(pair, end)


@pytest.mark.parametrize("tracking", [True, False], ids=["tracking", "latest_readings"])
def test_a_far_forged_report_of_the_known_drone_does_not_hide_it(tracking):
    """Once the drone is known, its own system id placing it 500 m away, ten times a second, each landing just
    ahead of the drone's real report (so it is no duplicate of it): kept as a separate, far threat."""
    config = FAST.guardian_for("preset")
    config = config if tracking else without_tracking(config)
    pair = GuardianSimPair.for_set(config, FAST.world_for("persistent"), SET, seed=FAST.seed)
    advance_to = pair.autopilot.advance_to

    def with_forgery(now):
        outs = []
        for out in advance_to(now):
            if out.src == (2, 1) and out.msg.get_type() == "GLOBAL_POSITION_INT" and (
                    "mavlink:2" in pair.service.core.threat_positions):
                outs.append(Out(drone_position(pair, 500.0, 0.0), (2, 1)))
            outs.append(out)
        return outs

    pair.autopilot.advance_to = with_forgery
    pair.run_until_mission_loaded()
    pair.start_delivery()
    end = pair.run_encounter()
    assert beliefs(pair, end) == clean_with(tracking)[1]  # the outcome and every response as without it
    (contender,) = pair.service.core.threats.contenders["mavlink:2"]  # one far threat, kept apart all along
    assert pair.service.core.threat_positions[contender][0] == pytest.approx(500.0, abs=5.0)


def test_a_statustext_flood_is_said_within_the_budget():
    """1,000 forged autopilot STATUSTEXTs that guardian would each answer with a critical notice."""
    config = FAST.guardian_for("preset")

    sent = [0]

    def flood(pair):  # 20 a step for 50 steps
        if not in_encounter(0.5)(pair) or sent[0] >= 1000:
            return []
        sent[0] += 20
        return [forged(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, b"Signing: rejected", 0, 0))
                for _ in range(20)]

    pair, end = run(config, flood)
    texts = [m.text for m in pair.guardian_sent if m.get_type() == "STATUSTEXT"]
    said = [t for t in texts if "unsigned commands" in t]
    assert pair.service.counters["autopilot_signing_rejections"] == sent[0] == 1000
    assert 1 <= len(said) <= 3 + 2  # the burst, then one per cause period over the encounter's rest
    assert any("held back" in t for t in texts) and pair.service.counters["notices_held_back"] >= 990
    assert beliefs(pair, end) == clean()[1]


def test_a_source_not_on_an_allowlist_is_refused_and_counted():
    link = {"threat_systems": (2,), "threat_icao_addresses": (0xC0FFEE,)}
    config = with_link(FAST.guardian_for("preset"), **link)

    def near_forgeries(pair):  # a near "drone" from an unlisted system and an unlisted ICAO address, at 10 Hz
        if not in_encounter(0.0)(pair) or round(pair.now * 50) % 5:
            return []
        rover = pair.service.core.own.position
        return [forged(drone_position(pair, rover[0] + 3.0, rover[1]), system=9),
                forged(adsb(pair, 0xBADBAD, rover[0] + 3.0, rover[1], 3.0), *RECEIVER),
                forged(adsb(pair, 0xBADBAD, rover[0] + 3.0, rover[1], 3.0), system=9)]

    pair, end = run(config, near_forgeries)
    assert beliefs(pair, end) == clean("preset", **link)[1]
    rejected = pair.service.rejected
    assert rejected["position_from_unknown_system"] > 10 and rejected["adsb_identity_not_listed"] > 10
    assert rejected["threat_report_from_unlisted_system"] == rejected["position_from_unknown_system"]
