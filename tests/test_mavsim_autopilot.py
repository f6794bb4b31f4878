"""The simulated ArduPilot Rover autopilot, driven through real MAVLink bytes (no sockets, no clock)."""

import math

import numpy as np
import pytest
from mavsim_support import Gcs, ack_for, autopilot, distance_to, lat_lon_of, of_type, scenario

from guardian.mavlink import ardupilot
from guardian.mavlink.ardupilot import RoverMode
from guardian.mavlink.units import deg_from_degE7
from sim.campaign import load_campaign, run_encounter
from sim.config import WorldConfig
from sim.link import mavlink, signing_key
from sim.scenarios import WORLD_KEY, encounter_seed, generate
from sim.world import World

M = mavlink
ACCEPTED, DENIED, FAILED, UNSUPPORTED = (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_FAILED,
                                          M.MAV_RESULT_UNSUPPORTED)


@pytest.fixture
def gcs():
    return Gcs(autopilot())


def from_system(messages, sysid, name=None):
    return [m for m in messages if m.get_srcSystem() == sysid and (name is None or m.get_type() == name)]


def guided_to(gcs, north, east, mask=ardupilot.POSITION_ONLY, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    lat, lon = lat_lon_of(gcs.ap, north, east)
    return gcs.send(M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, lat, lon, 0, 0, 0, 0, 0, 0, 0, 0, 0))


def armed_in_guided(gcs):
    assert gcs.arm() == ACCEPTED
    assert gcs.set_mode(RoverMode.GUIDED) == ACCEPTED


# ---------------------------------------------------------------- identity and streams


def test_heartbeat_says_ardupilot_rover_with_custom_mode(gcs):
    (hb,) = from_system(gcs._decode(gcs.ap.greeting()), 1, "HEARTBEAT")
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.custom_mode == RoverMode.HOLD and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    armed_in_guided(gcs)
    (hb,) = from_system(gcs.advance(1.0), 1, "HEARTBEAT")
    assert hb.custom_mode == RoverMode.GUIDED
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.base_mode & M.MAV_MODE_FLAG_GUIDED_ENABLED


def test_streams_flow_without_being_asked(gcs):
    seen = from_system(gcs.advance(2.0), 1)
    counts = {name: len(of_type(seen, name)) for name in (
        "HEARTBEAT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "SYS_STATUS", "BATTERY_STATUS",
        "GPS_RAW_INT", "HOME_POSITION", "MISSION_CURRENT")}
    assert counts["HEARTBEAT"] in (2, 3)  # 1 Hz over [0, 2]
    assert 20 <= counts["GLOBAL_POSITION_INT"] <= 21 and 20 <= counts["ATTITUDE"] <= 21
    assert all(n >= 1 for n in counts.values()), counts
    status = of_type(seen, "SYS_STATUS")[0]
    assert status.onboard_control_sensors_health == status.onboard_control_sensors_present
    assert status.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_GPS
    assert of_type(seen, "BATTERY_STATUS")[0].battery_remaining == 100
    home = of_type(seen, "HOME_POSITION")[0]
    assert (home.latitude, home.longitude) == lat_lon_of(gcs.ap, 0, 0)


def test_timestamps_are_simulated_time(gcs):
    gcs.advance(5.0)
    last = from_system(gcs.advance(0.1), 1, "GLOBAL_POSITION_INT")[-1]
    assert last.time_boot_ms == 5100


def test_set_message_interval_changes_rates_and_restores_default(gcs):
    gpi = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 20_000)[0].result == ACCEPTED  # 50 Hz
    assert len(from_system(gcs.advance(1.0), 1, "GLOBAL_POSITION_INT")) in (50, 51)
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, -1)[0].result == ACCEPTED  # stop
    assert from_system(gcs.advance(1.0), 1, "GLOBAL_POSITION_INT") == []
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 0)[0].result == ACCEPTED  # default
    assert len(from_system(gcs.advance(1.0), 1, "GLOBAL_POSITION_INT")) in (10, 11)
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 100_000)[0].result == FAILED
    ack, replies = gcs.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, gpi)
    assert ack.result == ACCEPTED and of_type(replies, "MESSAGE_INTERVAL")[0].interval_us == 100_000


def test_request_data_stream_sets_group_rates(gcs):
    gcs.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_POSITION, 2, 1))
    seen = gcs.advance(2.0)
    assert len(from_system(seen, 1, "GLOBAL_POSITION_INT")) in (4, 5) and len(of_type(seen, "LOCAL_POSITION_NED")) in (4, 5)
    gcs.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 0, 0))
    assert of_type(gcs.advance(2.0), "ATTITUDE") == []


def test_request_message_autopilot_version_and_home(gcs):
    ack, replies = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == ACCEPTED
    (version,) = of_type(replies, "AUTOPILOT_VERSION")
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    assert version.flight_sw_version >> 24 == 4  # Rover 4.x
    ack, replies = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == ACCEPTED and len(of_type(replies, "HOME_POSITION")) == 1
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 64000)[0].result == FAILED


# ---------------------------------------------------------------- commands and their ACKs


def test_arm_disarm(gcs):
    assert gcs.arm() == ACCEPTED and gcs.ap.armed
    assert gcs.arm() == ACCEPTED  # already armed
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0].result == ACCEPTED and not gcs.ap.armed
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5)[0].result == UNSUPPORTED
    assert gcs.set_mode(RoverMode.RTL) == ACCEPTED
    assert gcs.arm() == FAILED  # RTL is not an armable mode


@pytest.mark.parametrize("mode", [RoverMode.MANUAL, RoverMode.HOLD, RoverMode.AUTO, RoverMode.RTL, RoverMode.GUIDED])
def test_do_set_mode_each_supported_mode(gcs, mode):
    assert gcs.set_mode(mode) == ACCEPTED
    (hb,) = from_system(gcs.advance(1.0), 1, "HEARTBEAT")
    assert hb.custom_mode == mode


def test_do_set_mode_refusals(gcs):
    ack, _ = gcs.command(M.MAV_CMD_DO_SET_MODE, 0, RoverMode.GUIDED)  # no custom-mode flag
    assert ack.result == DENIED
    ack, replies = gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 99)
    assert ack.result == FAILED and "No such mode 99" in of_type(replies, "STATUSTEXT")[0].text
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, RoverMode.ACRO)[0].result == FAILED  # a Rover mode we do not emulate
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, float("nan"))[0].result == DENIED
    assert gcs.ap.mode == RoverMode.HOLD
    assert gcs.ap.counters.bad_fields == 2


def test_auto_needs_a_mission(gcs):
    gcs.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    ack, replies = gcs.command(M.MAV_CMD_DO_SET_MODE, 1, RoverMode.AUTO)
    assert ack.result == FAILED and "No Mission" in of_type(replies, "STATUSTEXT")[0].text
    assert gcs.command(M.MAV_CMD_MISSION_START)[0].result == FAILED


def test_command_int_and_set_mode_message(gcs):
    ack, _ = gcs.command_int(M.MAV_CMD_DO_SET_MODE, (1, RoverMode.GUIDED, 0, 0))
    assert ack.result == ACCEPTED and gcs.ap.mode == RoverMode.GUIDED
    replies = gcs.send(M.MAVLink_set_mode_message(1, 1, RoverMode.HOLD))
    assert ack_for(replies, M.MAVLINK_MSG_ID_SET_MODE).result == ACCEPTED and gcs.ap.mode == RoverMode.HOLD


def test_unsupported_and_misaddressed_commands(gcs):
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF)[0].result == UNSUPPORTED
    assert gcs.command(M.MAV_CMD_DO_SET_SERVO, 5, 1500)[0].result == UNSUPPORTED
    replies = gcs.send(M.MAVLink_command_long_message(1, 42, M.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0))
    assert of_type(replies, "COMMAND_ACK") == []  # for another component
    replies = gcs.send(M.MAVLink_command_long_message(2, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0))
    assert of_type(replies, "COMMAND_ACK") == []  # for the drone
    assert gcs.ap.mode == RoverMode.HOLD and gcs.ap.counters.not_for_us == 2


def test_every_command_gets_exactly_one_ack(gcs):
    for command in (M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_DO_CHANGE_SPEED,
                    M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_GRIPPER, M.MAV_CMD_MISSION_START,
                    M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
                    M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_SET_MISSION_CURRENT, 31999):
        ack, _ = gcs.command(command, 0, 0)
        assert ack.target_system == 255 and ack.target_component == 190
    assert gcs.ap.counters.commands == 12


def test_mission_start_and_rtl(gcs):
    gcs.arm()
    assert gcs.command(M.MAV_CMD_MISSION_START)[0].result == ACCEPTED and gcs.ap.mode == RoverMode.AUTO
    gcs.advance(3.0)
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)[0].result == ACCEPTED and gcs.ap.mode == RoverMode.RTL
    gcs.run_until(lambda ap: ap.rover.speed == 0 and math.hypot(ap.rover.n, ap.rover.e) < 0.25, limit_s=60)


def test_hold_stops_the_rover(gcs):
    armed_in_guided(gcs)
    guided_to(gcs, 10, 0)
    gcs.run_until(lambda ap: ap.rover.speed > 0)
    assert gcs.set_mode(RoverMode.HOLD) == ACCEPTED
    gcs.advance(0.2)
    where = (gcs.ap.rover.n, gcs.ap.rover.e)
    gcs.advance(3.0)
    assert gcs.ap.rover.speed == 0 and (gcs.ap.rover.n, gcs.ap.rover.e) == where


def test_do_change_speed_applies_in_guided_with_a_target_only(gcs):
    gcs.arm()
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5)[0].result == FAILED  # HOLD has no speed control
    gcs.set_mode(RoverMode.GUIDED)
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5)[0].result == FAILED  # GUIDED, stopped: no target yet
    guided_to(gcs, 20, 0)
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5)[0].result == ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.01)[0].result == FAILED  # below AR_WPNAV_SPEED_MIN
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, float("nan"))[0].result == DENIED
    gcs.run_until(lambda ap: ap.rover.speed > 0)
    assert gcs.ap.rover.speed == pytest.approx(1.5)


def test_entering_guided_resets_the_speed(gcs):
    armed_in_guided(gcs)
    guided_to(gcs, 20, 0)
    gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5)
    assert gcs.ap.speed == 1.5
    assert gcs.set_mode(RoverMode.GUIDED) == ACCEPTED  # already in GUIDED: nothing re-initialised
    assert gcs.ap.speed == 1.5
    gcs.set_mode(RoverMode.HOLD)
    gcs.set_mode(RoverMode.GUIDED)
    assert gcs.ap.speed == gcs.ap.params["WP_SPEED"] == 0.5
    guided_to(gcs, 20, 0)
    gcs.run_until(lambda ap: ap.rover.speed > 0)
    assert gcs.ap.rover.speed == pytest.approx(0.5)


def test_do_reposition(gcs):
    lat, lon = lat_lon_of(gcs.ap, 3.0, -2.0)
    gcs.arm()
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, (-1, 0, 0, 0), lat, lon)[0].result == DENIED  # not GUIDED
    flags = M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, (-1, flags, 0, 0), lat, lon)[0].result == ACCEPTED
    assert gcs.ap.mode == RoverMode.GUIDED
    gcs.run_until(lambda ap: distance_to(ap, (3.0, -2.0)) < 0.25 and ap.rover.speed == 0, limit_s=60)
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, (-1, 0, 0, 0), 0, 0)[0].result == DENIED  # 0,0 is no place
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, (-1, 0, 0, 0), 95 * 10**7, lon)[0].result == DENIED
    ack, _ = gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, float("nan"), float("nan"), 0)
    assert ack.result == DENIED
    ack, _ = gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, deg_from_degE7(lat), deg_from_degE7(lon), 0)
    assert ack.result == ACCEPTED  # COMMAND_LONG carries degrees


def test_do_gripper_release_drops_the_parcel_in_the_world(gcs):
    gcs.arm()
    gcs.set_mode(RoverMode.AUTO)  # starts the encounter
    gcs.advance(1.0)
    assert gcs.ap.phase == "encounter" and gcs.ap.world_state.rover.has_parcel
    assert gcs.command(M.MAV_CMD_DO_GRIPPER, 1, M.GRIPPER_ACTION_RELEASE)[0].result == ACCEPTED
    gcs.advance(0.2)
    state = gcs.ap.world_state
    assert not state.rover.has_parcel and state.parcel is not None
    assert gcs.command(M.MAV_CMD_DO_GRIPPER, 1, M.GRIPPER_ACTION_GRAB)[0].result == ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_GRIPPER, 1, 7)[0].result == FAILED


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


# ---------------------------------------------------------------- parameters and MAVFTP


def test_params_list_read_set(gcs):
    values = of_type(gcs.send(M.MAVLink_param_request_list_message(1, 1)), "PARAM_VALUE")
    names = [v.param_id for v in values]
    assert {"WP_SPEED", "CRUISE_SPEED"} <= set(names)
    assert all(v.param_count == len(values) for v in values) and [v.param_index for v in values] == list(range(len(values)))
    (wp,) = of_type(gcs.send(M.MAVLink_param_request_read_message(1, 1, b"WP_SPEED", -1)), "PARAM_VALUE")
    assert wp.param_value == pytest.approx(0.5)
    (by_index,) = of_type(gcs.send(M.MAVLink_param_request_read_message(1, 1, b"", names.index("CRUISE_SPEED"))),
                          "PARAM_VALUE")
    assert by_index.param_id == "CRUISE_SPEED"
    (echo,) = of_type(gcs.send(M.MAVLink_param_set_message(1, 1, b"WP_SPEED", 1.25, 9)), "PARAM_VALUE")
    assert echo.param_value == 1.25
    armed_in_guided(gcs)
    assert gcs.ap.speed == 1.25  # the new default speed on entering GUIDED
    assert of_type(gcs.send(M.MAVLink_param_set_message(1, 1, b"WP_SPEED", float("nan"), 9)), "PARAM_VALUE") == []
    (kept,) = of_type(gcs.send(M.MAVLink_param_set_message(1, 1, b"WP_SPEED", -3.0, 9)), "PARAM_VALUE")
    assert kept.param_value == 1.25
    assert gcs.send(M.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, 9)) == []
    (sysid,) = of_type(gcs.send(M.MAVLink_param_set_message(1, 1, b"SYSID_THISMAV", 7.0, 9)), "PARAM_VALUE")
    assert sysid.param_value == 1.0
    assert gcs.ap.counters.bad_fields == 2


def ftp(opcode, seq=7):
    payload = bytes([seq, 0, 0, opcode, 0, 0, 0, 0, 0, 0, 0, 0]).ljust(251, b"\0")
    return M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload))


def test_mavftp_open_gets_file_not_found_nak(gcs):
    (reply,) = of_type(gcs.send(ftp(4)), "FILE_TRANSFER_PROTOCOL")  # OpenFileRO
    p = bytes(reply.payload)
    assert (p[0] | p[1] << 8, p[3], p[4], p[5], p[12]) == (8, 129, 1, 4, 10)  # seq+1, NAK, size 1, req OpenFileRO, ENOENT
    assert (reply.target_system, reply.target_component) == (255, 190)
    (reset,) = of_type(gcs.send(ftp(2)), "FILE_TRANSFER_PROTOCOL")  # ResetSessions
    assert bytes(reset.payload)[3] == 128  # ACK


# ---------------------------------------------------------------- the drone and the rover's sensor


def test_drone_is_its_own_quadrotor_system():
    gcs = Gcs(autopilot(scenario=scenario(drone=(8.0, -6.0))))
    seen = gcs.advance(1.0)
    hb = from_system(seen, 2, "HEARTBEAT")[0]
    assert hb.type == M.MAV_TYPE_QUADROTOR
    pos = from_system(seen, 2, "GLOBAL_POSITION_INT")[-1]
    assert gcs.ap.local(pos.lat * 1e-7, pos.lon * 1e-7) == pytest.approx((8.0, -6.0), abs=0.02)
    assert pos.relative_alt == 1700
    assert from_system(seen, 2, "OPEN_DRONE_ID_LOCATION") == [] and of_type(seen, "OBSTACLE_DISTANCE_3D") == []


def test_remote_id_and_obstacle_when_switched_on():
    gcs = Gcs(autopilot(scenario=scenario(drone=(8.0, -6.0)), remote_id=True, obstacle=True))
    seen = gcs.advance(1.0)
    basic = from_system(seen, 2, "OPEN_DRONE_ID_BASIC_ID")[0]
    assert basic.ua_type == M.MAV_ODID_UA_TYPE_HELICOPTER_OR_MULTIROTOR and bytes(basic.uas_id).startswith(b"GUARDIAN")
    loc = from_system(seen, 2, "OPEN_DRONE_ID_LOCATION")[0]
    assert gcs.ap.local(loc.latitude * 1e-7, loc.longitude * 1e-7) == pytest.approx((8.0, -6.0), abs=0.02)
    obstacles = of_type(seen, "OBSTACLE_DISTANCE_3D")
    assert len(obstacles) >= 10 and all(o.get_srcComponent() == 196 and o.obstacle_id == 65535 for o in obstacles)
    o = obstacles[-1]
    assert (o.frame, o.x, o.y, o.z) == (M.MAV_FRAME_BODY_FRD, pytest.approx(8.0), pytest.approx(-6.0), pytest.approx(-1.7))


def test_obstacle_readings_carry_the_worlds_sensing_noise():
    world = WorldConfig(time_limit_s=10_000, sensing={"position_sigma_m": 0.5})
    gcs = Gcs(autopilot(world, scenario=scenario(drone=(8.0, -6.0)), obstacle=True))
    xs = [o.x for o in of_type(gcs.advance(20.0), "OBSTACLE_DISTANCE_3D")]
    assert 0.3 < np.std(xs) < 0.7 and abs(np.mean(xs) - 8.0) < 0.3


# ---------------------------------------------------------------- signing and robustness


def test_unsigned_set_mode_refused_when_signing_is_on():
    key = signing_key("sim-test-key")
    ap = autopilot()
    unsigned = Gcs(ap, key=None, ap_key=key)
    replies = unsigned.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0))
    assert of_type(replies, "COMMAND_ACK") == [] and ap.mode == RoverMode.HOLD
    assert ap.counters.unsigned_rejected == 1
    assert "unsigned" in of_type(replies, "STATUSTEXT")[0].text
    signed = Gcs(ap, key=key, ap_key=key)
    assert signed.set_mode(RoverMode.GUIDED) == ACCEPTED and ap.mode == RoverMode.GUIDED
    wrong = Gcs(ap, key=signing_key("wrong"), ap_key=key, sysid=250)
    wrong.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0))
    assert ap.mode == RoverMode.GUIDED and ap.counters.bad_signature == 1


def test_unsigned_set_mode_accepted_when_signing_is_off():
    ap = autopilot()
    assert Gcs(ap).set_mode(RoverMode.GUIDED) == ACCEPTED and ap.mode == RoverMode.GUIDED


def test_signing_reports_are_rate_limited():
    key = signing_key("k")
    ap = autopilot()
    gcs = Gcs(ap, ap_key=key)
    texts = []
    for _ in range(20):
        texts += of_type(gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), "STATUSTEXT")
        gcs.advance(0.1)
    assert ap.counters.unsigned_rejected == 20 and 2 <= len(texts) <= 3


def test_garbage_truncated_unknown_and_bad_values_are_counted_and_survived(gcs):
    good = gcs.frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    gcs.send_bytes(b"\x13\x37 definitely not mavlink \xff\x00")
    gcs.send_bytes(good[:-4] + gcs.frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))  # truncated, then whole
    unknown = bytearray(gcs.frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    unknown[7:10] = (50123).to_bytes(3, "little")
    gcs.send_bytes(bytes(unknown))
    nan_reposition, _ = gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, float("nan"), 149.0, 0)
    mode99, _ = gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 99)
    c = gcs.ap.counters
    assert (nan_reposition.result, mode99.result) == (DENIED, FAILED)
    assert c.garbage >= 1 and c.bad_frames >= 1 and c.unknown_msg_ids == 1 and c.bad_fields == 2
    assert c.rx_messages >= 3  # the whole heartbeat after the truncated one got through
    assert gcs.set_mode(RoverMode.GUIDED) == ACCEPTED  # and it still works


def test_fuzzed_fields_never_crash(gcs):
    rnd = np.random.default_rng(11)
    specials = [float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e30, 99.0, 4.0, 15.0, 10.0]
    kinds = [M.MAVLink_command_long_message, M.MAVLink_command_int_message, M.MAVLink_set_position_target_global_int_message,
             M.MAVLink_set_position_target_local_ned_message, M.MAVLink_mission_item_int_message,
             M.MAVLink_mission_item_message, M.MAVLink_mission_count_message, M.MAVLink_param_set_message,
             M.MAVLink_set_mode_message, M.MAVLink_request_data_stream_message, M.MAVLink_mission_request_int_message]
    gcs.arm()
    for i in range(600):
        cls = kinds[i % len(kinds)]
        args = []
        for name, fmt in zip(cls.fieldnames, cls.fieldtypes):
            if name.startswith("target_system"):
                args.append(1)
            elif name == "target_component":
                args.append(1)
            elif fmt in ("float", "double"):
                args.append(float(rnd.choice(specials)) if rnd.random() < 0.7 else float(rnd.normal(0, 1e3)))
            elif fmt == "char":
                args.append(b"WP_SPEED")
            else:
                args.append(int(rnd.integers(0, 2 ** (8 if fmt.endswith("8_t") else 16))) if rnd.random() < 0.5
                            else int(rnd.choice([0, 1, 2, 3, 4, 10, 15, 99, 176, 192, 178, 211, 300, 400])))
        try:
            data = gcs.frame(cls(*args))
        except Exception:  # pymavlink cannot even pack these values: no frame to send
            continue
        gcs.send_bytes(data)  # whatever the autopilot does with it must not raise
        gcs.advance(0.05)
    assert gcs.ap.counters.rx_messages > 300
