"""GuardianService against a scripted autopilot, in memory: telemetry in, commands and reports out."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.events import Behaviour
from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned
from guardian.service import GuardianService

from .mavlink_helpers import HOME, global_position, heartbeat, home_position

GOAL, REFUGE = (-4.0, 3.0), (6.0, -6.0)


class ScriptedAutopilot:
    """Sends what a rover autopilot would and reads back what the guardian sends."""

    def __init__(self, service):
        self.service = service
        self.autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.drone = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
        self.reader = mavlink.MAVLink(None)
        self.now = 0.0
        self.mode = 10

    def send(self, message, sender=None):
        self.service.receive(bytes(message.pack(sender or self.autopilot)), self.now)
        return self.read()

    def poll(self, now):
        self.now = now
        self.service.poll(now)
        return self.read()

    def read(self):
        out = []
        for packet in self.service.take_outgoing():
            out += self.reader.parse_buffer(packet) or []
        return out

    def item(self, seq, north_east, command, mission_type):
        place = geodetic_from_ned(north_east[0], north_east[1], 0.0, HOME)
        return mavlink.MAVLink_mission_item_int_message(
            191, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1, 0, 0, 0, 0,
            degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), 0, mission_type)

    def boot(self):
        """Heartbeat, home, then answer the mission and rally downloads."""
        sent = self.send(heartbeat(mode=10))
        assert kinds(sent) == ["MISSION_REQUEST_LIST"]
        assert "COMMAND_LONG" in kinds(self.poll(0.0))  # REQUEST_MESSAGE for HOME_POSITION
        self.send(home_position())
        plan = mavlink.MAV_MISSION_TYPE_MISSION
        rally = mavlink.MAV_MISSION_TYPE_RALLY
        assert kinds(self.send(mavlink.MAVLink_mission_count_message(191, 1, 2, plan))) == ["MISSION_REQUEST_INT"]
        self.send(self.item(0, (0.0, 0.0), mavlink.MAV_CMD_NAV_WAYPOINT, plan))  # ArduPilot's home item
        answer = self.send(self.item(1, GOAL, mavlink.MAV_CMD_NAV_WAYPOINT, plan))
        assert kinds(answer) == ["MISSION_ACK", "MISSION_REQUEST_LIST"]
        self.send(mavlink.MAVLink_mission_count_message(191, 1, 1, rally))
        assert kinds(self.send(self.item(0, REFUGE, mavlink.MAV_CMD_NAV_RALLY_POINT, rally))) == ["MISSION_ACK"]


def kinds(messages):
    return [m.get_type() for m in messages if m.get_type() not in ("HEARTBEAT", "STATUSTEXT")]


def commands(messages):
    return [(m.command, m.param2) for m in messages if m.get_type() == "COMMAND_LONG"]


def approach(pilot, start_t, seconds, start_m=8.0, speed=0.5, heartbeats=True, until_command=False):
    """Own state and a drone closing in at ``speed``, 10 Hz; returns everything the guardian sent.

    With ``until_command`` it stops as soon as the guardian sends a command, as a test that answers it would.
    """
    out = []
    for k in range(int(seconds * 10)):
        t = start_t + k / 10
        ms = int(round(t * 1000))
        if heartbeats and k % 10 == 0:
            out += pilot.send(heartbeat(mode=pilot.mode))
        out += pilot.send(global_position(ms, 0.0, 0.0))
        out += pilot.send(global_position(ms, max(0.2, start_m - speed * (t - start_t)), 0.0, down=-1.7), pilot.drone)
        out += pilot.poll(t)
        if until_command and commands(out):
            break
    return out


@pytest.fixture
def pilot():
    service = GuardianService(GuardianConfig().with_configuration("B"), np.random.default_rng(1))
    scripted = ScriptedAutopilot(service)
    scripted.boot()
    return scripted


def test_mission_and_rally_points_become_goal_and_refuge(pilot):
    core = pilot.service.core
    assert core.goal == pytest.approx(GOAL, abs=0.02)
    assert core.refuges[0] == pytest.approx(REFUGE, abs=0.02)


def test_threat_triggers_guided_speed_and_target_with_a_statustext(pilot):
    sent = approach(pilot, 1.0, 16.0, until_command=True)
    assert commands(sent) == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0)]
    texts = [m.text for m in sent if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("guardian: flee (risk") and "mavlink:2" in t for t in texts)
    assert pilot.service.core.behaviour is Behaviour.FLEE
    after_mode = pilot.send(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 0, 1, 191))
    assert commands(after_mode) == [(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0)]
    after_speed = pilot.send(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 0, 1, 191))
    (target,) = [m for m in after_speed if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    goal = geodetic_from_ned(GOAL[0], GOAL[1], 0.0, HOME)
    assert (target.lat_int, target.lon_int) == (degE7_from_deg(goal.lat_deg), degE7_from_deg(goal.lon_deg))
    records = pilot.service.take_records()
    assert [r["command"] for r in records if r["kind"] == "ack"] == ["DO_SET_MODE GUIDED", "DO_CHANGE_SPEED 1"]
    decisions = [r for r in records if r["kind"] == "decision"]
    assert decisions and {"risk", "factors", "behaviour", "threats", "own"} <= set(decisions[-1])


def test_stale_telemetry_degrades_and_holds(pilot):
    approach(pilot, 1.0, 2.0)  # telemetry flowing, no threat yet; the last own state at 2.9 s
    pilot.now = 5.5
    pilot.send(heartbeat(mode=10))  # the autopilot is alive, its position stream is not
    quiet = pilot.poll(6.2)
    assert commands(quiet) == [(mavlink.MAV_CMD_DO_SET_MODE, 4.0)]
    assert any("degraded: own-state telemetry stale" in m.text for m in quiet if m.get_type() == "STATUSTEXT")
    assert pilot.service.degraded == "own-state telemetry stale"
    heartbeats = [m for m in pilot.poll(7.2) if m.get_type() == "HEARTBEAT"]
    assert heartbeats and heartbeats[-1].system_status == mavlink.MAV_STATE_CRITICAL


def test_lost_heartbeat_degrades(pilot):
    approach(pilot, 1.0, 2.9, heartbeats=True)
    assert pilot.service.degraded is None
    approach(pilot, 3.9, 3.5, heartbeats=False)  # positions keep coming, heartbeats stop at 3.0 s
    assert pilot.service.degraded.startswith("autopilot heartbeat lost for 3.")


def test_guardian_identifies_as_a_companion_computer(pilot):
    (beat,) = [m for m in pilot.poll(5.0) if m.get_type() == "HEARTBEAT"]
    assert (beat.type, beat.autopilot) == (mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID)
    assert (beat.get_srcSystem(), beat.get_srcComponent()) == (1, 191)


def test_garbage_bytes_are_counted_not_fatal(pilot):
    pilot.service.receive(b"\xfd\x09garbage that is not mavlink" * 3, 1.0)
    assert pilot.service.counters["bad_data"] >= 1
    assert kinds(pilot.send(heartbeat(mode=10))) == []  # still parsing afterwards
