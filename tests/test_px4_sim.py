"""The simulator's PX4 rover personality, and guardian's PX4 profile against it over MAVLink in memory.

The PX4 numbers here are written from PX4's source (px4_custom_mode.h, Commander.cpp, navigator_main.cpp), not
taken from guardian or the simulator.
"""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.autopilot import SimOptions
from sim.campaign import run_encounter
from sim.px4_rover import Px4RoverAutopilot
from sim.world import World
from sim.config import WorldConfig

from .guardian_sim_pair import GuardianSimPair
from .mavsim_support import Gcs, distance_to, lat_lon_of, of_type, scenario
# Set 10 in the paper's world as first modelled, where A saves the rover (as tests/test_guardian_with_sim.py plays it).
from .test_guardian_with_sim import FIRST_MODEL as CAMPAIGN
from .test_guardian_with_sim import mode_changes

HOLD, MISSION, RTL, MANUAL = 0x03040000, 0x04040000, 0x05040000, 0x00010000
INT32_MAX = 2**31 - 1
NAN = float("nan")


@pytest.fixture
def gcs():
    ap = Px4RoverAutopilot(World(WorldConfig(time_limit_s=10_000)), scenario(), np.random.default_rng(0), SimOptions())
    return Gcs(ap)


def px4_mode(gcs, main, sub=0, base=1):
    ack, _ = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, base, main, sub)
    return ack.result


def reposition(gcs, north, east, speed=1.0, flags=1, frame=mavlink.MAV_FRAME_GLOBAL_INT):
    x, y = lat_lon_of(gcs.ap, north, east)
    ack, _ = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, (speed, flags, 0.0, NAN), x, y, NAN, frame=frame)
    return ack.result


def heartbeat(gcs):
    return [m for m in of_type(gcs.advance(1.0), "HEARTBEAT") if m.get_srcSystem() == 1][-1]


def test_it_says_px4_rover_and_boots_in_hold(gcs):
    hb = heartbeat(gcs)
    assert (hb.autopilot, hb.type, hb.custom_mode) == (12, 10, HOLD)
    assert hb.base_mode == 1 | 4 | 8 | 16  # custom mode, auto, guided, stabilize; disarmed
    gcs.arm()
    assert heartbeat(gcs).base_mode & 128


def test_do_set_mode_takes_main_and_sub_mode_and_rejects_temporarily(gcs):
    assert px4_mode(gcs, 4, 4) == mavlink.MAV_RESULT_ACCEPTED and heartbeat(gcs).custom_mode == MISSION
    assert px4_mode(gcs, 4, 5) == mavlink.MAV_RESULT_ACCEPTED and heartbeat(gcs).custom_mode == RTL
    assert px4_mode(gcs, 4, 1) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # AUTO READY: never runnable
    # No custom-mode flag: PX4 reads the base mode alone, and base mode 0 names no mode (main/sub are not read).
    assert px4_mode(gcs, 4, 3, base=0) == mavlink.MAV_RESULT_ACCEPTED and heartbeat(gcs).custom_mode == RTL
    assert px4_mode(gcs, 4, 3) == mavlink.MAV_RESULT_ACCEPTED and heartbeat(gcs).custom_mode == HOLD


def test_the_mission_has_no_home_item(gcs):
    items = gcs.ap.missions.items(0)
    assert len(items) == 1 and items[0].seq == 0 and items[0].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def test_a_reposition_drives_there_in_hold_and_an_all_nan_one_stops_it(gcs):
    gcs.arm()
    assert reposition(gcs, 20.0, 0.0, speed=1.0) == mavlink.MAV_RESULT_ACCEPTED
    seen = gcs.advance(3.0)
    assert {m.custom_mode for m in of_type(seen, "HEARTBEAT") if m.get_srcSystem() == 1} == {HOLD}  # driving, in Hold
    assert gcs.ap.rover.n > 1.0
    targets = of_type(seen, "POSITION_TARGET_GLOBAL_INT")
    assert targets and (targets[-1].lat_int, targets[-1].lon_int) == lat_lon_of(gcs.ap, 20.0, 0.0)
    assert px4_mode(gcs, 4, 3) == mavlink.MAV_RESULT_ACCEPTED  # Hold while in Hold: no change, still driving
    before = gcs.ap.rover.n
    gcs.advance(1.0)
    assert gcs.ap.rover.n > before + 0.5
    ack, _ = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, (NAN, 1, NAN, NAN), INT32_MAX, INT32_MAX, NAN)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.advance(2.0)
    stopped = gcs.ap.rover.n
    gcs.advance(2.0)
    assert gcs.ap.rover.n == pytest.approx(stopped, abs=0.01) and distance_to(gcs.ap, (20.0, 0.0)) > 5.0


def test_a_reposition_without_the_change_mode_flag_or_in_another_frame_is_refused(gcs):
    gcs.arm()
    assert reposition(gcs, 5.0, 0.0, flags=0) == mavlink.MAV_RESULT_UNSUPPORTED
    assert reposition(gcs, 5.0, 0.0, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) == 9  # UNSUPPORTED_MAV_FRAME
    ack, _ = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, (1.0, 1, 0.0, NAN), 0x7FF80000, 0x7FF80000, NAN)
    assert ack.result == mavlink.MAV_RESULT_DENIED


def test_a_reposition_is_clamped_to_ro_speed_lim(gcs):
    gcs.arm()
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"RO_SPEED_LIM", 0.5, mavlink.MAV_PARAM_TYPE_REAL32))
    reposition(gcs, 30.0, 0.0, speed=5.0)
    gcs.advance(4.0)
    assert gcs.ap.rover.speed <= 0.5 + 1e-6


def test_a_reposition_without_a_speed_and_return_drive_at_ro_speed_lim(gcs):
    """MAVSDK's goto_location leaves param1 unset; PX4 gives a rover no cruising speed of its own."""
    gcs.arm()
    limit = gcs.ap.params["RO_SPEED_LIM"]
    assert limit > gcs.ap.config.rover.cruise_speed_mps  # else the two speeds could not be told apart
    reposition(gcs, 30.0, 0.0, speed=NAN)
    gcs.advance(4.0)
    assert gcs.ap.rover.speed == pytest.approx(limit)
    ack, _ = gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.advance(4.0)
    assert gcs.ap.rover.speed == pytest.approx(limit)


def px4_encounter(configuration, mode, set_index):
    pair = GuardianSimPair.for_set(CAMPAIGN.guardian_for(configuration), CAMPAIGN.world_for(mode), set_index,
                                   firmware="px4")
    pair.run_until_mission_loaded()
    pair.start_delivery()
    return pair, pair.run_encounter()


def test_guardian_saves_the_px4_rover_by_reposition_and_hands_it_back_to_its_mission():
    pair, end = px4_encounter("A", "persistent", 10)
    assert end["outcome"] == "goal"
    assert pair.service.profile.name == "PX4 rover"
    assert mode_changes(pair) == [HOLD, MISSION, HOLD, MISSION]
    acks = [(r.command, r.ack) for r in pair.service.commander.records if r.ack is not None]
    assert acks[0] == ("DO_SET_MODE HOLD", "ACCEPTED")
    assert any(c.startswith("DO_REPOSITION") for c, _ in acks)
    assert ("DO_SET_MODE MISSION", "ACCEPTED") in acks
    assert all(ack == "ACCEPTED" for _, ack in acks)
    sent = pair.guardian_sent
    repositions = [m for m in sent if m.get_type() == "COMMAND_INT" and m.command == mavlink.MAV_CMD_DO_REPOSITION]
    assert repositions and all(m.frame == 5 and m.param2 == 1 for m in repositions)
    assert not any(m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT" for m in sent)
    assert not any(getattr(m, "command", None) == mavlink.MAV_CMD_MISSION_START for m in sent)
    assert not any(r["kind"] == "advisory" for r in pair.service.take_records())


@pytest.mark.parametrize("configuration, at_least", [("A", 8), ("B", 8)])
def test_px4_outcomes_match_the_in_process_campaign(configuration, at_least):
    """As tests/test_guardian_with_sim.py does for ArduPilot, over ten sets: the same tolerance per set."""
    agree = sum(px4_encounter(configuration, "persistent", s)[1]["outcome"]
                == run_encounter(CAMPAIGN, s, "persistent", configuration).outcome for s in range(10))
    assert agree >= at_least


def test_the_reposition_speed_follows_the_behaviour():
    pair, _ = px4_encounter("A", "persistent", 10)
    speeds = {m.param1 for m in pair.guardian_sent if m.get_type() == "COMMAND_INT"
              and m.command == mavlink.MAV_CMD_DO_REPOSITION and math.isfinite(m.param1)}
    assert speeds and all(s > 0 for s in speeds)
