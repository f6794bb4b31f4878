"""A scripted autopilot and drone for in-memory tests of GuardianService (no sockets, explicit time)."""

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned
from guardian.service import GuardianService

from .mavlink_helpers import HOME, global_position, heartbeat, home_position

GOAL, REFUGE = (-4.0, 3.0), (6.0, -6.0)
ROVER = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_GROUND_ROVER)  # what the heartbeats say, by default


class ScriptedAutopilot:
    """Sends what a rover autopilot would and reads back what the guardian sends."""

    def __init__(self, service, autopilot=ROVER[0], vehicle_type=ROVER[1]):
        self.service = service
        self.firmware = (autopilot, vehicle_type)  # what its heartbeats say it is
        self.autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.drone = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
        self.reader = mavlink.MAVLink(None)
        self.now = 0.0
        self.mode = 10
        self.armed = True
        self.stream_requests = []  # (msg_id, interval_us) of each SET_MESSAGE_INTERVAL, answered ACCEPTED
        self.stream_answer = mavlink.MAV_RESULT_ACCEPTED
        self.tlog = []  # (timestamp_us, packet) of everything the guardian received, as the daemon logs it

    def send(self, message, sender=None):
        packet = bytes(message.pack(sender or self.autopilot))
        stamp = round(self.now * 1e6)
        self.tlog.append((stamp, packet))
        self.service.receive(packet, stamp / 1e6)  # as the daemon does: now is the log's timestamp
        return self.read()

    def heartbeat(self):
        return heartbeat(mode=self.mode, armed=self.armed, autopilot=self.firmware[0], vehicle_type=self.firmware[1])

    def poll(self, now):
        self.now = round(now * 1e6) / 1e6
        self.service.poll(self.now)
        return self.read()

    def read(self):
        """What the guardian sent, less the stream requests: those are answered here, as an autopilot would."""
        out, requests = [], []
        for packet in self.service.take_outgoing():
            for message in self.reader.parse_buffer(packet) or []:
                if message.get_type() == "COMMAND_LONG" and message.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                    requests.append(message)
                else:
                    out.append(message)
        for request in requests:
            self.stream_requests.append((int(request.param1), request.param2))
            out += self.send(mavlink.MAVLink_command_ack_message(request.command, self.stream_answer, 0, 0, 1, 191))
        return out

    def item(self, seq, north_east, command, mission_type):
        place = geodetic_from_ned(north_east[0], north_east[1], 0.0, HOME)
        return mavlink.MAVLink_mission_item_int_message(
            1, 191, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1, 0, 0, 0, 0,
            degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), 0, mission_type)

    def boot(self, home_item=True):
        """Heartbeat, own position, home, then answer the mission and rally downloads.

        ``home_item``: the mission holds home at item 0, as ArduPilot's does; PX4's starts with its own items.
        """
        sent = self.send(self.heartbeat())
        assert kinds(sent) == ["MISSION_REQUEST_LIST"]
        assert "COMMAND_LONG" in kinds(self.poll(0.0))  # REQUEST_MESSAGE for HOME_POSITION
        self.send(global_position(0, 0.0, 0.0))  # ArduPilot's home is where the rover is: guardian checks
        self.send(home_position())
        self.send(home_position())  # guardian asks until two reports agree
        plan = mavlink.MAV_MISSION_TYPE_MISSION
        rally = mavlink.MAV_MISSION_TYPE_RALLY
        count = 2 if home_item else 1
        assert kinds(self.send(mavlink.MAVLink_mission_count_message(1, 191, count, plan))) == ["MISSION_REQUEST_INT"]
        if home_item:
            self.send(self.item(0, (0.0, 0.0), mavlink.MAV_CMD_NAV_WAYPOINT, plan))  # ArduPilot's home item
        answer = self.send(self.item(count - 1, GOAL, mavlink.MAV_CMD_NAV_WAYPOINT, plan))
        assert kinds(answer) == ["MISSION_ACK", "MISSION_REQUEST_LIST"]
        self.send(mavlink.MAVLink_mission_count_message(1, 191, 1, rally))
        assert kinds(self.send(self.item(0, REFUGE, mavlink.MAV_CMD_NAV_RALLY_POINT, rally))) == ["MISSION_ACK"]


def booted(config, firmware=ROVER, seed=0):
    """A GuardianService with ``config`` beside a scripted autopilot that has booted: mission and rally loaded."""
    pilot = ScriptedAutopilot(GuardianService(config, np.random.default_rng(seed)), *firmware)
    pilot.boot()
    return pilot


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
            out += pilot.send(pilot.heartbeat())
        out += pilot.send(global_position(ms, 0.0, 0.0))
        north = start_m - speed * (t - start_t)
        moving = -speed if north > 0.2 else 0.0
        out += pilot.send(global_position(ms, max(0.2, north), 0.0, down=-1.7, vn=moving), pilot.drone)
        out += pilot.poll(t)
        if until_command and commands(out):
            break
    return out


