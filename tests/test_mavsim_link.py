"""sim.link: the sans-I/O codec never raises on bad bytes, classifies them, and signs; connection strings."""

import pytest

from sim.link import Codec, LinkError, mavlink, parse_endpoint, signing_key

KEY = signing_key("correct horse battery staple")


def gcs(key: bytes | None = None, sysid: int = 255) -> mavlink.MAVLink:
    enc = mavlink.MAVLink(None, sysid, 190)
    if key is not None:
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = 5_000_000
    return enc


def frame(enc: mavlink.MAVLink, msg) -> bytes:
    data = bytes(msg.pack(enc))
    enc.seq = (enc.seq + 1) % 256
    return data


def set_mode(mode: int = 15):
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, mode, 0, 0, 0, 0, 0)


def heartbeat():
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


def test_round_trip_keeps_fields_and_source():
    codec = Codec()
    data = codec.encode(set_mode(10), 1, 1)
    (msg,) = Codec().decode(data)
    assert msg.get_type() == "COMMAND_LONG" and msg.param2 == 10
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)
    assert data[0] == 0xFD  # MAVLink 2


def test_sequence_numbers_are_per_source():
    codec = Codec()
    a1, a2 = codec.encode(heartbeat(), 1, 1), codec.encode(heartbeat(), 1, 1)
    b1 = codec.encode(heartbeat(), 2, 1)
    assert (a1[4], a2[4], b1[4]) == (0, 1, 0)


def test_partial_frames_wait_for_the_rest():
    data = Codec().encode(heartbeat(), 1, 1)
    codec = Codec()
    assert codec.decode(data[:5]) == []
    (msg,) = codec.decode(data[5:])
    assert msg.get_type() == "HEARTBEAT"


def test_garbage_is_reported_and_the_next_frame_still_decodes():
    data = Codec().encode(heartbeat(), 1, 1)
    out = Codec().decode(b"\x00\x01garbage!" + data)
    assert [type(o) for o in out] == [LinkError, type(out[1])]
    assert out[0].kind == "garbage" and out[1].get_type() == "HEARTBEAT"


def test_truncated_frame_does_not_swallow_the_next_one():
    enc = gcs()
    first, second = frame(enc, set_mode()), frame(enc, heartbeat())
    out = Codec().decode(first[:-7] + second)  # the first frame lost its tail
    kinds = [o.kind if isinstance(o, LinkError) else o.get_type() for o in out]
    assert "bad_frame" in kinds
    assert kinds[-1] == "HEARTBEAT"  # recovered by re-syncing inside what the broken frame consumed


def test_corrupted_byte_is_a_bad_frame():
    data = bytearray(frame(gcs(), set_mode()))
    data[14] ^= 0x55
    out = Codec().decode(bytes(data))
    assert all(isinstance(o, LinkError) for o in out)  # nothing of it is taken as a message
    assert out[0].kind == "bad_frame" and out[0].msg_id == 76


def test_unknown_message_id_is_reported():
    data = bytearray(frame(gcs(), heartbeat()))
    data[7:10] = (60000).to_bytes(3, "little")  # no such message in the dialect
    (error,) = Codec().decode(bytes(data))
    assert error.kind == "unknown_msg_id" and error.msg_id == 60000


def test_random_bytes_never_raise():
    import random

    rnd = random.Random(7)
    codec = Codec(KEY)
    valid = frame(gcs(KEY), heartbeat())
    for _ in range(300):
        blob = bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 300)))
        if rnd.random() < 0.3:
            blob = blob[: len(blob) // 2] + bytes([0xFD]) + blob[len(blob) // 2:]
        codec.decode(blob)
    # Whatever the junk left pending is at most one packet long (280 bytes): a few good frames get through.
    assert any(not isinstance(o, LinkError) for o in codec.decode(b"\xfd\x09" + valid * 10))


def test_signed_link_accepts_signed_rejects_unsigned_and_wrong_key():
    codec = Codec(KEY, initial_timestamp=1)
    (ok,) = codec.decode(frame(gcs(KEY), set_mode()))
    assert ok.get_type() == "COMMAND_LONG" and ok._signed
    (unsigned,) = codec.decode(frame(gcs(None, sysid=200), set_mode()))
    assert unsigned.kind == "unsigned" and unsigned.msg_id == 76
    (wrong,) = codec.decode(frame(gcs(signing_key("not the key"), sysid=201), set_mode()))
    assert wrong.kind == "bad_signature"


def test_signed_link_lets_radio_status_through_unsigned():
    codec = Codec(KEY)
    radio = mavlink.MAVLink_radio_status_message(100, 90, 50, 0, 0, 0, 0)
    (msg,) = codec.decode(frame(gcs(None), radio))
    assert msg.get_type() == "RADIO_STATUS"


def test_replayed_signed_frame_is_rejected():
    codec = Codec(KEY)
    data = frame(gcs(KEY), set_mode())
    assert codec.decode(data)[0].get_type() == "COMMAND_LONG"
    assert codec.decode(data)[0].kind == "replay"  # same stream, same timestamp again


def test_unsigned_link_reads_signed_frames():
    (msg,) = Codec().decode(frame(gcs(KEY), set_mode()))
    assert msg.get_type() == "COMMAND_LONG"


def test_outgoing_frames_are_signed_with_the_key():
    codec = Codec(KEY, initial_timestamp=10)
    data = codec.encode(heartbeat(), 1, 1)
    assert data[2] & 0x01  # incompat flag: signed
    checker = Codec(KEY)
    assert checker.decode(data)[0].get_type() == "HEARTBEAT"
    assert Codec(signing_key("other")).decode(codec.encode(heartbeat(), 1, 1))[0].kind == "bad_signature"


def test_signing_key_forms():
    hexkey = "ab" * 32
    assert signing_key(hexkey) == bytes.fromhex(hexkey)
    assert len(signing_key("a passphrase")) == 32
    with pytest.raises(ValueError):
        signing_key("   ")


@pytest.mark.parametrize("text,expected", [
    ("tcpin:127.0.0.1:5760", ("tcpin", "127.0.0.1", 5760)),
    ("udp:0.0.0.0:14550", ("udpin", "0.0.0.0", 14550)),  # pymavlink's udp: listens
    ("udpin:127.0.0.1:0", ("udpin", "127.0.0.1", 0)),
    ("udpout:127.0.0.1:14550", ("udpout", "127.0.0.1", 14550)),
])
def test_parse_endpoint(text, expected):
    spec = parse_endpoint(text)
    assert (spec.kind, spec.host, spec.port) == expected


@pytest.mark.parametrize("text", ["serial:/dev/ttyS0:57600", "udpout:127.0.0.1:0", "tcpin:5760", "udpin:host:port",
                                  "tcpin:127.0.0.1:70000", "127.0.0.1:5760"])
def test_parse_endpoint_refuses(text):
    with pytest.raises(ValueError):
        parse_endpoint(text)


def test_tcp_connects_in_pymavlink_so_the_simulator_says_to_listen_with_tcpin():
    with pytest.raises(ValueError, match=r"cannot use tcp:, which connects.*use tcpin:HOST:PORT"):
        parse_endpoint("tcp:0.0.0.0:5760")


def test_the_simulators_channels_share_one_signing_state_that_lets_radio_status_through():
    from sim.endpoint import SimEndpoint

    from .mavsim_support import autopilot

    endpoint = SimEndpoint(autopilot(), [], key=KEY)
    first, second = Codec(KEY, signing=endpoint.signing), Codec(KEY, signing=endpoint.signing)
    radio = mavlink.MAVLink_radio_status_message(100, 90, 50, 0, 0, 0, 0)
    (msg,) = first.decode(frame(gcs(None), radio), whole=True)
    assert msg.get_type() == "RADIO_STATUS"
    import time

    from sim.link import signing_timestamp

    stale = frame(gcs(KEY), set_mode())  # a stream begun at timestamp 5,000,000: years behind the sim's clock
    assert first.decode(stale, whole=True)[0].kind == "stale_new_stream"
    ground = gcs(KEY)
    ground.signing.timestamp = signing_timestamp(time.time())
    command = frame(ground, set_mode())
    assert first.decode(command, whole=True)[0].get_type() == "COMMAND_LONG"
    assert second.decode(command, whole=True)[0].kind == "replay"  # heard on one channel, replayed on another
