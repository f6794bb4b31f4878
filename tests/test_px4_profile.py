"""The PX4 rover command profile: custom_mode packing, the command sequences, PX4's ACKs, the service choosing it.

The expected numbers are written here from PX4's own (px4_custom_mode.h, Commander.cpp, navigator_main.cpp,
common.xml), not taken from guardian, so a wrong number in the profile fails.
"""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.events import Behaviour, GoTo, Hold, ResumeTask
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.commander import CommandingConfig
from guardian.mavlink.profiles import choose_profile, unsupported_autopilot
from guardian.mavlink.profiles.px4_rover import (
    Px4RoverCommander, mode_name, pack_custom_mode, ro_speed_lim_problem, unpack_custom_mode)
from guardian.mavlink.units import Geodetic, geodetic_from_ned
from guardian.service import GuardianService

from .scripted import ScriptedAutopilot, approach

PX4_ROVER = (12, 10)  # MAV_AUTOPILOT_PX4, MAV_TYPE_GROUND_ROVER
# PX4's custom_mode values: main mode in bits 16-23, sub mode in bits 24-31 (px4_custom_mode.h).
HOLD, MISSION, RTL, MANUAL, OFFBOARD = 0x03040000, 0x04040000, 0x05040000, 0x00010000, 0x00060000
HOME = Geodetic(51.5, -2.6, 10.0)
FLEE = GoTo((3.0, 4.0), 1.5, Behaviour.FLEE)
INT32_MAX = 2**31 - 1


def test_custom_mode_packs_and_unpacks_as_px4_does():
    assert pack_custom_mode(4, 3) == HOLD == 50593792
    assert pack_custom_mode(4, 4) == MISSION == 67371008
    assert pack_custom_mode(4, 5) == RTL == 84148224
    assert pack_custom_mode(1) == MANUAL and pack_custom_mode(6) == OFFBOARD
    assert unpack_custom_mode(HOLD) == (4, 3) and unpack_custom_mode(OFFBOARD) == (6, 0)
    assert [mode_name(m) for m in (HOLD, MISSION, RTL, MANUAL)] == ["HOLD", "MISSION", "RTL", "MANUAL"]
    assert mode_name(pack_custom_mode(4, 11)) == "PX4 mode 4/11"  # an external mode guardian does not know


def test_the_service_picks_the_profile_from_autopilot_and_type():
    assert choose_profile(*PX4_ROVER).name == "PX4 rover"
    assert choose_profile(3, 10).name == "ArduPilot Rover"
    assert choose_profile(12, 2) is None  # a PX4 quadrotor: no profile
    assert unsupported_autopilot(AutopilotStatus(0, True, 12, 2)) == "PX4 QUADROTOR"


def commander(**config):
    c = Px4RoverCommander(CommandingConfig(**config), to_global=lambda ne: geodetic_from_ned(ne[0], ne[1], 0.0, HOME))
    c.on_status(AutopilotStatus(MISSION, True, *PX4_ROVER), 0.0)
    return c


def ack(command, result=mavlink.MAV_RESULT_ACCEPTED):
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, 1, 191)


def sent(c):
    return c.take_outgoing()


def reposition_fields(m):
    return (m.get_type(), m.frame, m.command, m.param1, m.param2, m.x, m.y)


def fleeing(c):
    """Take over from Mission and drive to FLEE's target: Hold, then the reposition, both acknowledged."""
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.on_status(AutopilotStatus(HOLD, True, *PX4_ROVER), 0.2)
    c.on_ack(ack(mavlink.MAV_CMD_DO_REPOSITION), 0.2)
    c.take_outgoing()


def test_flee_is_hold_then_a_reposition_as_command_int_in_global_int_with_the_change_mode_flag():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    (mode,) = sent(c)  # nothing else until Hold is acknowledged
    assert (mode.get_type(), mode.command, mode.param1, mode.param2, mode.param3) == (
        "COMMAND_LONG", 176, 1.0, 4.0, 3.0)  # DO_SET_MODE, custom mode enabled, AUTO, LOITER
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    (reposition,) = sent(c)
    place = geodetic_from_ned(3.0, 4.0, 0.0, HOME)
    assert reposition_fields(reposition) == (
        "COMMAND_INT", 5, 192, 1.5, 1.0, round(place.lat_deg * 1e7), round(place.lon_deg * 1e7))
    assert math.isnan(reposition.param4) and math.isnan(reposition.z)  # yaw and altitude unchanged
    c.on_ack(ack(mavlink.MAV_CMD_DO_REPOSITION), 0.2)
    assert c.saved_mode == MISSION and c.owned_mode == HOLD
    assert [(r.command, r.ack) for r in c.records] == [("DO_SET_MODE HOLD", "ACCEPTED"),
                                                       ("DO_REPOSITION 3.00,4.00 at 1.5", "ACCEPTED")]


def test_a_new_speed_is_a_new_reposition_and_no_do_change_speed():
    c = commander()
    fleeing(c)
    c.apply([GoTo((3.0, 4.0), 0.8, Behaviour.FLEE)], 11.0, 1.0)
    (again,) = sent(c)
    assert (again.command, again.param1, again.param2) == (192, 0.8, 1.0)
    c.apply([GoTo((3.0, 4.0), 0.8, Behaviour.FLEE)], 11.5, 1.5)
    assert sent(c) == []  # nothing changed: nothing sent


def test_the_target_is_confirmed_by_position_target_global_int():
    c = commander(target_confirm_s=1.0)
    fleeing(c)
    step_target = c.target_pending.target
    c.on_position_target(mavlink.MAVLink_position_target_global_int_message(
        0, 5, 0x0DF8, step_target[0], step_target[1], 0, 0, 0, 0, 0, 0, 0, 0, 0), 0.5)
    assert c.target_pending is None and c.records[-1].confirmed_t == 0.5


def test_thanatosis_in_hold_is_an_all_nan_reposition_that_stops_the_rover():
    c = commander()
    fleeing(c)
    c.apply([Hold()], 12.0, 2.0)
    (stop,) = sent(c)
    assert (stop.get_type(), stop.command, stop.frame, stop.param2, stop.x, stop.y) == (
        "COMMAND_INT", 192, 5, 1.0, INT32_MAX, INT32_MAX)
    assert math.isnan(stop.param1) and math.isnan(stop.param4) and math.isnan(stop.z)


def test_thanatosis_from_mission_is_a_mode_change_to_hold():
    c = commander()
    c.apply([Hold()], 12.0, 2.0)
    (mode,) = sent(c)
    assert (mode.command, mode.param2, mode.param3) == (176, 4.0, 3.0)


def test_hand_back_resumes_the_mission_with_do_set_mode_never_mission_start():
    c = commander()
    fleeing(c)
    c.apply([ResumeTask()], 13.0, 3.0)
    (mode,) = sent(c)
    assert (mode.command, mode.param1, mode.param2, mode.param3) == (176, 1.0, 4.0, 4.0)
    assert all(r.command != "MISSION_START" for r in c.records)


def test_no_hand_back_over_a_person_who_took_the_rover():
    c = commander()
    fleeing(c)
    c.on_status(AutopilotStatus(MANUAL, True, *PX4_ROVER), 3.0)
    c.apply([ResumeTask()], 14.0, 4.0)
    assert sent(c) == [] and any("leaving it as it is" in n for n in c.notices)


@pytest.mark.parametrize("on_failure, fallback", [("hold", [(176, 4.0, 3.0)]), ("report", [])])
def test_temporarily_rejected_is_a_refusal_that_falls_back_as_configured(on_failure, fallback):
    c = commander(on_failure=on_failure, mode_evidence_s=2.5)
    fleeing(c)
    c.apply([ResumeTask()], 13.0, 3.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), 3.1)  # no valid mission
    assert c.records[-1].ack == "TEMPORARILY_REJECTED"
    c.poll(5.7)  # the heartbeats still show Hold: the refusal stands
    assert [(m.command, m.param2, m.param3) for m in sent(c)] == fallback


def test_a_refused_reposition_is_sent_again_by_the_next_goto():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_RESULT_UNSUPPORTED), 0.2)  # an older build
    assert any("UNSUPPORTED" in n for n in c.notices)
    c.apply([FLEE], 10.5, 0.5)
    assert [m.command for m in sent(c)] == [192]


def test_a_non_positive_ro_speed_lim_is_reported():
    assert ro_speed_lim_problem(2.5) is None
    assert "RO_SPEED_LIM is -1" in ro_speed_lim_problem(-1.0)


def px4_booted():
    """A service beside a scripted PX4 rover: Mission mode, PX4's mission numbering (the goal is item 0)."""
    pilot = ScriptedAutopilot(GuardianService(GuardianConfig().with_configuration("B"), np.random.default_rng(1)),
                              *PX4_ROVER)
    pilot.mode = MISSION
    pilot.boot(home_item=False)
    return pilot


def test_the_service_commands_a_px4_rover_through_its_profile():
    pilot = px4_booted()
    service = pilot.service
    assert service.profile.name == "PX4 rover" and service.advisory is None
    assert service.core.goal is not None
    sent_ = approach(pilot, 1.0, 16.0, until_command=True)
    commands = [(m.command, m.param2, m.param3) for m in sent_ if m.get_type() == "COMMAND_LONG"
                and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert commands == [(176, 4.0, 3.0)]
    assert not any(r["kind"] == "advisory" for r in service.take_records())


def test_the_service_reads_ro_speed_lim_and_check_reports_a_non_positive_one():
    from guardian.check import readiness

    pilot = px4_booted()
    # Asked at the first poll after the HEARTBEAT (during boot), and again a second later while unanswered.
    asked = [m for m in pilot.poll(1.0) if m.get_type() == "PARAM_REQUEST_READ"]
    assert [(m.param_id, m.param_index) for m in asked] == [("RO_SPEED_LIM", -1)]
    answer = pilot.send(mavlink.MAVLink_param_value_message(b"RO_SPEED_LIM", -1.0, mavlink.MAV_PARAM_TYPE_REAL32,
                                                            200, 100))
    assert any(m.get_type() == "STATUSTEXT" and "RO_SPEED_LIM" in m.text for m in answer)
    report = readiness(pilot.service, 2.0)
    assert report["settings"] == {"RO_SPEED_LIM": -1.0}
    assert any("RO_SPEED_LIM is -1" in p for p in report["problems"])
    assert report["autopilot"].startswith("PX4 rover, armed, MISSION, ")


def test_ardupilot_reads_no_settings():
    from .scripted import booted

    pilot = booted(GuardianConfig().with_configuration("B"))
    assert pilot.service.parameters is None
    assert not any(m.get_type() == "PARAM_REQUEST_READ" for m in pilot.poll(1.0))
