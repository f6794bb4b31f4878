"""ArduPilot Rover commanding: order, ACKs, retries, fallbacks, and respect for a person's mode change."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import Behaviour, GoTo, Hold, ReleaseParcel, ResumeTask
from guardian.mavlink.profiles.ardupilot_rover import POSITION_ONLY, RoverMode
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.commander import CommandingConfig, ack_addressed_to
from guardian.mavlink.profiles.ardupilot_rover import ArduPilotRoverCommander as RoverCommander
from guardian.mavlink.units import Geodetic, geodetic_from_ned

ARDUPILOT_ROVER = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_GROUND_ROVER)

HOME = Geodetic(51.5, -2.6, 10.0)
FLEE = GoTo((3.0, 4.0), 1.0, Behaviour.FLEE)


def commander(**config):
    c = RoverCommander(CommandingConfig(**config), to_global=lambda ne: geodetic_from_ned(ne[0], ne[1], 0.0, HOME))
    c.on_status(AutopilotStatus(RoverMode.AUTO, True, *ARDUPILOT_ROVER), 0.0)
    return c


def ack(command, result=mavlink.MAV_RESULT_ACCEPTED):
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, 1, 191)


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
    c.on_status(AutopilotStatus(RoverMode.GUIDED, True, *ARDUPILOT_ROVER), 0.3)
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
    c.on_status(AutopilotStatus(RoverMode.MANUAL, True, *ARDUPILOT_ROVER), 3.0)  # someone took the sticks
    assert c.overridden and any("someone else" in n for n in c.notices)
    c.apply([GoTo((6.0, 6.0), 1.0, Behaviour.PROTEAN)], 13.0, 3.5)
    c.apply([ResumeTask()], 14.0, 4.0)
    assert sent(c) == []  # no target, and no hand-back over the person's MANUAL
    assert any("leaving it as it is" in n for n in c.notices)
    assert not c.overridden  # the next threat may be handled again


def test_unanswered_command_is_resent_with_rising_confirmation_then_times_out_and_holds():
    c = commander(ack_timeout_s=0.5, ack_attempts=3, mode_evidence_s=2.5)
    c.apply([FLEE], 10.0, 0.0)
    for now in (0.5, 1.0, 1.5):
        c.poll(now)
    sends = sent(c)
    assert sends == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0, k) for k in range(3)]
    c.poll(3.9)
    assert sent(c) == []  # the heartbeats may yet show GUIDED (every ACK lost): wait mode_evidence_s
    c.poll(4.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, 4.0, 0)]  # fallback: HOLD, and no speed or target
    assert c.retry == "DO_SET_MODE GUIDED unanswered"  # ... and the flee is sent afresh after it
    assert [(r.command, r.ack, r.attempts) for r in c.records[:3]] == [
        ("DO_SET_MODE GUIDED", "TIMEOUT", 3), ("SET_POSITION_TARGET 3.00,4.00", None, 0), ("DO_CHANGE_SPEED 1", None, 0)]
    assert any("TIMEOUT" in n for n in c.notices)


def test_denied_mode_change_drops_what_depended_on_it_once_the_heartbeats_agree():
    c = commander(on_failure="report", mode_evidence_s=2.5)
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_DENIED), 0.1)
    assert sent(c) == [] and len(c.queue) == 2  # target and speed wait: an ACK alone settles nothing
    c.poll(2.6)
    assert sent(c) == [] and c.queue == type(c.queue)()
    assert c.records[0].ack == "DENIED"


def test_a_denial_the_heartbeats_contradict_is_taken_as_done():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_DENIED), 0.1)  # forged, or crossed
    c.on_status(AutopilotStatus(RoverMode.GUIDED, True, *ARDUPILOT_ROVER), 0.8)  # the mode belief: the autopilot is in GUIDED
    assert [m[0] for m in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT", mavlink.MAV_CMD_DO_CHANGE_SPEED]
    assert c.owned_mode == RoverMode.GUIDED and c.rejected["command_ack_contradicted_by_heartbeat"] == 1


def test_a_denial_then_an_acceptance_for_one_command_goes_on_as_accepted():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_DENIED), 0.1)  # a forger racing the autopilot
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)  # the autopilot's own answer
    assert [m[0] for m in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT", mavlink.MAV_CMD_DO_CHANGE_SPEED]
    assert c.rejected["command_ack_conflict"] == 1 and c.mode_request.phase == "accepted"


def test_an_acknowledged_mode_the_heartbeats_never_show_is_tried_again():
    c = commander(mode_evidence_s=2.5)
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)  # forged, say: the autopilot stays in AUTO
    c.take_outgoing()
    c.poll(2.6)
    assert c.retry == "DO_SET_MODE GUIDED not applied" and c.owned_mode is None
    assert c.rejected["mode_change_not_applied"] == 1
    c.retry = None
    c.apply([FLEE], 12.0, 2.7)  # the service resets the core's navigation: the flee goes out afresh
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0, 0)]


def feedback(c, north_east):
    place = geodetic_from_ned(north_east[0], north_east[1], 0.0, HOME)
    return mavlink.MAVLink_position_target_global_int_message(
        0, mavlink.MAV_FRAME_GLOBAL, 0xFDF8, round(place.lat_deg * 1e7), round(place.lon_deg * 1e7), 10.0,
        0, 0, 0, 0, 0, 0, 0, 0)


def test_a_guided_target_the_autopilot_does_not_echo_is_sent_again_until_it_does():
    c = commander(target_confirm_s=1.0)
    guided(c)
    c.poll(0.9)
    assert sent(c) == []
    c.poll(1.1)  # sent at 0.1 s, no POSITION_TARGET_GLOBAL_INT since
    assert [m[0] for m in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT"]
    c.on_position_target(feedback(c, (0.0, 0.0)), 1.3)  # the autopilot's old destination: not ours
    c.on_position_target(feedback(c, (3.0, 4.0)), 1.5)
    assert c.target_pending is None and c.records[1].confirmed_t == 1.5
    c.poll(5.0)
    assert sent(c) == []


def test_a_target_never_confirmed_sends_the_behaviour_afresh():
    c = commander(target_confirm_s=1.0, ack_attempts=2)
    guided(c)
    c.on_position_target(feedback(c, (0.0, 0.0)), 0.2)  # the autopilot does stream its destination
    c.poll(1.1)
    c.poll(2.2)
    assert c.retry == "SET_POSITION_TARGET 3.00,4.00 not confirmed" and c.target_set is None
    assert c.rejected["guided_target_unconfirmed"] == 1


def test_a_speed_refused_before_the_target_arrived_is_sent_again_once_it_has():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_RESULT_FAILED), 0.2)  # GUIDED still in Stop
    c.take_outgoing()
    c.on_position_target(feedback(c, (3.0, 4.0)), 0.6)
    assert sent(c) == [(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0, 0)]


def test_ack_for_another_command_is_ignored():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.take_outgoing()
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED), 0.1)
    assert c.inflight is not None and c.records[0].ack is None
    assert c.rejected["command_ack_unexpected"] == 1


def test_an_ack_is_for_guardian_only_if_its_target_fields_say_so():
    answer = mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 0, 255, 190)
    assert not ack_addressed_to(answer, 1, 191)  # the autopilot answering the ground station
    assert ack_addressed_to(ack(mavlink.MAV_CMD_DO_SET_MODE), 1, 191)
    assert ack_addressed_to(mavlink.MAVLink_command_ack_message(176, 0), 1, 191)  # an old autopilot: unset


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


def test_a_take_over_before_the_hand_back_shows_hands_back_to_the_mode_handed_back_to():
    # At 30 % loss: a degraded HOLD, telemetry back and AUTO handed back, then HOLD again before any
    # heartbeat showed AUTO. The second take-over used to save HOLD, and its hand-back sent HOLD.
    c = commander()
    c.hold_now(10.0, 0.0, "autopilot heartbeat lost for 3.0 s")
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.on_status(AutopilotStatus(RoverMode.HOLD, True, *ARDUPILOT_ROVER), 0.2)
    c.take_outgoing()
    c.apply([ResumeTask()], 11.0, 1.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, float(RoverMode.AUTO), 0)]
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 1.1)
    c.hold_now(12.0, 2.0, "autopilot heartbeat lost for 3.0 s")  # the heartbeats still say HOLD
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 2.1)
    c.take_outgoing()
    c.apply([ResumeTask()], 13.0, 3.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, float(RoverMode.AUTO), 0)]


def test_handing_back_the_mode_guardian_itself_holds_sends_nothing():
    # A degraded HOLD of a rover parked in HOLD, then telemetry back: a hand-back to HOLD would undo
    # the AUTO a person set meanwhile, before the heartbeats showed it.
    c = commander()
    c.on_status(AutopilotStatus(RoverMode.HOLD, False, *ARDUPILOT_ROVER), 0.0)
    c.hold_now(10.0, 0.0, "own-state telemetry stale")
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.take_outgoing()
    c.apply([ResumeTask()], 11.0, 1.0)
    assert sent(c) == []
    assert c.saved_mode is None and c.owned_mode is None
    c.on_status(AutopilotStatus(RoverMode.AUTO, True, *ARDUPILOT_ROVER), 2.0)  # the person's start
    assert not c.overridden


def test_the_mode_guardian_set_shown_late_while_its_next_mode_change_goes_unanswered_is_no_override():
    # At 30 % loss (bench/link.py, fast world set 2, guardian's preset): an evasion's HOLD acknowledged,
    # then GUIDED sent and never answered; the HEARTBEATs showed the HOLD only then. It used to be read
    # as a person's HOLD: guardian stood back, and the rover sat in HOLD until the encounter timed out.
    c = commander()
    c.apply([Hold(Behaviour.EVADE)], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)  # HOLD: guardian's, the heartbeats say nothing yet
    c.take_outgoing()
    c.apply([FLEE], 11.0, 1.0)
    assert sent(c) == [(mavlink.MAV_CMD_DO_SET_MODE, float(RoverMode.GUIDED), 0)]
    for k in range(1, 5):  # no answer to any attempt
        c.poll(1.0 + 0.5 * k)
    c.on_status(AutopilotStatus(RoverMode.HOLD, True, *ARDUPILOT_ROVER), 3.2)  # guardian's own HOLD, late
    assert not c.overridden and not any("someone else" in n for n in c.notices)
    c.poll(6.0)  # the unanswered GUIDED settles: the behaviour is sent again, as for any lost mode change
    assert c.retry == "DO_SET_MODE GUIDED unanswered"


def test_a_lost_first_target_is_sent_again_once_guided_is_acknowledged_without_waiting_for_a_heartbeat():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)  # GUIDED acknowledged; its HEARTBEATs lost so far
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED), 0.2)
    c.take_outgoing()  # the target went out with the speed, and was lost: no echo comes
    c.poll(1.2)
    assert [kind for kind, *_ in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT"]


def test_a_speed_refused_before_the_target_arrived_sends_the_target_again_at_once():
    c = commander()
    c.apply([FLEE], 10.0, 0.0)
    c.on_ack(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    c.take_outgoing()  # the target (lost) and the speed
    c.on_ack(ack(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_RESULT_FAILED), 0.15)  # no destination yet
    assert [kind for kind, *_ in sent(c)] == ["SET_POSITION_TARGET_GLOBAL_INT"]
    assert c.speed_after_target == 1.0  # the speed follows once the target is echoed
