"""guardian/mavlink/framing.py: packets cut from any chunks, resynchronised after garbage, at a bounded cost a byte."""

import os
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.framing import (
    MAX_PACKET_LEN, Frame, Framer, LinkError, crc16, decode, decoder, mcrf4xx_stdlib,
)


def packets(count=3, system=1, component=1):
    sender = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    return [bytes(mavlink.MAVLink_global_position_int_message(k * 100, 515000000 + k, -25000000, 10000, 0, 50, 0, 0,
                                                              9000).pack(sender)) for k in range(count)]


def frames_of(items):
    return [item.packet for item in items if isinstance(item, Frame)]


def kinds(items):
    return [item.kind if isinstance(item, LinkError) else "frame" for item in items]


def test_packets_are_cut_across_chunks_and_garbage_is_skipped():
    good = packets(3)
    stream = b"junk" + b"".join(good)
    framer, got = Framer(), []
    for start in range(0, len(stream), 7):  # seven-byte chunks, as a TCP stream or a serial port may deliver them
        got += framer.receive(stream[start:start + 7])
    assert frames_of(got) == good
    assert kinds(got)[0] == "garbage" and framer.garbage_bytes == 4 and framer.pending == b""


def test_a_fake_header_that_swallows_the_next_packets_head_costs_no_real_packet():
    good = packets(3)
    fake = b"\xfd\x02\x00\x00"  # the start of a 14-byte packet that runs into the next one
    framer = Framer()
    got = framer.receive(fake + b"".join(good))
    assert frames_of(got) == good
    # Its message id is read from the next packet's bytes: unknown, or known with a failing CRC.
    assert kinds(got)[0] in ("bad_frame", "unknown_msg_id") and framer.garbage_bytes == len(fake)


def test_a_packet_cut_short_waits_for_the_rest_on_a_stream_but_not_in_a_datagram():
    whole = packets(1)[0]
    stream = Framer()
    assert stream.receive(whole[:20]) == [] and stream.pending == whole[:20]
    assert frames_of(stream.receive(whole[20:])) == [whole]
    datagrams = Framer()
    cut = datagrams.receive(whole[:20], whole=True)
    assert kinds(cut) == ["bad_frame"] and cut[0].detail == "truncated" and datagrams.pending == b""
    assert frames_of(datagrams.receive(whole, whole=True)) == [whole]  # the next datagram is not held back


def test_a_junk_datagram_does_not_hold_back_the_packets_of_the_next_one():
    good = packets(2)
    framer = Framer()
    assert kinds(framer.receive(b"\xfd\xff\x00\x00\x00\x01\x01\x21\x00\x00", whole=True)) == ["bad_frame"]
    assert frames_of(framer.receive(b"".join(good), whole=True)) == good


def test_corruption_and_unknown_ids_are_reported_once_each():
    good = packets(1)[0]
    corrupt = bytearray(good)
    corrupt[14] ^= 0x55
    (error,) = Framer().receive(bytes(corrupt))
    assert (error.kind, error.msg_id, error.detail) == ("bad_frame", 33, "bad CRC")
    unknown = bytearray(good)
    unknown[7:10] = (60000).to_bytes(3, "little")
    (error,) = Framer().receive(bytes(unknown))
    assert (error.kind, error.msg_id, error.size) == ("unknown_msg_id", 60000, len(good))


def test_incompatibility_flags_this_library_does_not_know_are_not_packets():
    # "MAVLink 2 > Incompatibility Flags": a library must drop packets with flags it does not understand.
    odd = bytearray(packets(1)[0])
    odd[2] = 0x02
    assert kinds(Framer().receive(bytes(odd))) == ["garbage"]


def test_mavlink1_packets_are_framed():
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    v1 = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(sender, force_mavlink1=True))
    (frame,) = Framer().receive(v1)
    assert frame.packet == v1 and (frame.msg_id, frame.system, frame.signed) == (0, 1, False)
    assert decode(frame, decoder()).get_type() == "HEARTBEAT"


def test_random_chunking_of_random_garbage_and_packets_keeps_every_packet():
    rng = random.Random(11)
    good = packets(40)
    stream, framer, got = bytearray(), Framer(), []
    for packet in good:
        # Garbage without magic bytes, so no real packet can be swallowed by a fake header that passes its CRC.
        stream += bytes(rng.choice(range(0, 0xFD)) for _ in range(rng.randint(0, 30))) + packet
    at = 0
    while at < len(stream):
        step = rng.randint(1, 60)
        got += framer.receive(bytes(stream[at:at + step]))
        at += step
    assert frames_of(got) == good


def test_the_standard_library_crc_is_the_fast_one():
    for size in (0, 1, 9, 280):
        data = os.urandom(size)
        assert mcrf4xx_stdlib(data) == crc16(data) and mcrf4xx_stdlib(data, 0x1234) == crc16(data, 0x1234)


@pytest.mark.parametrize("name, garbage, at_most_per_byte", [
    ("random bytes", random.Random(1).randbytes(200_000), 0.01),
    ("0xFD bytes", b"\xfd" * 200_000, 0.0),  # the old framer's worst: 90 times the cost of random bytes
    ("0xFE bytes", b"\xfe" * 200_000, 0.0),
    ("v2 headers with unknown ids", b"\xfd\xff\x00" * 66_666, 1 / 3),
    ("v1 headers of 0-byte heartbeats", b"\xfe\x00" * 100_000, 0.0),
])
def test_the_cost_a_byte_is_bounded_on_adversarial_input(name, garbage, at_most_per_byte):
    """Work is counted, not timed (bench/framing.py times it): each packet start examined in Python costs at
    most one header check and one CRC over MAX_PACKET_LEN bytes, and no byte is scanned again from the start."""
    for whole in (False, True):
        framer = Framer()
        for start in range(0, len(garbage), 4096):
            framer.receive(garbage[start:start + 4096], whole=whole)
            assert len(framer.pending) < MAX_PACKET_LEN  # nothing piles up to be re-scanned
        assert framer.candidates <= at_most_per_byte * len(garbage) + 60, (name, framer.candidates)
        assert framer.frames == 0
    good = packets(1)[0]
    assert frames_of(framer.receive(good, whole=True)) == [good]  # and the framer still frames afterwards
