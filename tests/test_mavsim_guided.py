"""The simulated ArduPilot Rover driving: GUIDED targets and their type masks, AUTO missions, the encounter's
phases; through real MAVLink bytes (no sockets, no clock)."""

import math

import numpy as np
import pytest
from mavsim_support import (ACCEPTED, Gcs, armed_in_guided, autopilot, distance_to, from_system, guided_to,
                            lat_lon_of, of_type)

from guardian.mavlink.profiles import ardupilot_rover as ardupilot
from guardian.mavlink.profiles.ardupilot_rover import RoverMode
from sim.campaign import load_campaign, run_encounter
from sim.link import mavlink
from sim.scenarios import WORLD_KEY, encounter_seed, generate

M = mavlink


@pytest.fixture
def gcs():
    return Gcs(autopilot())


# ---------------------------------------------------------------- GUIDED targets and type masks


def test_position_target_ignored_outside_guided(gcs):
    gcs.arm()
    gcs.set_mode(RoverMode.MANUAL)
    guided_to(gcs, 5, 5)
    gcs.advance(3.0)
    assert (gcs.ap.rover.n, gcs.ap.rover.e) == (0.0, 0.0) and gcs.ap.counters.ignored_not_guided == 1


def test_position_only_mask_drives_there(gcs):
    armed_in_guided(gcs)
    guided_to(gcs, -4.0, 3.0, mask=0x0DF8)
    gcs.run_until(lambda ap: distance_to(ap, (-4.0, 3.0)) < 0.25 and ap.rover.speed == 0, limit_s=60)


def test_ignored_x_means_no_position(gcs):
    armed_in_guided(gcs)
    guided_to(gcs, 5, 5, mask=ardupilot.POSITION_ONLY | ardupilot.X_IGNORE)
    gcs.advance(3.0)
    assert gcs.ap.rover.speed == 0 and gcs.ap.counters.ignored_target == 1


def test_ignored_z_still_drives_a_rover(gcs):
    armed_in_guided(gcs)
    guided_to(gcs, 5, 0, mask=ardupilot.POSITION_ONLY | ardupilot.Z_IGNORE)
    gcs.run_until(lambda ap: ap.rover.n > 1.0)


def test_velocity_only_drives_and_times_out(gcs):
    armed_in_guided(gcs)
    gcs.send(M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ardupilot.VELOCITY_ONLY, 0, 0, 0, 0.0, 3.0, 0, 0, 0, 0, 0, 0))
    gcs.run_until(lambda ap: ap.rover.speed > 0)
    assert gcs.ap.rover.speed == pytest.approx(0.5)  # capped at WP_SPEED, as Rover does
    assert abs(gcs.ap.rover.heading - math.pi / 2) < 0.11  # heading east
    gcs.advance(3.5)  # GUID_TIMEOUT without a new target
    assert gcs.ap.rover.speed == 0


def test_guided_reports_its_destination_in_position_target_global_int(gcs):
    # GCS_MAVLINK_Rover::send_position_target_global_int: only while the mode has a destination.
    armed_in_guided(gcs)
    assert from_system(gcs.advance(1.0), 1, "POSITION_TARGET_GLOBAL_INT") == []  # GUIDED, stopped: nothing
    lat, lon = lat_lon_of(gcs.ap, 5, 5)
    guided_to(gcs, 5, 5)
    feedback = from_system(gcs.advance(1.0), 1, "POSITION_TARGET_GLOBAL_INT")
    assert len(feedback) == 2  # the extended-status stream's 2 Hz
    assert {(m.lat_int, m.lon_int) for m in feedback} == {(lat, lon)}  # the Location as sent, to the degE7
    assert feedback[0].type_mask == ardupilot.POSITION_ONLY | 0xF000
    assert gcs.set_mode(RoverMode.HOLD) == ACCEPTED
    assert from_system(gcs.advance(1.0), 1, "POSITION_TARGET_GLOBAL_INT") == []


def test_unsupported_frame_and_bad_latitude_are_ignored(gcs):
    armed_in_guided(gcs)
    guided_to(gcs, 5, 5, frame=M.MAV_FRAME_LOCAL_NED)
    gcs.send(M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, M.MAV_FRAME_GLOBAL_INT, ardupilot.POSITION_ONLY, 95 * 10**7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.advance(2.0)
    assert gcs.ap.rover.speed == 0
    assert gcs.ap.counters.ignored_target == 1 and gcs.ap.counters.bad_fields == 1


def test_local_ned_frames(gcs):
    armed_in_guided(gcs)

    def local(frame, x, y):
        gcs.send(M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, frame, ardupilot.POSITION_ONLY, x, y, 0, 0, 0, 0, 0, 0, 0, 0, 0))

    local(M.MAV_FRAME_LOCAL_NED, 0.0, 3.0)  # 3 m east of home
    assert gcs.ap._guided.target == pytest.approx((0.0, 3.0))
    gcs.run_until(lambda ap: distance_to(ap, (0.0, 3.0)) < 0.25 and ap.rover.speed == 0, limit_s=60)
    heading = gcs.ap.rover.heading
    local(M.MAV_FRAME_BODY_OFFSET_NED, 2.0, 0.0)  # 2 m ahead
    expected = (gcs.ap.rover.n + 2 * math.cos(heading), gcs.ap.rover.e + 2 * math.sin(heading))
    assert gcs.ap._guided.target == pytest.approx(expected)
    local(M.MAV_FRAME_LOCAL_OFFSET_NED, -1.0, 0.0)  # 1 m south of here
    assert gcs.ap._guided.target == pytest.approx((gcs.ap.rover.n - 1.0, gcs.ap.rover.e))


def test_guided_mission_item_current_2(gcs):
    armed_in_guided(gcs)
    lat, lon = lat_lon_of(gcs.ap, 2.0, 2.0)
    replies = gcs.send(M.MAVLink_mission_item_int_message(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                          M.MAV_CMD_NAV_WAYPOINT, 2, 0, 0, 0, 0, 0, lat, lon, 0, 0))
    assert of_type(replies, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert gcs.ap._guided.target == pytest.approx((2.0, 2.0), abs=0.02)


# ---------------------------------------------------------------- AUTO missions


def test_auto_drives_uploaded_waypoints_in_order_to_the_goal(gcs):
    ap = gcs.ap
    def wp(seq, point):
        return M.MAVLink_mission_item_int_message(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                  M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, *lat_lon_of(ap, *point), 0, 0)

    speed = M.MAVLink_mission_item_int_message(1, 1, 1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED,
                                               0, 1, 1, 1.0, -1, 0, 0, 0, 0, 0)
    items = [wp(0, (2.0, 0.0)), speed, wp(2, (2.0, 2.0)), wp(3, ap.scenario.goal)]  # MAVSDK style: no home slot
    gcs.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    for it in items:
        gcs.send(it)
    gcs.arm()
    assert gcs.set_mode(RoverMode.AUTO) == ACCEPTED
    seen = gcs.run_until(lambda ap: ap.outcome is not None, limit_s=60)
    assert [m.seq for m in of_type(seen, "MISSION_ITEM_REACHED")] == [0, 2]  # the goal ends the encounter at seq 3
    assert ap.outcome["outcome"] == "goal"
    speeds = [math.hypot(m.vx, m.vy) for m in from_system(seen, 1, "GLOBAL_POSITION_INT")]
    assert max(speeds) == pytest.approx(100, abs=1)  # DO_CHANGE_SPEED 1.0 m/s applied after the first leg
    current = of_type(seen, "MISSION_CURRENT")
    assert current[-1].total == 4 and {m.seq for m in current} >= {0, 2, 3}


def test_autostart_replays_the_campaigns_configuration_c():
    campaign = load_campaign("config/campaigns/paper.toml", sets=8)
    for mode in campaign.modes:
        world = campaign.world_for(mode)
        for k in range(campaign.sets):
            expected = run_encounter(campaign, k, mode, "C")
            ap = autopilot(world, scenario=generate(campaign.seed, k, world), autostart=True)
            ap.rng = np.random.default_rng(encounter_seed(campaign.seed, k, WORLD_KEY))
            gcs = Gcs(ap)
            gcs.run_until(lambda a: a.outcome is not None, limit_s=100)
            assert (ap.outcome["outcome"], ap.outcome["t_s"]) == (expected.outcome, expected.end_time_s), (mode, k)
            assert ap.outcome["min_distance_m"] == pytest.approx(expected.min_distance_m, abs=1e-6)


# ---------------------------------------------------------------- the encounter's phases


def test_encounter_starts_when_armed_in_auto_and_ends_parked(gcs):
    ap = gcs.ap
    armed_in_guided(gcs)
    guided_to(gcs, 0.0, 1.0)
    gcs.advance(5.0)
    assert ap.phase == "pre" and ap.drone.n == 200.0  # the drone waits while the rover is driven
    gcs.set_mode(RoverMode.AUTO)
    gcs.advance(0.2)
    assert ap.phase == "encounter" and ap.encounter_start == pytest.approx(gcs.now - 0.2, abs=0.11)
    seen = gcs.run_until(lambda a: a.outcome is not None, limit_s=60)
    assert ap.outcome["outcome"] == "goal" and ap.mode == RoverMode.HOLD
    assert any("Encounter over: goal" in m.text for m in of_type(seen, "STATUSTEXT"))
    later = gcs.advance(2.0)
    drone_pos = from_system(later, 2, "GLOBAL_POSITION_INT")
    assert drone_pos and drone_pos[-1].relative_alt == 0  # landed
    assert from_system(later, 1, "HEARTBEAT")  # still serving
