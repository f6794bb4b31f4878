"""The simulated autopilot under signing and malformed input: refused, counted and survived."""

import numpy as np
import pytest
from mavsim_support import ACCEPTED, DENIED, FAILED, Gcs, autopilot, of_type

from guardian.mavlink.profiles.ardupilot_rover import RoverMode
from sim.link import mavlink, signing_key

M = mavlink


@pytest.fixture
def gcs():
    return Gcs(autopilot())


# ---------------------------------------------------------------- signing and robustness


def test_unsigned_set_mode_refused_when_signing_is_on():
    key = signing_key("sim-test-key")
    ap = autopilot()
    unsigned = Gcs(ap, key=None, ap_key=key)
    replies = unsigned.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0))
    assert of_type(replies, "COMMAND_ACK") == [] and ap.mode == RoverMode.HOLD
    assert ap.counters.unsigned_rejected == 1
    assert "unsigned" in of_type(replies, "STATUSTEXT")[0].text
    signed = Gcs(ap, key=key, ap_key=key)
    assert signed.set_mode(RoverMode.GUIDED) == ACCEPTED and ap.mode == RoverMode.GUIDED
    wrong = Gcs(ap, key=signing_key("wrong"), ap_key=key, sysid=250)
    wrong.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0))
    assert ap.mode == RoverMode.GUIDED and ap.counters.bad_signature == 1


def test_unsigned_set_mode_accepted_when_signing_is_off():
    ap = autopilot()
    assert Gcs(ap).set_mode(RoverMode.GUIDED) == ACCEPTED and ap.mode == RoverMode.GUIDED


def test_signing_reports_are_rate_limited():
    key = signing_key("k")
    ap = autopilot()
    gcs = Gcs(ap, ap_key=key)
    texts = []
    for _ in range(20):
        texts += of_type(gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), "STATUSTEXT")
        gcs.advance(0.1)
    assert ap.counters.unsigned_rejected == 20 and 2 <= len(texts) <= 3


def test_garbage_truncated_unknown_and_bad_values_are_counted_and_survived(gcs):
    good = gcs.frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    gcs.send_bytes(b"\x13\x37 definitely not mavlink \xff\x00")
    gcs.send_bytes(good[:-4] + gcs.frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))  # truncated, then whole
    unknown = bytearray(gcs.frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    unknown[7:10] = (50123).to_bytes(3, "little")
    gcs.send_bytes(bytes(unknown))
    nan_reposition, _ = gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, float("nan"), 149.0, 0)
    mode99, _ = gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 99)
    c = gcs.ap.counters
    assert (nan_reposition.result, mode99.result) == (DENIED, FAILED)
    assert c.garbage >= 1 and c.bad_frames >= 1 and c.unknown_msg_ids == 1 and c.bad_fields == 2
    assert c.rx_messages >= 3  # the whole heartbeat after the truncated one got through
    assert gcs.set_mode(RoverMode.GUIDED) == ACCEPTED  # and it still works


def test_fuzzed_fields_never_crash(gcs):
    rnd = np.random.default_rng(11)
    specials = [float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e30, 99.0, 4.0, 15.0, 10.0]
    kinds = [M.MAVLink_command_long_message, M.MAVLink_command_int_message, M.MAVLink_set_position_target_global_int_message,
             M.MAVLink_set_position_target_local_ned_message, M.MAVLink_mission_item_int_message,
             M.MAVLink_mission_item_message, M.MAVLink_mission_count_message, M.MAVLink_param_set_message,
             M.MAVLink_set_mode_message, M.MAVLink_request_data_stream_message, M.MAVLink_mission_request_int_message]
    gcs.arm()
    for i in range(600):
        cls = kinds[i % len(kinds)]
        args = []
        for name, fmt in zip(cls.fieldnames, cls.fieldtypes):
            if name.startswith("target_system"):
                args.append(1)
            elif name == "target_component":
                args.append(1)
            elif fmt in ("float", "double"):
                args.append(float(rnd.choice(specials)) if rnd.random() < 0.7 else float(rnd.normal(0, 1e3)))
            elif fmt == "char":
                args.append(b"WP_SPEED")
            else:
                args.append(int(rnd.integers(0, 2 ** (8 if fmt.endswith("8_t") else 16))) if rnd.random() < 0.5
                            else int(rnd.choice([0, 1, 2, 3, 4, 10, 15, 99, 176, 192, 178, 211, 300, 400])))
        try:
            data = gcs.frame(cls(*args))
        except Exception:  # pymavlink cannot even pack these values: no frame to send
            continue
        gcs.send_bytes(data)  # whatever the autopilot does with it must not raise
        gcs.advance(0.05)
    assert gcs.ap.counters.rx_messages > 300
