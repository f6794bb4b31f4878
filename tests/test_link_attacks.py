"""Attacks on the link layer, each against guardian and the simulator's autopilot joined in memory, on an encounter
guardian's response saves (set 10, persistent drone, configuration A): the outcome, the behaviours and what guardian
believes of its autopilot stay as without the attack (issue 12, items 1, 3 and 6)."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import SigningConfig
from guardian.mavlink.signing import MAX_TIMESTAMP
from sim.campaign import load_campaign

from .guardian_sim_pair import GuardianSimPair
from .signing_helpers import KEY, WRONG_KEY, heartbeat, poison, sign, signed
from .test_campaign import PAPER

# Set 10 in the paper's world as first modelled (the efficacy suite's), where configuration A saves the
# rover; the calibrated paper world (config/paper-2017.toml) moves that set and A is caught there.
CAMPAIGN = load_campaign(PAPER.parent / "efficacy/paper.toml")
SET = 10


def config(signing: bool):
    guardian = CAMPAIGN.guardian_for("A")
    if not signing:
        return guardian
    return guardian.model_copy(update={"daemon": guardian.daemon.model_copy(update={"signing": SigningConfig(
        key_hex=KEY.hex(), require_signed_telemetry=True)})})


def pair_for(signing: bool) -> GuardianSimPair:
    return GuardianSimPair.for_set(config(signing), CAMPAIGN.world_for("persistent"), SET, key=KEY if signing else None)


def play(signing: bool, attack=None, every_s: float = 0.5) -> dict:
    """The encounter, with ``attack(pair)`` run once the delivery starts and every ``every_s`` after."""
    pair = pair_for(signing)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    next_attack = pair.now
    while pair.autopilot.world_state is None or pair.autopilot.world_state.outcome is None:
        assert pair.now < 200, "the encounter did not end"
        if attack is not None and pair.now >= next_attack:
            attack(pair)
            next_attack = pair.now + every_s
        pair.step()
    records = pair.service.take_records()
    return {
        "pair": pair,
        "outcome": pair.autopilot.world_state.outcome,
        "behaviours": [(str(c.current), round(c.t, 2)) for c in pair.service.core.trigger.changes],
        "degraded": [r for r in records if r.get("kind") == "degraded"],
        "texts": [r["text"] for r in records if r.get("kind") == "status"],
        "autopilot": pair.service.autopilot_status,
    }


@pytest.fixture(scope="module")
def unattacked():
    return {signing: play(signing) for signing in (False, True)}


def assert_as_without(attacked: dict, clean: dict) -> None:
    assert attacked["outcome"] == clean["outcome"] == "goal"
    assert attacked["behaviours"] == clean["behaviours"]
    assert attacked["degraded"] == [] and not any("someone else" in t for t in attacked["texts"])
    assert attacked["autopilot"] == clean["autopilot"]


def test_one_badly_signed_packet_with_the_largest_timestamp_does_not_switch_signing_off(unattacked):
    """pymavlink would keep 2**48 - 1 as the autopilot's stream timestamp and refuse every genuine packet after it:
    guardian degraded, held the rover in front of the drone, and it was captured."""
    attacked = play(True, lambda pair: pair.service.receive(poison(1, 1, 0), pair.now), every_s=1000)
    assert_as_without(attacked, unattacked[True])
    service = attacked["pair"].service
    assert service.links["autopilot"].refused["bad_signature"] == 1
    assert service.signing.streams[(1, 1, 0)] < MAX_TIMESTAMP


def test_a_signed_heartbeat_replayed_from_the_autopilots_other_link_id_is_refused(unattacked):
    """The autopilot signs its radio port with link id 1; what it said there a moment ago (MANUAL: a person took
    over) is replayed to guardian's port, less than the specification's minute old."""
    def replay(pair):
        newest = pair.service.signing.local_timestamp
        pair.service.receive(signed(heartbeat(mode=0), link_id=1, timestamp=newest - 100), pair.now)

    attacked = play(True, replay)
    assert_as_without(attacked, unattacked[True])
    assert attacked["pair"].service.links["autopilot"].refused["wrong_link_id"] > 10


def test_a_stream_table_flood_adds_nothing_forged_and_stops_a_key_holder_at_the_cap(unattacked):
    template = bytes(heartbeat().pack(mavlink.MAVLink(None, 1, 1)))
    flood = iter(range(10**9))
    forged = []

    def attack(pair):
        newest = pair.service.signing.local_timestamp
        for _ in range(500):  # forged: a stream each, the largest timestamp there is
            k = next(flood)
            forged.append(k)
            pair.service.receive(sign(template, k % 250 + 2, k // 250 % 255 + 1, k % 256, MAX_TIMESTAMP, WRONG_KEY),
                                 pair.now, datagram=True)
        for k in range(20):  # a key holder opening stream after stream (ground stations 100..)
            pair.service.receive(sign(template, 100 + k, next(flood) % 255 + 1, 7, newest + k, KEY), pair.now,
                                 datagram=True)

    attacked = play(True, attack, every_s=2.0)
    assert_as_without(attacked, unattacked[True])
    service = attacked["pair"].service
    assert len(service.signing.streams) == service.config.daemon.signing.max_streams
    assert service.signing.refused["bad_signature"] == len(forged) >= 5_000
    assert sum("signing stream table full" in t for t in attacked["texts"]) == 1  # said once
    assert len([t for t in attacked["texts"] if "refused bad_signature" in t]) < 20  # not once a packet


def test_the_threats_link_claiming_the_autopilots_identity_changes_nothing(unattacked):
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def attack(pair):
        for message in (heartbeat(mode=0), heartbeat(mode=11)):  # MANUAL (stand back), RTL (the hand-back mode)
            pair.service.receive(bytes(message.pack(autopilot)), pair.now, link="threats", datagram=True)

    attacked = play(False, attack)
    assert_as_without(attacked, unattacked[False])
    assert attacked["pair"].service.links["threats"].refused["claims_own_system"] > 50


def test_threat_datagrams_between_the_reads_of_a_stream_destroy_no_autopilot_packet(unattacked):
    """The autopilot's bytes as a serial port delivers them, 17 at a time, with a threat receiver's datagram after
    each read (one framer for every link lost 12 % of own positions at 50 datagrams/s)."""
    pair = pair_for(False)
    service, receive = pair.service, pair.service.receive
    receiver = mavlink.MAVLink(None, srcSystem=9, srcComponent=156)
    pending, positions_sent = bytearray(), [0]

    def chunked(data, now, link="autopilot", datagram=False):
        if link != "autopilot":
            return receive(data, now, link, datagram)
        if data[0] == 0xFD and data[7] == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT and data[5] == 1:
            positions_sent[0] += 1
        pending.extend(data)
        while len(pending) >= 17:
            receive(bytes(pending[:17]), now)
            del pending[:17]
            receive(bytes(heartbeat().pack(receiver)), now, link="threats", datagram=True)
        return []

    service.receive = chunked
    pair.run_until_mission_loaded()
    pair.start_delivery()
    end = pair.run_encounter()
    receive(bytes(pending), pair.now)
    assert end["outcome"] == unattacked[False]["outcome"] == "goal"
    assert service.counters["bad_data"] == 0 and service.counters["refused_by_link_role"] == 0
    assert service.counters["own_states"] == positions_sent[0]  # every one of them
    assert service.links["threats"].received > 1000
