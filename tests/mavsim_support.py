"""Test support for the MAVLink simulator: an in-memory ground station joined to the autopilot by real bytes.

In the spirit of h11's ConnectionPair: ``Gcs.send(msg)`` packs the message as a
ground station would, decodes it with the autopilot side's codec, hands it to
the autopilot, packs whatever comes back with the autopilot's codec and
decodes it with a plain pymavlink parser, so every reply is checked to be a
well-formed MAVLink 2 frame.
"""

from __future__ import annotations

import math

import numpy as np

from sim.autopilot import RoverAutopilot, SimOptions
from sim.config import WorldConfig
from sim.link import Codec, mavlink
from sim.scenarios import Scenario
from sim.world import World

GCS = (255, 190)
ACCEPTED, DENIED, FAILED, UNSUPPORTED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED,
                                          mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_UNSUPPORTED)


def scenario(**changes) -> Scenario:
    """A quiet scenario: the drone far away, goal 4 m north-east, refuge to the west."""
    base = dict(index=0, rover=(0.0, 0.0), rover_heading_rad=0.0, drone=(200.0, 200.0), drone_heading_rad=0.0,
                goal=(3.0, 4.0), refuge=(-6.0, 2.0), drone_hover_s=0.0, first_reading_s=0.0)
    base.update(changes)
    return Scenario(**base)


def autopilot(world: WorldConfig | None = None, seed: int = 0, **options) -> RoverAutopilot:
    world = world or WorldConfig(time_limit_s=10_000)
    scn = options.pop("scenario", None) or scenario()
    return RoverAutopilot(World(world), scn, np.random.default_rng(seed), SimOptions(**options))


class Gcs:
    def __init__(self, ap: RoverAutopilot, key: bytes | None = None, ap_key: bytes | None = None,
                 sysid: int = GCS[0], compid: int = GCS[1], channel: int = 0):
        self.ap = ap
        self.channel = channel
        self.now = ap.now
        self.encoder = mavlink.MAVLink(None, sysid, compid)
        if key is not None:
            self.encoder.signing.secret_key = key
            self.encoder.signing.sign_outgoing = True
            self.encoder.signing.timestamp = 1_000_000
        self.ap_codec = Codec(ap_key, initial_timestamp=1_000_000 if ap_key else 0)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True

    def frame(self, msg) -> bytes:
        data = bytes(msg.pack(self.encoder))
        self.encoder.seq = (self.encoder.seq + 1) % 256
        return data

    def send_bytes(self, data: bytes) -> list:
        replies = []
        for item in self.ap_codec.decode(data):
            replies.extend(self.ap.handle(item, self.now, self.channel))
        return self._decode(replies)

    def send(self, msg) -> list:
        return self.send_bytes(self.frame(msg))

    def advance(self, seconds: float) -> list:
        self.now += seconds
        return self._decode(self.ap.advance_to(self.now))

    def run_until(self, predicate, limit_s: float = 120.0, step_s: float = 0.1) -> list:
        """Advance until ``predicate(autopilot)`` holds; all messages seen. Fails the test past ``limit_s``."""
        seen = []
        end = self.now + limit_s
        while not predicate(self.ap):
            assert self.now < end, f"condition not met within {limit_s} s of simulated time"
            seen.extend(self.advance(step_s))
        return seen

    def _decode(self, outs) -> list:
        msgs = []
        for out in outs:
            if out.channel not in (None, self.channel):
                continue
            data = self.ap_codec.encode(out.msg, *out.src)
            m = self.parser.parse_char(data)
            assert m is not None and m.get_type() != "BAD_DATA", f"unparseable reply {out.msg}"
            msgs.append(m)
        return msgs

    # ------------------------------------------------------------ shortcuts

    def command(self, command: int, *params: float, target=(1, 1)):
        p = list(params) + [0.0] * (7 - len(params))
        replies = self.send(mavlink.MAVLink_command_long_message(target[0], target[1], command, 0, *p))
        return ack_for(replies, command), replies

    def command_int(self, command: int, params=(0.0, 0.0, 0.0, 0.0), x=0, y=0, z=0.0,
                    frame=mavlink.MAV_FRAME_GLOBAL_INT, target=(1, 1)):
        replies = self.send(mavlink.MAVLink_command_int_message(target[0], target[1], frame, command, 0, 0,
                                                                *params, x, y, z))
        return ack_for(replies, command), replies

    def set_mode(self, mode: int) -> int:
        ack, _ = self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        return ack.result

    def arm(self) -> int:
        ack, _ = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        return ack.result


def ack_for(replies: list, command: int):
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK" and m.command == command]
    assert len(acks) == 1, f"expected exactly one COMMAND_ACK for {command}, got {acks}"
    return acks[0]


def of_type(messages: list, name: str) -> list:
    return [m for m in messages if m.get_type() == name]


def lat_lon_of(ap: RoverAutopilot, north: float, east: float) -> tuple[int, int]:
    """degE7 latitude/longitude of a local point (for commands and position targets)."""
    from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned

    here = geodetic_from_ned(north, east, 0.0, ap.home)
    return degE7_from_deg(here.lat_deg), degE7_from_deg(here.lon_deg)


def distance_to(ap: RoverAutopilot, point) -> float:
    return math.hypot(ap.rover.n - point[0], ap.rover.e - point[1])


def from_system(messages: list, sysid: int, name: str | None = None) -> list:
    return [m for m in messages if m.get_srcSystem() == sysid and (name is None or m.get_type() == name)]


def guided_to(gcs: Gcs, north: float, east: float, mask: int | None = None,
              frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) -> list:
    """SET_POSITION_TARGET_GLOBAL_INT to a local point (ArduPilot's position-only type mask unless given)."""
    from guardian.mavlink.profiles import ardupilot_rover as ardupilot

    lat, lon = lat_lon_of(gcs.ap, north, east)
    mask = ardupilot.POSITION_ONLY if mask is None else mask
    return gcs.send(mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, lat, lon, 0, 0, 0, 0, 0, 0, 0, 0, 0))


def armed_in_guided(gcs: Gcs) -> None:
    from guardian.mavlink.profiles.ardupilot_rover import RoverMode

    assert gcs.arm() == ACCEPTED
    assert gcs.set_mode(RoverMode.GUIDED) == ACCEPTED
