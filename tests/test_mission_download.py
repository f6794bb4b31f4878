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
