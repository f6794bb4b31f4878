"""ArduPilot Rover commanding: order, ACKs, retries, fallbacks, and respect for a person's mode change."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import Behaviour, GoTo, Hold, ReleaseParcel, ResumeTask
from guardian.mavlink.ardupilot import POSITION_ONLY, RoverMode
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.commander import CommandingConfig, RoverCommander
from guardian.mavlink.units import Geodetic, geodetic_from_ned

HOME = Geodetic(51.5, -2.6, 10.0)
FLEE = GoTo((3.0, 4.0), 1.0, Behaviour.FLEE)


def commander(**config):
    c = RoverCommander(CommandingConfig(**config), to_global=lambda ne: geodetic_from_ned(ne[0], ne[1], 0.0, HOME))
    c.on_status(AutopilotStatus(RoverMode.AUTO, True), 0.0)
    return c


def ack(command, result=mavlink.MAV_RESULT_ACCEPTED):
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, 255, 191)


def sent(c):
    out = []
    for m in c.take_outgoing():
        if m.get_type() == "COMMAND_LONG":
            out.append((m.command, m.param2, m.confirmation))
        else:
            out.append((m.get_type(), m.type_mask, m.lat_int, m.lon_int))
    return out


def test_flee_sets_guided_then_target_then_speed_after_the_mode_ack():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0, 0)]  # nothing else until GUIDED is acknowledged
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    place = geodetic_from_ned(3.0, 4.0, 0.0, HOME)
    assert sent(c) == [("SET_POSITION_TARGET_GLOBAL_INT", POSITION_ONLY, round(place.lat_deg * 1e7), round(place.lon_deg * 1e7)),
                       (mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0, 0)]
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED), 0.2)
    assert c.saved_mode == RoverMode.AUTO and c.owned_mode == RoverMode.GUIDED
    assert [(r.command, r.ack) for r in c.records] == [
        ("DO_SET_MODE GUIDED", "ACCEPTED"), ("SET_POSITION_TARGET 3.00,4.00", None), ("DO_CHANGE_SPEED 1", "ACCEPTED")]


def guided(c):
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED), 0.2)
    c.on_status(AutopilotStatus(RoverMode.GUIDED, True), 0.3)
    c.take_outgoing()


def test_a_moved_target_sends_only_the_target():
    c = commander()
    guided(c)
    c.apply([GoTo((5.0, 5.0), 1.0, Behaviour.PROTEAN)], 11.0, 1.0)
    assert [m[0] for m in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT"]


def test_resume_hands_back_the_mode_taken_over():
    c = commander()
    guided(c)
    c.apply([ResumeTask()], 12.0, 2.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, 10.0, 0)]
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 2.1)
    assert c.saved_mode is None and c.owned_mode is None


def test_a_person_changing_the_mode_is_respected():
    c = commander()
    guided(c)
    c.on_status(AutopilotStatus(RoverMode.MANUAL, True), 3.0)  # someone took the sticks
    assert c.overridden and any("someone else" in n for n in c.notices)
    c.apply([GoTo((6.0, 6.0), 1.0, Behaviour.PROTEAN)], 13.0, 3.5)
    c.apply([ResumeTask()], 14.0, 4.0)
    assert sent(c) == []  # no target, and no hand-back over the person's MANUAL
    assert any("leaving it as it is" in n for n in c.notices)
    assert not c.overridden  # the next threat may be handled again


def test_unanswered_command_is_resent_with_rising_confirmation_then_times_out_and_holds():
    c = commander(ack_timeout_s=0.5, ack_attempts=3)
    c.apply([FLEE], 10.0, 0.0)
    for now in (0.5, 1.0, 1.5):
        c.poll(now)
    sends = sent(c)
    assert sends[:3] == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0, k) for k in range(3)]
    assert sends[3] == (mavlink.MAV_CMD_DO_SET_MODE, 4.0, 0)  # fallback: HOLD, and no speed or target
    assert [(r.command, r.ack, r.attempts) for r in c.records[:3]] == [
        ("DO_SET_MODE GUIDED", "TIMEOUT", 3), ("SET_POSITION_TARGET 3.00,4.00", None, 0), ("DO_CHANGE_SPEED 1", None, 0)]
    assert any("TIMEOUT" in n for n in c.notices)


def test_denied_mode_change_drops_what_depended_on_it():
    c = commander(on_failure="report")
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_DENIED), 0.1)
    assert sent(c) == [] and c.queue == type(c.queue)()
    assert c.records[0].ack == "DENIED"


def test_ack_for_another_command_is_ignored():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED), 0.1)
    assert c.inflight is not None and c.records[0].ack is None


def test_hold_and_parcel_release():
    c = commander()
    c.apply([Hold(), ReleaseParcel()], 10.0, 0.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, 4.0, 0)]
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    gripper = sent(c)
    assert gripper == [(mavlink.MAV_CMD_DO_GRIPPER, 0.0, 0)]  # param2 = GRIPPER_ACTION_RELEASE


def test_no_home_means_no_target_no_speed_and_a_notice():
    c = RoverCommander(CommandingConfig(), to_global=lambda ne: None)
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    assert [m.get_type() for m in c.take_outgoing()] == ["COMMAND_LONG"]  # the mode change only
    assert any("no home position" in n for n in c.notices)
