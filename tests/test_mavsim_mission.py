"""The mission protocol as the simulated autopilot speaks it: upload, download, clear, and the edge cases."""

import pytest
from mavsim_support import Gcs, autopilot, lat_lon_of, of_type

from sim.link import Codec, mavlink
from sim.mission import MISSION, RALLY, RESEND_S, UPLOAD_TIMEOUT_S

M = mavlink


def count(n, mission_type=MISSION):
    return M.MAVLink_mission_count_message(1, 1, n, mission_type)


def item(seq, lat, lon, command=M.MAV_CMD_NAV_WAYPOINT, mission_type=MISSION, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
         params=(0.0, 0.0, 0.0, 0.0), z=0.0, current=0):
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, command, current, 1, *params, lat, lon, z, mission_type)


def request(seq, mission_type=MISSION):
    return M.MAVLink_mission_request_int_message(1, 1, seq, mission_type)


def download(gcs, mission_type=MISSION):
    (n,) = of_type(gcs.send(M.MAVLink_mission_request_list_message(1, 1, mission_type)), "MISSION_COUNT")
    items = []
    for seq in range(n.count):
        (it,) = of_type(gcs.send(request(seq, mission_type)), "MISSION_ITEM_INT")
        items.append(it)
    return items


def acks(replies):
    return [m.type for m in of_type(replies, "MISSION_ACK")]


def requested(replies):
    return [m.seq for m in of_type(replies, "MISSION_REQUEST_INT")]


@pytest.fixture
def gcs():
    return Gcs(autopilot())


def upload(gcs, items, mission_type=MISSION):
    replies = gcs.send(count(len(items), mission_type))
    for it in items:
        assert requested(replies) == [it.seq]
        replies = gcs.send(it)
    return replies


def test_goal_preloaded_as_mission_and_refuge_as_rally_point(gcs):
    ap = gcs.ap
    home_item, goal_item = download(gcs)
    assert home_item.frame == M.MAV_FRAME_GLOBAL and home_item.seq == 0  # ArduPilot keeps home in slot 0
    assert (goal_item.x, goal_item.y) == lat_lon_of(ap, *ap.scenario.goal)
    assert goal_item.command == M.MAV_CMD_NAV_WAYPOINT
    (rally,) = download(gcs, RALLY)
    assert rally.command == M.MAV_CMD_NAV_RALLY_POINT and rally.mission_type == RALLY
    assert (rally.x, rally.y) == lat_lon_of(ap, *ap.scenario.refuge)


def test_upload_then_download_echoes_every_field(gcs):
    ap = gcs.ap
    lat, lon = lat_lon_of(ap, 2.0, 1.0)
    sent = [item(0, lat, lon, z=1.5),
            item(1, 0, 0, command=M.MAV_CMD_DO_CHANGE_SPEED, frame=M.MAV_FRAME_MISSION, params=(1.0, 0.8, -1.0, 0.0)),
            item(2, *lat_lon_of(ap, 3.0, 4.0), params=(0.0, 0.3, 0.0, float("nan")))]
    assert acks(upload(gcs, sent)) == [M.MAV_MISSION_ACCEPTED]
    got = download(gcs)
    fields = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "x", "y", "z",
              "mission_type")
    on_wire = [Codec().decode(Codec().encode(m, 255, 190))[0] for m in sent]  # float32 fields, as sent
    assert [[getattr(m, f) for f in fields] for m in got] == [[getattr(m, f) for f in fields] for m in on_wire]


def test_out_of_order_item_is_refused_and_upload_goes_on(gcs):
    ap = gcs.ap
    a, b = item(0, *lat_lon_of(ap, 1, 1)), item(1, *lat_lon_of(ap, 2, 2))
    assert requested(gcs.send(count(2))) == [0]
    assert acks(gcs.send(b)) == [M.MAV_MISSION_INVALID_SEQUENCE]  # seq 1 before seq 0
    assert requested(gcs.send(a)) == [1]
    assert acks(gcs.send(a)) == [M.MAV_MISSION_INVALID_SEQUENCE]  # a duplicate of the previous item
    assert acks(gcs.send(b)) == [M.MAV_MISSION_ACCEPTED]
    assert [m.seq for m in download(gcs)] == [0, 1]


def test_download_answers_requests_in_any_order(gcs):
    (n,) = of_type(gcs.send(M.MAVLink_mission_request_list_message(1, 1, MISSION)), "MISSION_COUNT")
    assert n.count == 2
    assert [m.seq for m in of_type(gcs.send(request(1)), "MISSION_ITEM_INT")] == [1]
    assert [m.seq for m in of_type(gcs.send(request(0)), "MISSION_ITEM_INT")] == [0]
    assert acks(gcs.send(request(5))) == [M.MAV_MISSION_INVALID_SEQUENCE]


def test_float_request_gets_float_item(gcs):
    replies = gcs.send(M.MAVLink_mission_request_message(1, 1, 1, MISSION))
    (it,) = of_type(replies, "MISSION_ITEM")
    assert it.x == pytest.approx(lat_lon_of(gcs.ap, *gcs.ap.scenario.goal)[0] * 1e-7, abs=1e-5)  # float32 degrees


def test_unanswered_request_is_resent_then_upload_times_out_keeping_the_old_mission(gcs):
    ap = gcs.ap
    before = download(gcs)
    gcs.send(count(2))
    assert requested(gcs.send(item(0, *lat_lon_of(ap, 1, 1)))) == [1]
    resent = gcs.advance(RESEND_S + 0.15)
    assert requested(resent) == [1]
    rest = gcs.advance(UPLOAD_TIMEOUT_S)
    assert acks(rest) == [M.MAV_MISSION_OPERATION_CANCELLED]
    assert [(m.x, m.y) for m in download(gcs)] == [(m.x, m.y) for m in before]  # atomic: old mission kept


def test_second_uploader_is_denied(gcs):
    gcs.send(count(2))
    other = Gcs(gcs.ap, sysid=254)
    other.now = gcs.now
    assert acks(other.send(count(1))) == [M.MAV_MISSION_DENIED]
    assert acks(other.send(M.MAVLink_mission_request_list_message(1, 1, MISSION))) == [M.MAV_MISSION_DENIED]


def test_invalid_latitude_aborts_the_upload(gcs):
    before = download(gcs)
    gcs.send(count(1))
    assert acks(gcs.send(item(0, 95 * 10**7, 0))) == [M.MAV_MISSION_INVALID_PARAM5_X]
    assert acks(gcs.send(item(0, 1, 1))) == [M.MAV_MISSION_ERROR]  # no upload in progress any more
    assert len(download(gcs)) == len(before)


def test_clear_all_per_type_and_while_uploading(gcs):
    assert acks(gcs.send(M.MAVLink_mission_clear_all_message(1, 1, MISSION))) == [M.MAV_MISSION_ACCEPTED]
    assert download(gcs) == []
    assert len(download(gcs, RALLY)) == 1  # rally points untouched
    gcs.send(count(1, RALLY))
    assert acks(gcs.send(M.MAVLink_mission_clear_all_message(1, 1, RALLY))) == [M.MAV_MISSION_ERROR]


def test_too_many_items_and_unknown_type(gcs):
    assert acks(gcs.send(count(5000))) == [M.MAV_MISSION_NO_SPACE]
    assert acks(gcs.send(count(1, 7))) == [M.MAV_MISSION_UNSUPPORTED]


def test_upload_of_zero_items_clears(gcs):
    assert acks(gcs.send(count(0))) == [M.MAV_MISSION_ACCEPTED]
    assert download(gcs) == []


def test_upload_rally_points(gcs):
    ap = gcs.ap
    pts = [item(i, *lat_lon_of(ap, -i, i), command=M.MAV_CMD_NAV_RALLY_POINT, mission_type=RALLY) for i in range(3)]
    assert acks(upload(gcs, pts, RALLY)) == [M.MAV_MISSION_ACCEPTED]
    assert [(m.x, m.y) for m in download(gcs, RALLY)] == [(p.x, p.y) for p in pts]
