"""The guardian against the bundled simulator's autopilot, joined by MAVLink bytes in memory."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import SigningConfig
from guardian.mavlink.profiles.ardupilot_rover import RoverMode
from sim.campaign import load_campaign, run_encounter

from .guardian_sim_pair import GuardianSimPair
from .test_campaign import PAPER

CAMPAIGN = load_campaign(PAPER)
# The tests that follow one scripted encounter (set 10: A runs protean once, then delivers) play it in
# the paper's world as first modelled, where they were written; the calibrated one moves that set.
FIRST_MODEL = load_campaign(PAPER.parent / "efficacy/paper.toml")


def encounter(configuration, mode, set_index, campaign=CAMPAIGN):
    pair = GuardianSimPair.for_set(campaign.guardian_for(configuration), campaign.world_for(mode), set_index)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    return pair, pair.run_encounter()


def mode_changes(pair):
    modes = pair.modes_seen
    return [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]


def test_protean_takes_guided_then_hands_back_to_auto_and_the_rover_delivers():
    pair, end = encounter("A", "persistent", 10, FIRST_MODEL)
    assert end["outcome"] == "goal"
    behaviours = [(str(c.current), round(c.t, 1)) for c in pair.service.core.trigger.changes]
    assert [b for b, _ in behaviours] == ["protean", "goal"]
    assert mode_changes(pair) == [RoverMode.HOLD, RoverMode.AUTO, RoverMode.GUIDED, RoverMode.AUTO]
    acks = [(r.command, r.ack) for r in pair.service.commander.records if r.ack is not None]
    assert acks[0] == ("DO_SET_MODE GUIDED", "ACCEPTED")
    assert ("DO_SET_MODE AUTO", "ACCEPTED") in acks
    assert all(ack == "ACCEPTED" for _, ack in acks)
    targets = [m for m in pair.guardian_sent if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    assert len(targets) >= 2  # protean sub-goals move


@pytest.mark.parametrize("configuration, mode, at_least", [("A", "persistent", 17), ("B", "persistent", 17),
                                                           ("C", "persistent", 20), ("B", "cautious", 19)])
def test_outcomes_match_the_in_process_campaign_over_twenty_sets(configuration, mode, at_least):
    # Tolerance: the MAVLink path adds telemetry rates, ACK round trips and degE7 rounding, which
    # move a few close calls; C has no commands, so it must match exactly.
    agree = 0
    for set_index in range(20):
        _, end = encounter(configuration, mode, set_index)
        agree += end["outcome"] == run_encounter(CAMPAIGN, set_index, mode, configuration).outcome
    assert agree >= at_least


def test_a_person_changing_the_mode_is_left_alone():
    pair = GuardianSimPair.for_set(FIRST_MODEL.guardian_for("A"), FIRST_MODEL.world_for("persistent"), 10)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    while pair.service.commander.owned_mode != RoverMode.GUIDED:
        assert pair.now < 60
        pair.step()
    assert pair.operator_command(mavlink.MAV_CMD_DO_SET_MODE, 1, RoverMode.HOLD) == mavlink.MAV_RESULT_ACCEPTED
    sent_before = len(pair.guardian_sent)
    for _ in range(int(15 / 0.02)):
        pair.step()
    later = [m for m in pair.guardian_sent[sent_before:] if m.get_type() == "COMMAND_LONG"
             and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert later == []  # neither GUIDED again nor the hand-back to AUTO
    assert pair.autopilot.mode == RoverMode.HOLD
    texts = [r["text"] for r in pair.service.take_records() if r.get("kind") == "status"]
    assert any("someone else" in t for t in texts)


KEY = bytes(range(32))


def test_signed_link_works_and_an_unsigned_spoof_is_refused_by_the_sim_and_flagged_by_the_guardian():
    signed = FIRST_MODEL.guardian_for("A").model_copy(update={"daemon": FIRST_MODEL.guardian.daemon.model_copy(
        update={"signing": SigningConfig(key_hex=KEY.hex(), require_signed_telemetry=True)})})
    pair = GuardianSimPair.for_set(signed, FIRST_MODEL.world_for("persistent"), 10, key=KEY)
    pair.run_until_mission_loaded()  # the whole mission protocol ran signed, both ways
    pair.start_delivery()
    spoofer = mavlink.MAVLink(None, srcSystem=254, srcComponent=1)
    assert pair.operator_command(mavlink.MAV_CMD_DO_SET_MODE, 1, RoverMode.MANUAL, sender=spoofer) is None
    assert pair.autopilot.mode == RoverMode.AUTO and pair.autopilot.counters.unsigned_rejected == 1
    pair.step()
    assert pair.service.counters["autopilot_signing_rejections"] == 1
    texts = [r["text"] for r in pair.service.take_records() if r.get("kind") == "status"]
    assert any("refused unsigned commands" in t for t in texts)
    assert pair.run_encounter()["outcome"] == "goal"
    assert pair.service.counters["unsigned_or_badly_signed"] == 0


def test_guardian_requiring_signatures_ignores_an_unsigned_autopilot():
    signed = CAMPAIGN.guardian_for("A").model_copy(update={"daemon": CAMPAIGN.guardian.daemon.model_copy(
        update={"signing": SigningConfig(key_hex=KEY.hex(), require_signed_telemetry=True)})})
    pair = GuardianSimPair.for_set(signed, CAMPAIGN.world_for("persistent"), 10)  # the sim does not sign
    for _ in range(100):
        pair.step()
    assert pair.service.core.own is None and pair.service.started_at is None
    assert pair.service.counters["unsigned_or_badly_signed"] > 50


def test_obstacle_sensor_detections_alone_are_tracked_and_acted_on():
    """No drone position on the link: only the rover's OBSTACLE_DISTANCE_3D, anonymous, to be associated."""
    tracked = CAMPAIGN.guardian_for("A").model_copy(update={"tracking": CAMPAIGN.guardian_for("A").tracking.model_copy(
        update={"enabled": True})})
    pair = GuardianSimPair.for_set(tracked, CAMPAIGN.world_for("persistent"), 10, drone_position=False, obstacle=True)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    end = pair.run_encounter()
    core = pair.service.core
    assert core.threats.events["confirmed"] >= 1
    assert all(tid.startswith("track:") for tid in core.threats.tracks)
    assert [str(c.current) for c in core.trigger.changes][0] in ("flee", "protean")
    assert end["outcome"] in ("goal", "captured")


def test_evade_over_mavlink_ends_as_the_in_process_campaign_does():
    # guardian's own preset (evade, tracks, the closing factor) in the efficacy suite's fast world:
    # the daemon against the simulator's autopilot, in memory, on sets where doing nothing is caught.
    fast = load_campaign("config/campaigns/efficacy/fast.toml")
    agree, sets = 0, (9, 23, 35)
    for set_index in sets:
        pair = GuardianSimPair.for_set(fast.guardian_for("preset"), fast.world_for("persistent"), set_index,
                                       seed=fast.seed)
        pair.run_until_mission_loaded()
        pair.start_delivery()
        end = pair.run_encounter()
        assert run_encounter(fast, set_index, "persistent", "C").outcome == "captured"
        behaviours = {str(c.current) for c in pair.service.core.trigger.changes}
        assert "evade" in behaviours
        agree += end["outcome"] == run_encounter(fast, set_index, "persistent", "preset").outcome == "goal"
    assert agree == len(sets)
