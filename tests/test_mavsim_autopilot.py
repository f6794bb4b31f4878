"""The simulated ArduPilot Rover autopilot, driven through real MAVLink bytes (no sockets, no clock):
its identity, streams, commands and parameters. GUIDED and AUTO are in test_mavsim_guided.py, the drones in
test_mavsim_drones.py, signing and malformed input in test_mavsim_robustness.py."""

import math

import pytest
from mavsim_support import (ACCEPTED, DENIED, FAILED, UNSUPPORTED, Gcs, ack_for, armed_in_guided, autopilot,
                            distance_to, from_system, guided_to, lat_lon_of, of_type)

from guardian.mavlink.profiles.ardupilot_rover import RoverMode
from guardian.mavlink.units import deg_from_degE7
from sim.link import mavlink

M = mavlink


@pytest.fixture
def gcs():
    return Gcs(autopilot())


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
