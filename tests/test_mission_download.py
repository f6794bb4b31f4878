"""Mission download: the protocol's happy path, duplicates and out-of-order items, retries and timeout."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.mission import MissionDownloader

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def item(seq, mission_type=MISSION):
    return mavlink.MAVLink_mission_item_int_message(255, 191, seq, 6, 16, 0, 1, 0, 0, 0, 0, 515000000 + seq, -26000000,
                                                    0, mission_type)


def count(n, mission_type=MISSION):
    return mavlink.MAVLink_mission_count_message(255, 191, n, mission_type)


def kinds(messages):
    return [(m.get_type(), getattr(m, "seq", None)) for m in messages]


def test_download_asks_for_each_item_then_acks():
    d = MissionDownloader(MISSION)
    assert kinds(d.start(0.0)) == [("MISSION_REQUEST_LIST", None)]
    assert kinds(d.on_message(count(2), 0.1)) == [("MISSION_REQUEST_INT", 0)]
    assert kinds(d.on_message(item(0), 0.2)) == [("MISSION_REQUEST_INT", 1)]
    assert kinds(d.on_message(item(1), 0.3)) == [("MISSION_ACK", None)]
    assert d.done and [i.seq for i in d.items] == [0, 1]


def test_out_of_order_and_duplicate_items_are_ignored_and_the_request_stands():
    d = MissionDownloader(MISSION)
    d.start(0.0)
    d.on_message(count(3), 0.1)
    assert d.on_message(item(2), 0.2) == []  # out of order
    assert kinds(d.on_message(item(0), 0.3)) == [("MISSION_REQUEST_INT", 1)]
    assert d.on_message(item(0), 0.4) == []  # duplicate
    assert [i.seq for i in d.items] == [0]


def test_other_mission_types_are_not_ours():
    d = MissionDownloader(MISSION)
    d.start(0.0)
    assert d.on_message(count(2, mavlink.MAV_MISSION_TYPE_RALLY), 0.1) == []
    assert d.count is None


def test_unanswered_request_is_resent_then_fails():
    d = MissionDownloader(MISSION, timeout_s=1.0, attempts=3)
    d.start(0.0)
    assert d.poll(0.5) == []
    assert kinds(d.poll(1.0)) == [("MISSION_REQUEST_LIST", None)]
    assert kinds(d.poll(2.0)) == [("MISSION_REQUEST_LIST", None)]
    assert d.poll(3.0) == [] and d.failed == "no answer to MISSION_REQUEST_LIST after 3 tries" and not d.active


def test_refusal_fails_the_download():
    d = MissionDownloader(MISSION)
    d.start(0.0)
    d.on_message(mavlink.MAVLink_mission_ack_message(255, 191, mavlink.MAV_MISSION_DENIED, MISSION), 0.1)
    assert d.failed.startswith("autopilot refused") and not d.active


def test_empty_mission_completes():
    d = MissionDownloader(MISSION)
    d.start(0.0)
    assert kinds(d.on_message(count(0), 0.1)) == [("MISSION_ACK", None)]
    assert d.done and d.items == []


def test_a_download_that_got_no_answer_is_tried_again_and_the_rally_points_do_not_wait_for_it():
    # On a lossy link every try of one request is lost now and then (30 % each way: about 1 in 8);
    # giving up for good left the guardian without a goal or refuges for the whole encounter.
    import numpy as np

    from guardian.beliefs.places import DOWNLOAD_RETRY_S
    from guardian.config import GuardianConfig
    from guardian.service import GuardianService

    places = GuardianService(GuardianConfig(), np.random.default_rng(0)).places

    def asked(messages):
        return [(m.get_type(), m.mission_type) for m in messages]

    list_request = "MISSION_REQUEST_LIST"
    assert asked(places.start(0.0)) == [(list_request, mavlink.MAV_MISSION_TYPE_MISSION)]
    assert asked(places.poll(1.0) + places.poll(2.0)) == [(list_request, mavlink.MAV_MISSION_TYPE_MISSION)] * 2
    assert asked(places.poll(3.0)) == [(list_request, mavlink.MAV_MISSION_TYPE_RALLY)]  # the mission failed
    assert any("trying again" in text for text, _ in places.take_notices())
    for t in (4.0, 5.0, 6.0):  # the rally download gets no answer either, and fails in turn
        places.poll(t)
    assert asked(places.poll(3.0 + DOWNLOAD_RETRY_S)) == [(list_request, mavlink.MAV_MISSION_TYPE_MISSION)]
