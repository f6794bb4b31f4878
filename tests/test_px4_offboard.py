"""guardian's PX4 offboard option: GoTo behaviours in Offboard with a setpoint stream, and what it depends on.

PX4's numbers are written here from PX4's source: Offboard is main mode 6 (px4_custom_mode.h); PX4 reads a
SET_POSITION_TARGET_GLOBAL_INT position only with x, y and z all set (mavlink_receiver.cpp); COM_OF_LOSS_T and
COM_OBL_RC_ACT as commander_params.c defines them.
"""

import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.events import Behaviour, GoTo, Hold, ResumeTask
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.parameters import decode_param_value, encode_param_value
from guardian.mavlink.setpoint_stream import SetpointStream
from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned
from guardian.service import GuardianService

from .scripted import ScriptedAutopilot
from .test_px4_profile import FLEE, HOLD, HOME, MISSION, OFFBOARD, PX4_ROVER, RTL, ack
from .test_px4_profile import commander as px4_commander
POLL_S = 0.1  # guardian's service polls on a 100 ms grid (guardian/polling.py)


def commander(**config):
    """The PX4 profile's commander with the offboard option on, taking over from Mission."""
    return px4_commander(**{"offboard": True, "setpoint_period_s": 0.2, **config})


def setpoints(messages):
    return [m for m in messages if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]


def mode_changes(messages):
    return [(m.param1, m.param2, m.param3) for m in messages
            if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_DO_SET_MODE]


def polled(c, start, end):
    """Poll on the service's grid from ``start`` to ``end``; (time, message) for everything sent."""
    out = []
    for k in range(round((end - start) / POLL_S) + 1):
        t = round(start + k * POLL_S, 6)
        c.poll(t)
        out += [(t, m) for m in c.take_outgoing()]
    return out


def in_offboard(c):
    """Flee from Mission: the setpoint and DO_SET_MODE Offboard, accepted and shown."""
    c.apply([FLEE], 10.0, 0.0)
    first = c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.05)
    c.on_status(AutopilotStatus(OFFBOARD, True, *PX4_ROVER), 0.1)
    return first


def test_flee_streams_a_setpoint_first_then_switches_to_offboard():
    c = commander()
    first = in_offboard(c)
    assert [m.get_type() for m in first] == ["SET_POSITION_TARGET_GLOBAL_INT", "COMMAND_LONG"]
    assert mode_changes(first) == [(1.0, 6.0, 0.0)]  # custom-mode flag, main mode Offboard
    (sp,) = setpoints(first)
    target = geodetic_from_ned(3.0, 4.0, 0.0, HOME)
    assert (sp.lat_int, sp.lon_int) == (degE7_from_deg(target.lat_deg), degE7_from_deg(target.lon_deg))
    assert sp.coordinate_frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and sp.alt == 0.0
    assert sp.type_mask & 0b111 == 0  # x, y and z given: PX4 takes a position only with all three
    assert sp.type_mask & 0b111111000 == 0b111111000  # velocity and acceleration ignored
    assert (sp.target_system, sp.target_component) == (1, 1)
    assert c.owned_mode == OFFBOARD


def test_the_stream_keeps_above_2_hz_while_guardian_owns_offboard():
    c = commander()
    in_offboard(c)
    times = [0.0] + [t for t, m in polled(c, 0.1, 10.0) if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    gaps = np.diff(times)
    assert len(times) >= 2 * 10 + 1 and (len(times) - 1) / (times[-1] - times[0]) > 2.0
    assert gaps.max() <= 0.2 + 1e-9  # 5 Hz asked on a 10 Hz poll: every other poll


def test_a_rate_the_poll_grid_does_not_divide_keeps_its_average_and_its_gaps_short():
    stream = SetpointStream(1 / 2.5, lambda target: target)
    times = [0.0] if stream.aim((1, 2), 0.0) else []
    times += [round(k * POLL_S, 6) for k in range(1, 101) if stream.due(round(k * POLL_S, 6))]
    assert len(times) - 1 == pytest.approx(2.5 * 10, abs=1) and np.diff(times).max() <= 0.5 + 1e-9


def test_a_new_target_turns_the_stream_at_once_and_speed_is_not_a_new_setpoint():
    c = commander()
    in_offboard(c)
    c.apply([GoTo((-2.0, 6.0), 1.5, Behaviour.PROTEAN)], 10.5, 0.13)
    (sp,) = setpoints(c.take_outgoing())
    target = geodetic_from_ned(-2.0, 6.0, 0.0, HOME)
    assert (sp.lat_int, sp.lon_int) == (degE7_from_deg(target.lat_deg), degE7_from_deg(target.lon_deg))
    c.apply([GoTo((-2.0, 6.0), 2.5, Behaviour.PROTEAN)], 10.6, 0.14)
    assert c.take_outgoing() == []  # in Offboard already, same target: no mode change, nothing extra
    assert [r.command for r in c.records].count("SET_POSITION_TARGET stream -2.00,6.00") == 1


def test_the_stream_stops_on_hand_back_and_mission_resumes_by_do_set_mode():
    c = commander()
    in_offboard(c)
    polled(c, 0.1, 2.0)
    c.apply([ResumeTask()], 14.0, 2.05)
    out = c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 2.08)
    c.on_status(AutopilotStatus(MISSION, True, *PX4_ROVER), 2.09)
    out += [m for _, m in polled(c, 2.1, 6.0)]
    assert mode_changes(out) == [(1.0, 4.0, 4.0)] and setpoints(out) == []
    assert not c.overridden


def test_the_stream_stops_on_thanatosis_and_hold_is_a_mode_change():
    c = commander()
    in_offboard(c)
    c.apply([Hold(Behaviour.THANATOSIS)], 11.0, 0.5)
    out = c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.55)
    c.on_status(AutopilotStatus(HOLD, True, *PX4_ROVER), 0.58)
    out += [m for _, m in polled(c, 0.6, 4.0)]
    assert mode_changes(out) == [(1.0, 4.0, 3.0)] and setpoints(out) == []


def test_a_hand_back_to_hold_from_offboard_is_a_mode_change_guardian_follows():
    c = commander()
    c.on_status(AutopilotStatus(HOLD, True, *PX4_ROVER), 0.0)  # parked in Hold when the threat came
    in_offboard(c)
    c.apply([ResumeTask()], 14.0, 2.0)
    assert mode_changes(c.take_outgoing()) == [(1.0, 4.0, 3.0)]
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 2.1)
    c.on_status(AutopilotStatus(HOLD, True, *PX4_ROVER), 2.2)
    assert not c.overridden and not any("someone else" in n for n in c.notices)


@pytest.mark.parametrize("on_failure, fallback", [("hold", [(1.0, 4.0, 3.0)]), ("report", [])])
def test_offboard_temporarily_rejected_stops_the_stream_and_falls_back_as_configured(on_failure, fallback):
    c = commander(on_failure=on_failure, mode_evidence_s=2.5)
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), 0.05)  # e.g. disarmed
    assert c.records[-1].ack == "TEMPORARILY_REJECTED"
    out = [m for _, m in polled(c, 0.1, 3.0)]  # the heartbeats still show Mission: the refusal stands
    # One fallback, Hold (resent unanswered after the RTO the refusal's quick ACK measured: 0.2 s, not 0.5)
    assert list(dict.fromkeys(mode_changes(out))) == fallback
    assert len(setpoints(out)) <= 12  # streamed only while the refusal was being settled (2.5 s) ...
    assert setpoints([m for _, m in polled(c, 3.1, 5.0)]) == []  # ... then stopped


def test_px4_leaving_offboard_by_itself_makes_guardian_stand_back_and_stop_streaming():
    c = commander()
    in_offboard(c)
    polled(c, 0.1, 1.0)
    c.on_status(AutopilotStatus(RTL, True, *PX4_ROVER), 1.05)  # the offboard-loss failsafe, or a person
    assert c.overridden and setpoints([m for _, m in polled(c, 1.1, 3.0)]) == []
    c.apply([FLEE], 12.0, 3.05)
    assert c.take_outgoing() == []  # guardian stays out of the way until the threat clears


def test_integer_parameters_round_trip_bytewise_as_px4_sends_them():
    for value in (0, 1, 5, -1, 2**31 - 1, -(2**31)):
        wire = encode_param_value(value, mavlink.MAV_PARAM_TYPE_INT32, bytewise=True)
        assert struct.pack("<f", wire) == struct.pack("<i", value)  # the integer's own bytes in the float
        assert decode_param_value(wire, mavlink.MAV_PARAM_TYPE_INT32, bytewise=True) == value
    assert decode_param_value(struct.unpack("<f", bytes([7, 0, 0, 0]))[0], mavlink.MAV_PARAM_TYPE_UINT8, True) == 7
    # ArduPilot's C cast: the value itself in the float.
    assert encode_param_value(5, mavlink.MAV_PARAM_TYPE_INT32, bytewise=False) == 5.0
    assert decode_param_value(5.0, mavlink.MAV_PARAM_TYPE_INT32, bytewise=False) == 5.0
    assert decode_param_value(2.5, mavlink.MAV_PARAM_TYPE_REAL32, bytewise=True) == 2.5
    assert decode_param_value(0.0, mavlink.MAV_PARAM_TYPE_INT64, bytewise=True) is None  # 8 bytes do not fit


def offboard_service():
    config = GuardianConfig().with_configuration("B")
    daemon = config.daemon
    commands = daemon.commands.model_copy(update={"px4": daemon.commands.px4.model_copy(update={"offboard": True})})
    config = config.model_copy(update={"daemon": daemon.model_copy(update={"commands": commands})})
    pilot = ScriptedAutopilot(GuardianService(config, np.random.default_rng(1)), *PX4_ROVER)
    pilot.mode = MISSION
    pilot.boot(home_item=False)
    return pilot


def param_value(name, value, param_type):
    return mavlink.MAVLink_param_value_message(name.encode(), encode_param_value(value, param_type, True), param_type,
                                               300, 1)


def test_with_offboard_on_check_reads_com_of_loss_t_and_com_obl_rc_act_bytewise():
    from guardian.check import readiness

    pilot = offboard_service()
    asked = [m.param_id for m in pilot.poll(1.0) if m.get_type() == "PARAM_REQUEST_READ"]
    assert sorted(asked) == ["COM_OBL_RC_ACT", "COM_OF_LOSS_T", "RO_SPEED_LIM"]
    pilot.send(param_value("RO_SPEED_LIM", 2.0, mavlink.MAV_PARAM_TYPE_REAL32))
    pilot.send(param_value("COM_OF_LOSS_T", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))  # PX4's default
    said = pilot.send(param_value("COM_OBL_RC_ACT", 3, mavlink.MAV_PARAM_TYPE_INT32))  # Return, sent bytewise
    assert any(m.get_type() == "STATUSTEXT" and "COM_OBL_RC_ACT" in m.text for m in said)
    report = readiness(pilot.service, 2.0)
    assert report["settings"] == {"RO_SPEED_LIM": 2.0, "COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 3.0}
    assert [p for p in report["problems"] if "COM_" in p] == [
        "COM_OBL_RC_ACT is 3 (Return mode): if guardian's Offboard setpoints stop, PX4 drives the rover home by"
        " itself, threat or not; 5 (Hold) stops it"]


def test_the_offboard_loss_actions_that_stop_the_rover_are_no_problem():
    from guardian.mavlink.profiles.px4_rover import com_obl_rc_act_problem

    assert [a for a in range(8) if com_obl_rc_act_problem(float(a)) is not None] == [3]


def test_a_com_of_loss_t_shorter_than_two_setpoints_is_a_problem():
    from guardian.mavlink.profiles.px4_rover import com_of_loss_t_problem

    assert com_of_loss_t_problem(1.0, 0.2) is None
    assert "one lost setpoint" in com_of_loss_t_problem(0.3, 0.2)
    assert "never" in com_of_loss_t_problem(0.0, 0.2)


def test_with_offboard_off_only_ro_speed_lim_is_read():
    from .test_px4_profile import px4_booted

    asked = [m.param_id for m in px4_booted().poll(1.0) if m.get_type() == "PARAM_REQUEST_READ"]
    assert asked == ["RO_SPEED_LIM"]
