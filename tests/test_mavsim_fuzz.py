"""The simulated autopilot against every message it handles, with field values drawn from their whole ranges:
it never raises, and every reply it makes packs into a well-formed frame (mavsim_support.Gcs checks that)."""

import numpy as np
import pytest

from sim.link import mavlink

from .mavlink_helpers import random_message
from .mavsim_support import Gcs, autopilot

HANDLED = ("HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SET_POSITION_TARGET_GLOBAL_INT",
           "SET_POSITION_TARGET_LOCAL_NED", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET",
           "FILE_TRANSFER_PROTOCOL", "REQUEST_DATA_STREAM", "MISSION_SET_CURRENT", "MISSION_COUNT", "MISSION_ITEM_INT",
           "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL",
           "MISSION_ACK")
#: Commands it acts on: most random COMMAND_LONG/INT draws get one of these, so their parameters are what is fuzzed.
COMMANDS = (mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_CHANGE_SPEED,
            mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_DO_GRIPPER, mavlink.MAV_CMD_MISSION_START,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, mavlink.MAV_CMD_GET_HOME_POSITION,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)


@pytest.mark.parametrize("seed", range(3))  # 40 ran clean when this was written
def test_random_field_values_never_break_the_sim_autopilot(seed):
    rng = np.random.default_rng(seed)
    classes = [getattr(mavlink, f"MAVLink_{name.lower()}_message") for name in HANDLED]
    gcs = Gcs(autopilot())
    handled = 0
    for k in range(800):
        message = random_message(rng, classes[rng.integers(len(classes))])
        if message.get_type() in ("COMMAND_LONG", "COMMAND_INT") and rng.random() < 0.8:
            message.command = int(rng.choice(COMMANDS))
        for field in ("target_system", "target_component"):
            if hasattr(message, field) and rng.random() < 0.8:
                setattr(message, field, 1)  # mostly addressed to it, so the handlers run
        try:
            data = gcs.frame(message)
        except Exception:  # pymavlink cannot pack some draws (out-of-range floats in a packed int): not a packet
            continue
        gcs.send_bytes(data)
        handled += 1
        if k % 20 == 0:
            gcs.advance(0.1)
    assert handled > 600
    ack, replies = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED  # still answering
    assert "AUTOPILOT_VERSION" in [m.get_type() for m in replies]


@pytest.mark.parametrize("msg_id", [70_000.0, -1.0, float("nan")])
def test_get_message_interval_of_an_impossible_message_id_is_denied(msg_id):
    ack, replies = Gcs(autopilot()).command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, msg_id)
    assert ack.result == mavlink.MAV_RESULT_DENIED and "MESSAGE_INTERVAL" not in [m.get_type() for m in replies]
