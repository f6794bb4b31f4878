"""guardian/mavlink/signing.py: signature before timestamp, a bounded stream table, the specification's timestamp
rules (https://mavlink.io/en/guide/message_signing.html), and one link id per pinned sender."""

import tracemalloc

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.framing import Frame, Framer
from guardian.mavlink.signing import (
    BAD_SIGNATURE, MAX_TIMESTAMP, NEW_STREAM_WINDOW, REPLAY, STALE_NEW_STREAM, STREAM_TABLE_FULL, UNSIGNED,
    WRONG_LINK_ID, SigningState, signing_key, signing_timestamp,
)

from .signing_helpers import KEY, T0, WRONG_KEY, heartbeat, poison, sign, signed


def verdicts(state, packets):
    """For each packet: 'ok', or the LinkError kind it was refused with."""
    framer = Framer(state)
    out = []
    for packet in packets:
        (item,) = framer.receive(packet, whole=True)
        out.append("ok" if isinstance(item, Frame) else item.kind)
    return out


def pymavlink_accepts(parser, packet) -> bool:
    try:
        parser.decode(bytearray(packet))
        return True
    except mavlink.MAVError:
        return False


GENUINE = [signed(heartbeat(), timestamp=T0 + k, seq=k) for k in range(3)]


def test_pymavlink_stores_the_timestamp_before_the_signature_so_one_forged_packet_shuts_a_stream():
    """What guardian must not rely on: pymavlink 2.4.50's MAVLink.check_signature (read in its source). If this
    fails, pymavlink was fixed; guardian still checks signatures itself (the test below)."""
    parser = mavlink.MAVLink(None)
    parser.signing.secret_key = KEY
    parser.signing.allow_unsigned_callback = lambda _mav, _msg_id: False
    assert pymavlink_accepts(parser, GENUINE[0])
    assert not pymavlink_accepts(parser, poison())  # refused...
    assert parser.signing.stream_timestamps[(0, 1, 1)] == MAX_TIMESTAMP  # ...after its timestamp was kept
    assert [pymavlink_accepts(parser, p) for p in GENUINE[1:]] == [False, False]  # the genuine stream, now "replays"


def test_guardian_compares_the_signature_first_and_keeps_nothing_of_a_forged_packet():
    state = SigningState(KEY)
    assert verdicts(state, [GENUINE[0], poison(), GENUINE[1], GENUINE[2]]) == ["ok", BAD_SIGNATURE, "ok", "ok"]
    assert state.streams == {(1, 1, 0): T0 + 2} and state.local_timestamp == T0 + 2


def test_a_replay_on_the_same_stream_is_refused_and_a_later_timestamp_taken():
    # "Timestamp Handling": each timestamp at least 1 more than the last on its (system, component, link id).
    state = SigningState(KEY)
    first, later = signed(heartbeat(), timestamp=T0), signed(heartbeat(), timestamp=T0 + 1)
    assert verdicts(state, [first, first, later, first]) == ["ok", REPLAY, "ok", REPLAY]


def test_a_new_stream_is_taken_within_one_minute_of_the_local_timestamp_and_refused_beyond():
    state = SigningState(KEY, local_timestamp=T0)
    within = signed(heartbeat(), system=7, timestamp=T0 - NEW_STREAM_WINDOW)
    beyond = signed(heartbeat(), system=8, timestamp=T0 - NEW_STREAM_WINDOW - 1)
    assert verdicts(state, [within, beyond]) == ["ok", STALE_NEW_STREAM]
    assert (8, 1, 0) not in state.streams


def test_the_local_timestamp_follows_accepted_packets_and_the_minute_applies_to_new_streams_only():
    state = SigningState(KEY, local_timestamp=T0)
    ahead = signed(heartbeat(), system=5, timestamp=T0 + 10 * NEW_STREAM_WINDOW)  # a key holder whose clock runs ahead
    known = signed(heartbeat(), system=6, timestamp=T0)
    assert verdicts(state, [known, ahead]) == ["ok", "ok"] and state.local_timestamp == T0 + 10 * NEW_STREAM_WINDOW
    # A known stream goes on (it is not judged against the other sender's clock); a new one that far behind does not.
    assert verdicts(state, [signed(heartbeat(), system=6, timestamp=T0 + 1),
                            signed(heartbeat(), system=9, timestamp=T0)]) == ["ok", STALE_NEW_STREAM]


def test_unsigned_packets_are_refused_unless_allowed_and_a_wrong_key_never_passes():
    plain = bytes(heartbeat().pack(mavlink.MAVLink(None, 1, 1)))
    radio = bytes(mavlink.MAVLink_radio_status_message(100, 90, 50, 0, 0, 0, 0).pack(mavlink.MAVLink(None, 1, 68)))
    strict = SigningState(KEY, unsigned_allowed={mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
    assert verdicts(strict, [plain, radio]) == [UNSIGNED, "ok"]
    optional = SigningState(KEY, unsigned_allowed=None)
    wrong = signed(heartbeat(), timestamp=T0, key=WRONG_KEY)
    assert verdicts(optional, [plain, wrong]) == ["ok", BAD_SIGNATURE]  # "optional" is for unsigned, not forged


def test_forged_streams_never_reach_the_table_and_genuine_ones_stop_at_the_cap_said_once():
    """The issue's flood: 100,000 packets, each claiming a stream of its own, with pymavlink 99,698 entries (+20 MB).
    Here forged ones add none; a key holder's stop at the cap (bench/framing.py measures the memory)."""
    template = bytes(heartbeat().pack(mavlink.MAVLink(None, 1, 1)))
    state = SigningState(KEY, max_streams=64)
    framer = Framer(state)
    for k in range(100_000):
        forged = sign(template, k % 255 + 1, k // 255 % 255 + 1, k // 65025, MAX_TIMESTAMP, WRONG_KEY)
        framer.receive(forged, whole=True)
    assert state.refused[BAD_SIGNATURE] == 100_000 and state.streams == {}
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        for k in range(5_000):
            framer.receive(sign(template, k % 255 + 1, k // 255 + 1, 3, T0 + k), whole=True)
        growth = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert len(state.streams) == 64 and state.refused[STREAM_TABLE_FULL] == 5_000 - 64
    assert growth < 64_000, growth  # 64 entries, not 5,000
    assert state.take_table_full_notice() == "signing stream table full (64 streams): refusing new ones"
    assert state.take_table_full_notice() is None  # said once


def test_a_pinned_sender_replayed_from_another_of_its_link_ids_is_refused_inside_the_minute():
    """The autopilot signs each of its ports with its own link id. A packet captured on its radio port (link 1)
    and replayed to guardian's port is a new stream less than a minute old, which the specification would take."""
    captured = signed(heartbeat(mode=11), link_id=1, timestamp=T0 + 5)  # RTL, heard on the radio a moment ago
    spec_only = SigningState(KEY)
    assert verdicts(spec_only, [signed(heartbeat(), timestamp=T0 + 10), captured]) == ["ok", "ok"]
    pinned = SigningState(KEY)
    pinned.pin_link_id(1, 1)
    assert verdicts(pinned, [signed(heartbeat(), timestamp=T0 + 10), captured]) == ["ok", WRONG_LINK_ID]
    assert pinned.pinned_link_id(1, 1) == 0 and (1, 1, 1) not in pinned.streams
    # A sender that really moved (newer than anything it sent before) is followed; the old link id is then refused.
    assert verdicts(pinned, [signed(heartbeat(), link_id=2, timestamp=T0 + 20),
                             signed(heartbeat(), link_id=0, timestamp=T0 + 15)]) == ["ok", WRONG_LINK_ID]
    fixed = SigningState(KEY)
    fixed.pin_link_id(1, 1, link_id=0)
    assert verdicts(fixed, [signed(heartbeat(), link_id=2, timestamp=T0 + 30)]) == [WRONG_LINK_ID]


def test_a_replay_older_than_the_minute_from_another_link_id_is_refused_by_the_specification_alone():
    state = SigningState(KEY)
    assert verdicts(state, [signed(heartbeat(), timestamp=T0 + 2 * NEW_STREAM_WINDOW),
                            signed(heartbeat(), link_id=1, timestamp=T0)]) == ["ok", STALE_NEW_STREAM]


def test_keys_and_timestamps():
    assert signing_key("ab" * 32) == bytes.fromhex("ab" * 32)
    assert len(signing_key("a passphrase")) == 32 and signing_key("a passphrase") != signing_key("another")
    with pytest.raises(ValueError, match="empty signing key"):
        signing_key("  ")
    with pytest.raises(ValueError, match="32 bytes"):
        SigningState(b"short")
    assert signing_timestamp(1420070400) == 0 and signing_timestamp(1420070401.5) == 150_000
    assert signing_timestamp(0) == 0 and signing_timestamp(1e12) == MAX_TIMESTAMP
