"""Telemetry and decision logs: standard .tlog layout, and every good record survives damage."""

import io
import json
import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from guardian.logs.decisions import DecisionLog, read_decisions  # noqa: E402
from guardian.logs.tlog import TIMESTAMP, TlogReader, TlogWriter  # noqa: E402

T0 = 1_700_000_000_000_000  # microseconds since the epoch


def packets(count=5):
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    out = []
    for k in range(count):
        message = mavlink.MAVLink_global_position_int_message(k * 100, 515000000 + k, -25000000, 10000, 0, 50, 0, 0, 9000)
        out.append(message.pack(sender))
    return out


def tlog_bytes(frames, start=T0, step=100_000):
    handle = io.BytesIO()
    writer = TlogWriter(handle)
    for k, frame in enumerate(frames):
        writer.write(start + k * step, frame)
    return handle.getvalue()


def offsets(frames):
    """Byte offset of each record in a tlog of these frames."""
    out, at = [], 0
    for frame in frames:
        out.append(at)
        at += TIMESTAMP.size + len(frame)
    return out


def test_written_tlog_is_read_back_by_pymavlink(tmp_path):
    frames = packets()
    path = tmp_path / "flight.tlog"
    writer = TlogWriter.open(path)
    for k, frame in enumerate(frames):
        writer.write(T0 + k * 100_000, frame)
    writer.close()
    connection = mavutil.mavlink_connection(str(path))
    seen = []
    while (message := connection.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        seen.append((message.time_boot_ms, round(message._timestamp * 1e6)))
    connection.close()
    assert seen == [(k * 100, T0 + k * 100_000) for k in range(5)]


def test_clean_log_reads_every_record_in_order():
    frames = packets()
    reader = TlogReader(tlog_bytes(frames))
    records = list(reader)
    assert [r.message.time_boot_ms for r in records] == [0, 100, 200, 300, 400]
    assert [r.offset for r in records] == offsets(frames)
    assert reader.skipped == []


def test_empty_log_is_reported():
    reader = TlogReader(b"")
    assert list(reader) == [] and [(s.offset, s.reason) for s in reader.skipped] == [(0, "empty log")]


def test_truncated_last_record_is_reported_and_the_rest_kept():
    frames = packets()
    data = tlog_bytes(frames)[:-7]
    reader = TlogReader(data)
    assert [r.message.time_boot_ms for r in reader] == [0, 100, 200, 300]
    assert [s.offset for s in reader.skipped] == [offsets(frames)[4]]
    assert "truncated" in reader.skipped[0].reason


def test_corrupt_frame_in_the_middle_is_skipped_and_reading_resumes():
    frames = packets()
    data = bytearray(tlog_bytes(frames))
    at = offsets(frames)[2] + TIMESTAMP.size + 14  # a payload byte of the third packet
    data[at] ^= 0x5A
    reader = TlogReader(bytes(data))
    assert [r.message.time_boot_ms for r in reader] == [0, 100, 300, 400]
    assert [(s.offset, s.reason.split(":")[0]) for s in reader.skipped] == [(offsets(frames)[2], "corrupt packet")]


def test_garbage_between_records_is_skipped():
    frames = packets(3)
    good = tlog_bytes(frames)
    split = offsets(frames)[1]
    data = good[:split] + b"\x00garbage!" * 3 + good[split:]
    reader = TlogReader(data)
    assert [r.message.time_boot_ms for r in reader] == [0, 100, 200]
    assert [s.offset for s in reader.skipped] == [split]


def test_unknown_message_and_backwards_clock_are_skipped_with_offsets():
    frames = packets(4)
    unknown = bytearray(frames[1])
    unknown[7:10] = (0xFF, 0xFF, 0x00)  # message id 65535: not in the dialect
    frames[1] = bytes(unknown)
    handle = io.BytesIO()
    writer = TlogWriter(handle)
    for timestamp, frame in zip([T0, T0 + 1, T0 + 2, T0 - 5], frames):  # the last one goes back in time
        writer.write(timestamp, frame)
    reader = TlogReader(handle.getvalue())
    assert [r.message.time_boot_ms for r in reader] == [0, 200]
    places = offsets(frames)
    assert [(s.offset, s.reason.split(" by")[0]) for s in reader.skipped] == [
        (places[1], "unknown message id 65535"),
        (places[3], "timestamp goes backwards"),
    ]


def test_decision_log_survives_a_cut_last_line(tmp_path):
    path = tmp_path / "decisions.jsonl"
    log = DecisionLog.open(path)
    for t in range(3):
        log.write({"kind": "decision", "t": t, "risk": 1.5 * t})
    log.close()
    with open(path, "a") as handle:
        handle.write('{"kind": "decision", "t": 3, "ri')  # what a SIGKILL mid-write leaves
    records, bad = read_decisions(path)
    assert [r["t"] for r in records] == [0, 1, 2]
    assert [b.line for b in bad] == [4]


def test_decision_log_refuses_non_finite_numbers(tmp_path):
    log = DecisionLog.open(tmp_path / "d.jsonl")
    with pytest.raises(ValueError):
        log.write({"risk": float("nan")})
    log.close()
    assert json.loads((tmp_path / "d.jsonl").read_text() or "{}") == {}


def test_packets_not_decoded_are_still_checked():
    frames = packets()
    data = bytearray(tlog_bytes(frames))
    data[offsets(frames)[2] + TIMESTAMP.size + 14] ^= 0x5A
    reader = TlogReader(bytes(data), decode=frozenset())  # decode nothing, check everything
    records = list(reader)
    assert [r.message for r in records] == [None] * 4
    assert [(r.msg_id, r.system, r.component) for r in records][0] == (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 1, 1)
    assert [s.offset for s in reader.skipped] == [offsets(frames)[2]]
    assert "bad checksum" in reader.skipped[0].reason


def test_a_false_length_with_an_unknown_id_does_not_swallow_good_records():
    frames = packets(4)
    data = bytearray(tlog_bytes(frames))
    start = offsets(frames)[1] + TIMESTAMP.size
    data[start + 1] = 60  # a length that runs into the next record
    data[start + 7:start + 10] = bytes((0xFF, 0xFF, 0x00))  # and an id nobody knows, so no CRC to catch it
    reader = TlogReader(bytes(data))
    assert [r.message.time_boot_ms for r in reader] == [0, 200, 300]
    assert [(s.offset, s.reason.split(":")[0]) for s in reader.skipped] == [(offsets(frames)[1], "corrupt packet")]


YEAR_2500_US = 16_725_225_600_000_000


@pytest.mark.parametrize("damaged", [0, 2, 4], ids=["first", "middle", "last"])
def test_one_damaged_timestamp_far_ahead_loses_only_its_own_record(damaged):
    frames = packets(5)
    data = bytearray(tlog_bytes(frames))
    at = offsets(frames)[damaged]
    data[at:at + TIMESTAMP.size] = TIMESTAMP.pack(YEAR_2500_US)
    reader = TlogReader(bytes(data))
    assert [r.message.time_boot_ms for r in reader] == [k * 100 for k in range(5) if k != damaged]
    (skipped,) = reader.skipped
    assert skipped.offset == at and "timestamp jumps" in skipped.reason


def test_a_real_gap_in_the_clock_is_kept():
    frames = packets(5)
    data = tlog_bytes(frames[:2]) + tlog_bytes(frames[2:], start=T0 + 2 * 3_600_000_000)  # two hours later
    reader = TlogReader(data)
    assert [r.message.time_boot_ms for r in reader] == [0, 100, 200, 300, 400] and reader.skipped == []
