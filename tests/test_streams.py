"""Asking the autopilot for telemetry that does not arrive by itself (guardian/mavlink/streams.py)."""

from collections import Counter

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.mavlink.profiles.ardupilot_rover import PROFILE as ARDUPILOT
from guardian.mavlink.streams import StreamRequester

from .guardian_sim_pair import GuardianSimPair
from .scripted import approach, booted

POSITION = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS


def ack(result, command=mavlink.MAV_CMD_SET_MESSAGE_INTERVAL):
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, 1, 191)


class Watch:
    """A StreamRequester and the running count of what the autopilot sent, as the decoder keeps it."""

    def __init__(self, wanted, **options):
        # As the service sets it up for ArduPilot Rover: its stream groups and its hint.
        options = {"stream_groups": ARDUPILOT.stream_groups, "rates_hint": ARDUPILOT.rates_hint} | options
        self.requester = StreamRequester(wanted, **options)
        self.arrived: Counter[int] = Counter()

    def run(self, seconds, arrivals_hz=None, start=0.0, step=0.1):
        """Poll every ``step`` s, the autopilot sending each message at arrivals_hz; returns what was sent."""
        arrivals_hz = arrivals_hz or {}
        sent = []
        for k in range(int(round(seconds / step)) + 1):
            t = round(start + k * step, 9)
            for msg_id, hz in arrivals_hz.items():
                if hz and k % max(1, round(1 / (hz * step))) == 0:
                    self.arrived[msg_id] += 1
            sent += self.requester.poll(t, self.arrived)
        return sent


def test_a_missing_stream_is_asked_for_at_its_rate_and_a_flowing_one_is_left_alone():
    watch = Watch({POSITION: 10.0, STATUS: 1.0})
    requester = watch.requester
    sent = watch.run(1.05, {STATUS: 2.0})  # position silent for its 1 s window; status flowing
    (request,) = sent
    assert (request.command, request.param1, request.param2) == (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, POSITION, 1e5)
    assert (request.target_system, request.target_component) == (1, 1)
    assert requester.take_notices() == ["GLOBAL_POSITION_INT at 0.0 Hz: asking for 10 Hz"]
    requester.on_ack(ack(mavlink.MAV_RESULT_ACCEPTED))
    later = watch.run(5.0, {POSITION: 10.0, STATUS: 2.0}, start=1.1)
    assert later == []  # both arrive fast enough now
    assert any(r["kind"] == "stream_ok" and r["message"] == "GLOBAL_POSITION_INT" for r in requester.take_records())


def test_a_slow_stream_counts_as_short_and_one_request_flies_at_a_time():
    watch = Watch({POSITION: 10.0, STATUS: 1.0}, ack_timeout_s=5.0)
    requester = watch.requester
    first = watch.run(2.05, {POSITION: 2.0})  # position at 2 Hz (under half of 10), status silent
    assert [m.param1 for m in first] == [POSITION]  # the status request waits for the position ACK
    assert requester.on_ack(ack(mavlink.MAV_RESULT_ACCEPTED)) == []
    (second,) = requester.poll(2.1, watch.arrived)
    assert (second.param1, second.param2) == (STATUS, 1e6)


def test_old_firmware_without_set_message_interval_gets_request_data_stream():
    watch = Watch({POSITION: 10.0})
    requester = watch.requester
    watch.run(1.05)
    (fallback,) = requester.on_ack(ack(mavlink.MAV_RESULT_UNSUPPORTED))
    assert fallback.get_type() == "REQUEST_DATA_STREAM"
    assert (fallback.req_stream_id, fallback.req_message_rate, fallback.start_stop) == (
        mavlink.MAV_DATA_STREAM_POSITION, 10, 1)


def test_a_refused_stream_is_reported_and_not_asked_for_again():
    watch = Watch({POSITION: 10.0})
    requester = watch.requester
    watch.run(1.05)
    requester.take_notices()
    assert requester.on_ack(ack(mavlink.MAV_RESULT_DENIED)) == []
    assert requester.take_notices() == ["autopilot refused to stream GLOBAL_POSITION_INT: DENIED"]
    again = watch.run(10.0, start=1.1)
    assert again == []


def test_unanswered_requests_are_retried_then_given_up_with_a_notice():
    watch = Watch({POSITION: 10.0}, attempts=3, ack_timeout_s=1.0)
    requester = watch.requester
    sent = watch.run(20.0)  # nothing ever arrives and nothing answers
    assert len(sent) == 3
    notices = requester.take_notices()
    assert notices[-1] == "GLOBAL_POSITION_INT still at 0.0 Hz after 3 requests; check the port's SRn_ rates"
    assert sum(r.get("ack") == "TIMEOUT" for r in requester.take_records()) == 3


def test_other_acks_are_not_taken_for_stream_answers():
    watch = Watch({POSITION: 10.0})
    requester = watch.requester
    watch.run(1.05)
    assert requester.on_ack(ack(mavlink.MAV_RESULT_DENIED, command=mavlink.MAV_CMD_DO_SET_MODE)) == []
    assert requester.take_notices() == ["GLOBAL_POSITION_INT at 0.0 Hz: asking for 10 Hz"]  # no refusal seen


def test_the_service_asks_the_scripted_autopilot_only_for_what_it_does_not_send():
    pilot = booted(GuardianConfig())
    approach(pilot, 0.1, 4.0)  # own and drone positions at 10 Hz, no SYS_STATUS or MISSION_CURRENT
    # Asked again after each 2 s window in which they still did not come (the script never sends them).
    assert set(pilot.stream_requests) == {(STATUS, 1e6), (mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 1e6)}


def test_the_service_does_not_ask_when_told_not_to():
    pilot = booted(GuardianConfig.model_validate({"daemon": {"streams": {"request": False}}}))
    approach(pilot, 1.0, 4.0)
    assert pilot.stream_requests == []


def test_a_port_with_no_streams_is_brought_to_life_and_the_encounter_runs():
    """The sim as an ArduPilot port with SRn_* = 0: only HEARTBEAT until guardian asks."""
    from .test_guardian_with_sim import FIRST_MODEL

    pair = GuardianSimPair.for_set(FIRST_MODEL.guardian_for("A"), FIRST_MODEL.world_for("persistent"), 10,
                                   default_streams=False)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    result = pair.run_encounter()
    records = pair.service.take_records()
    asked = {r["message"] for r in records if r["kind"] == "stream_request" and r.get("ack") == "ACCEPTED"}
    assert asked == {"GLOBAL_POSITION_INT", "SYS_STATUS", "MISSION_CURRENT"}
    assert result["outcome"] == "goal"  # as with streams on (tests/test_guardian_with_sim.py, set 10) ...
    assert any(r["kind"] == "command" and r["command"] == "DO_SET_MODE GUIDED" for r in records)  # ... by protean
    assert not any(r["kind"] == "degraded" for r in records)


def test_the_parameter_hint_names_each_ardupilot_group_once_at_its_highest_rate():
    from guardian.mavlink.profiles.ardupilot_rover import parameter_hint

    assert parameter_hint({POSITION: 10.0, STATUS: 1.0, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 2.0}) == (
        "SRn_POSITION >= 10, SRn_EXT_STAT >= 2")
    assert parameter_hint({}) == ""


def test_after_a_reboot_a_stream_given_up_on_is_asked_for_again():
    watch = Watch({POSITION: 10.0}, attempts=2, ack_timeout_s=0.5)
    requester = watch.requester
    sent = watch.run(10.0)
    assert len(sent) == 2 and requester.watched[POSITION].gave_up
    requester.restart()  # the autopilot rebooted: what it was asked is forgotten
    again = watch.run(1.5, start=10.1)
    assert [m.param1 for m in again] == [POSITION]
