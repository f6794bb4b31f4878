"""GuardianService and the simulator's RoverAutopilot joined by real MAVLink bytes, in memory.

h11's ConnectionPair, for the whole system: no sockets, no clock, one shared
simulated time. Everything the autopilot sends is encoded by the sim's codec
and parsed by the guardian; everything the guardian sends is parsed by the
sim's codec, so both sides meet as they would on a wire.

A third party can be put on the link (tests/test_attacks_beliefs.py): ``each_step(pair)``
returns frames it sends as time passes, ``before_reply(message, pair)`` frames it
sends in answer to what guardian sent, delivered before the autopilot's own answer
(a forger racing the autopilot).
"""

from __future__ import annotations

import numpy as np

from guardian.config import GuardianConfig
from guardian.service import GuardianService
from sim.autopilot import SimOptions
from sim.config import WorldConfig
from sim.link import Codec, mavlink
from sim.serve import autopilot_class
from sim.scenarios import WORLD_KEY, Scenario, encounter_seed, generate
from sim.world import World

GUARDIAN_CHANNEL, OPERATOR_CHANNEL = 0, 1


class GuardianSimPair:
    def __init__(self, guardian: GuardianConfig, world: WorldConfig, scenario: Scenario, seed: int = 2017,
                 options: SimOptions = SimOptions(), key: bytes | None = None, before_reply=None,
                 firmware: str = "ardupilot"):
        rng = np.random.default_rng(encounter_seed(seed, scenario.index, WORLD_KEY))
        self.firmware = firmware
        self.autopilot = autopilot_class(firmware)(World(world), scenario, rng, options)
        self.service = GuardianService(guardian, np.random.default_rng(0), signing_timestamp=1_000_000)
        self.codec = Codec(key, initial_timestamp=1_000_000 if key else 0)  # the autopilot's side of the link
        self.operator = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        if key is not None:  # the operator's ground station has the key too
            self.operator.signing.secret_key = key
            self.operator.signing.sign_outgoing = True
            self.operator.signing.timestamp = 1_000_000
        self.operator_codec = Codec(key, initial_timestamp=1_000_000 if key else 0)
        self.now = 0.0
        self.modes_seen: list[int] = []
        self.guardian_sent: list = []
        self.each_step = None  # (pair) -> list[bytes]: a third party's frames as time passes
        self.before_reply = before_reply  # (message, pair) -> list[bytes]: its answers, ahead of the autopilot's
        self._deliver(self.autopilot.greeting())

    @classmethod
    def for_set(cls, guardian: GuardianConfig, world: WorldConfig, set_index: int, seed: int = 2017,
                key: bytes | None = None, before_reply=None, firmware: str = "ardupilot", **options):
        return cls(guardian, world, generate(seed, set_index, world), seed, SimOptions(**options), key, before_reply,
                   firmware)

    def _deliver(self, outs) -> None:
        """Autopilot output to the guardian (operator-only replies are dropped, as on its own link)."""
        for out in outs:
            if out.channel not in (None, GUARDIAN_CHANNEL):
                continue
            if out.msg.get_type() == "HEARTBEAT" and out.src == (1, 1):
                self.modes_seen.append(out.msg.custom_mode)
            self.service.receive(self.codec.encode(out.msg, *out.src), self.now)
        self._from_guardian()

    def _from_guardian(self) -> None:
        for _ in range(20):  # replies may prompt further commands; bounded
            packets = self.service.take_outgoing()
            if not packets:
                return
            replies = []
            for packet in packets:
                for item in self.codec.decode(packet):
                    self.guardian_sent.append(item)
                    if self.before_reply is not None:
                        for forged in self.before_reply(item, self):
                            self.service.receive(forged, self.now)
                    replies.extend(self.autopilot.handle(item, self.now, GUARDIAN_CHANNEL))
            for out in replies:
                if out.channel in (None, GUARDIAN_CHANNEL):
                    self.service.receive(self.codec.encode(out.msg, *out.src), self.now)

    def step(self, dt: float = 0.02) -> None:
        self.now = round(self.now + dt, 6)
        self._deliver(self.autopilot.advance_to(self.now))
        if self.each_step is not None:
            for forged in self.each_step(self):
                self.service.receive(forged, self.now)
        self.service.poll(self.now)
        self._from_guardian()

    def operator_command(self, command: int, *params: float, sender=None) -> int | None:
        """A ground station's COMMAND_LONG on its own channel; the ACK result, None if unanswered."""
        message = mavlink.MAVLink_command_long_message(1, 1, command, 0, *(list(params) + [0.0] * 7)[:7])
        data = bytes(message.pack(sender or self.operator))
        results = []
        for item in self.operator_codec.decode(data):
            for out in self.autopilot.handle(item, self.now, OPERATOR_CHANNEL):
                if out.msg.get_type() == "COMMAND_ACK" and out.channel == OPERATOR_CHANNEL:
                    results.append(out.msg.result)
                elif out.channel in (None, GUARDIAN_CHANNEL):
                    self.service.receive(self.codec.encode(out.msg, *out.src), self.now)
        self._from_guardian()
        return results[-1] if results else None

    def start_delivery(self) -> None:
        """Arm and start the mission, as the operator would: ArduPilot's AUTO is mode 10, PX4's Mission is 4/4."""
        assert self.operator_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
        mission = (4, 4) if self.firmware == "px4" else (10,)
        assert self.operator_command(mavlink.MAV_CMD_DO_SET_MODE, 1, *mission) == mavlink.MAV_RESULT_ACCEPTED

    def run_until_mission_loaded(self, limit_s: float = 10.0) -> None:
        while self.service.core.goal is None or not self.service.core.refuges:
            assert self.now < limit_s, "the guardian did not load the mission and rally points"
            self.step()

    def run_encounter(self, limit_s: float = 200.0) -> dict:
        while self.autopilot.world_state is None or self.autopilot.world_state.outcome is None:
            assert self.now < limit_s, "the encounter did not end"
            self.step()
        return {"outcome": self.autopilot.world_state.outcome, "t": self.autopilot.world_state.t}
