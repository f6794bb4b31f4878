"""The simulator's PX4 personality: Offboard with its COM_OF_LOSS_T failsafe, AUTOPILOT_VERSION, EXTENDED_SYS_STATE,
bytewise integer parameters, DO_SET_MODE by base mode, Return.

PX4's numbers are written here from PX4's source (px4_custom_mode.h, Commander.cpp, commander_params.c,
mavlink_main.cpp, mavlink_receiver.cpp), not taken from guardian or the simulator.
"""

import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .mavsim_support import lat_lon_of, of_type
from .test_px4_sim import HOLD, MANUAL, MISSION, RTL, gcs, px4_mode  # noqa: F401 (gcs: the fixture)

OFFBOARD = 0x00060000
POSITION_ONLY = 0x0DF8  # velocity, acceleration, yaw and yaw rate ignored; x, y, z given
ACCEPTED, TEMPORARILY_REJECTED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def setpoint(gcs, north, east, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask=POSITION_ONLY):
    lat, lon = lat_lon_of(gcs.ap, north, east)
    return gcs.send(mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, lat, lon, 0.0, 0, 0, 0, 0, 0, 0, 0, 0))


def streaming(gcs, north, east, seconds, period=0.2):
    """Setpoints every ``period`` for ``seconds``; all the autopilot sent meanwhile."""
    seen = []
    for _ in range(round(seconds / period)):
        seen += setpoint(gcs, north, east) + gcs.advance(period)
    return seen


def heartbeat_now(gcs):
    """The HEARTBEAT asked for by REQUEST_MESSAGE: the mode now, without letting a second pass."""
    _, replies = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
    (hb,) = of_type(replies, "HEARTBEAT")
    return hb


def param(gcs, name):
    (value,) = of_type(gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1)), "PARAM_VALUE")
    return value


def test_offboard_is_refused_without_a_recent_setpoint(gcs):
    gcs.arm()
    assert px4_mode(gcs, 6) == TEMPORARILY_REJECTED  # no setpoint ever
    setpoint(gcs, 10.0, 0.0)
    gcs.advance(1.5)  # older than COM_OF_LOSS_T (1 s)
    assert px4_mode(gcs, 6) == TEMPORARILY_REJECTED and heartbeat_now(gcs).custom_mode == HOLD


def test_offboard_drives_to_the_streamed_setpoint_at_ro_speed_lim(gcs):
    gcs.arm()
    setpoint(gcs, 20.0, 0.0)
    assert px4_mode(gcs, 6) == ACCEPTED
    seen = streaming(gcs, 20.0, 0.0, 3.0)
    beats = [m for m in of_type(seen, "HEARTBEAT") if m.get_srcSystem() == 1]
    assert {m.custom_mode for m in beats} == {OFFBOARD} and beats[-1].base_mode & 128  # armed
    assert gcs.ap.rover.n > 1.0 and gcs.ap.rover.speed == pytest.approx(gcs.ap.params["RO_SPEED_LIM"], abs=0.05)
    streaming(gcs, 0.0, 6.0, 4.0)  # a new setpoint turns it
    assert gcs.ap.rover.e > 0.5


def test_setpoints_outside_offboard_only_keep_the_signal_and_bad_ones_are_dropped(gcs):
    gcs.arm()
    streaming(gcs, 20.0, 0.0, 1.0)
    assert gcs.ap.rover.n == pytest.approx(0.0, abs=1e-6)  # Hold: the setpoint drives nothing
    before = gcs.ap.counters.ignored_target
    setpoint(gcs, 20.0, 0.0, mask=POSITION_ONLY | 4)  # z ignored: PX4 takes no position
    setpoint(gcs, 20.0, 0.0, frame=mavlink.MAV_FRAME_LOCAL_NED)  # not a global frame
    assert gcs.ap.counters.ignored_target == before + 2


def test_local_ned_position_setpoints_drive_in_offboard(gcs):
    gcs.arm()
    gcs.send(mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 0.0, 8.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert px4_mode(gcs, 6) == ACCEPTED
    for _ in range(10):
        gcs.send(mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 0.0, 8.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0))
        gcs.advance(0.2)
    assert gcs.ap.rover.e > 0.5


@pytest.mark.parametrize("action, mode, armed", [(0, HOLD, True), (5, HOLD, True), (3, RTL, True), (7, HOLD, False)])
def test_the_stream_stopping_for_com_of_loss_t_is_the_failsafe_com_obl_rc_act_says(gcs, action, mode, armed):
    gcs.arm()
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", action))[0],
                                               mavlink.MAV_PARAM_TYPE_INT32))
    setpoint(gcs, 30.0, 0.0)
    assert px4_mode(gcs, 6) == ACCEPTED
    streaming(gcs, 30.0, 0.0, 2.0)
    gcs.advance(0.7)  # 0.9 s since the last setpoint, under COM_OF_LOSS_T (1 s): still Offboard
    assert heartbeat_now(gcs).custom_mode == OFFBOARD
    seen = gcs.advance(0.3)
    assert any("offboard signal lost" in m.text for m in of_type(seen, "STATUSTEXT"))
    hb = heartbeat_now(gcs)
    assert hb.custom_mode == mode and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) == armed


def test_a_longer_com_of_loss_t_waits_longer(gcs):
    gcs.arm()
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 3.0, mavlink.MAV_PARAM_TYPE_REAL32))
    setpoint(gcs, 30.0, 0.0)
    px4_mode(gcs, 6)
    gcs.advance(2.5)
    assert heartbeat_now(gcs).custom_mode == OFFBOARD
    gcs.advance(1.0)
    assert heartbeat_now(gcs).custom_mode == HOLD


def test_leaving_offboard_by_do_set_mode_stops_it_following_setpoints(gcs):
    gcs.arm()
    setpoint(gcs, 30.0, 0.0)
    px4_mode(gcs, 6)
    streaming(gcs, 30.0, 0.0, 1.0)
    assert px4_mode(gcs, 4, 3) == ACCEPTED and heartbeat_now(gcs).custom_mode == HOLD
    streaming(gcs, 30.0, 0.0, 1.0)
    here = gcs.ap.rover.n
    streaming(gcs, 30.0, 0.0, 1.0)
    assert gcs.ap.rover.n == pytest.approx(here, abs=0.3)  # Hold: setpoints no longer drive it


def test_autopilot_version_has_px4s_capabilities_for_both_ways_of_asking(gcs):
    for ask in ((mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):
        ack, replies = gcs.command(*ask)
        assert ack.result == ACCEPTED
        (version,) = of_type(replies, "AUTOPILOT_VERSION")
        caps = version.capabilities
        for flag in (4, 8, 16, 8192, 1):  # MISSION_INT, COMMAND_INT, PARAM_ENCODE_BYTEWISE, MAVLINK2, MISSION_FLOAT
            assert caps & flag, flag
        assert not caps & 131072  # PARAM_ENCODE_C_CAST is ArduPilot's
        assert version.flight_sw_version >> 24 == 1 and version.flight_sw_version & 0xFF == 255  # v1.x, official


def test_extended_sys_state_streams_on_the_ground(gcs):
    states = of_type(gcs.advance(3.0), "EXTENDED_SYS_STATE")
    assert len(states) >= 2 and all(s.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND for s in states)


def test_integer_parameters_go_out_bytewise_and_are_set_bytewise(gcs):
    value = param(gcs, "COM_OBL_RC_ACT")
    assert value.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert struct.pack("<f", value.param_value) == struct.pack("<i", 0)  # PX4's default, as bytes
    sysid = param(gcs, "MAV_SYS_ID")
    assert struct.unpack("<i", struct.pack("<f", sysid.param_value))[0] == 1 and sysid.param_value != 1.0
    (echo,) = of_type(gcs.send(mavlink.MAVLink_param_set_message(
        1, 1, b"COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", 5))[0], mavlink.MAV_PARAM_TYPE_INT32)),
        "PARAM_VALUE")
    assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 5 and gcs.ap.params["COM_OBL_RC_ACT"] == 5
    (kept,) = of_type(gcs.send(mavlink.MAVLink_param_set_message(
        1, 1, b"COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", 9))[0], mavlink.MAV_PARAM_TYPE_INT32)),
        "PARAM_VALUE")  # out of range: kept, and said so
    assert gcs.ap.params["COM_OBL_RC_ACT"] == 5 and param(gcs, "COM_OF_LOSS_T").param_value == 1.0


def test_do_set_mode_without_the_custom_mode_flag_reads_the_base_mode(gcs):
    assert px4_mode(gcs, 0, 0, base=mavlink.MAV_MODE_FLAG_AUTO_ENABLED) == ACCEPTED
    assert heartbeat_now(gcs).custom_mode == MISSION
    assert px4_mode(gcs, 0, 0, base=mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED) == ACCEPTED
    assert heartbeat_now(gcs).custom_mode == MANUAL
    assert px4_mode(gcs, 0, 0, base=64 | 8) == TEMPORARILY_REJECTED  # Position mode: needs RC
    assert px4_mode(gcs, 0, 0, base=0) == ACCEPTED and heartbeat_now(gcs).custom_mode == MANUAL  # names no mode


def test_return_to_launch_drives_home(gcs):
    gcs.arm()
    setpoint(gcs, 6.0, 0.0)
    px4_mode(gcs, 6)
    streaming(gcs, 6.0, 0.0, 4.0)
    away = gcs.ap.rover.n
    ack, _ = gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert ack.result == ACCEPTED and heartbeat_now(gcs).custom_mode == RTL
    gcs.advance(6.0)
    assert away > 2.0 and gcs.ap.rover.n < away - 1.0


def offboard_on(guardian):
    daemon = guardian.daemon
    px4 = daemon.commands.px4.model_copy(update={"offboard": True})
    commands = daemon.commands.model_copy(update={"px4": px4})
    return guardian.model_copy(update={"daemon": daemon.model_copy(update={"commands": commands})})


def test_guardian_in_offboard_saves_the_px4_rover_and_hands_it_back_to_its_mission():
    """Set 10 as tests/test_px4_sim.py plays it by reposition, with the offboard option on."""
    from sim.guardian_pair import GuardianSimPair

    from .test_guardian_with_sim import mode_changes
    from .test_px4_sim import CAMPAIGN

    pair = GuardianSimPair.for_set(offboard_on(CAMPAIGN.guardian_for("A")), CAMPAIGN.world_for("persistent"), 10,
                                   firmware="px4")
    pair.run_until_mission_loaded()
    pair.start_delivery()
    end = pair.run_encounter()
    assert end["outcome"] == "goal"
    modes = mode_changes(pair)
    # Each take-over is Offboard, each hand-back Mission; no failsafe (Hold or Return straight after Offboard).
    assert modes[:3] == [HOLD, MISSION, OFFBOARD]
    assert all(modes[i + 1] == MISSION for i, m in enumerate(modes[:-1]) if m == OFFBOARD)
    acks = [(r.command, r.ack) for r in pair.service.commander.records if r.ack is not None]
    assert ("DO_SET_MODE OFFBOARD", "ACCEPTED") in acks and ("DO_SET_MODE MISSION", "ACCEPTED") in acks
    assert all(ack == "ACCEPTED" for _, ack in acks)
    sent = pair.guardian_sent
    assert not any(m.get_type() == "COMMAND_INT" and m.command == mavlink.MAV_CMD_DO_REPOSITION for m in sent)
    assert len([m for m in sent if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]) >= 5
