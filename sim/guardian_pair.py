"""GuardianService and the simulator's RoverAutopilot joined by real MAVLink bytes, in memory.

h11's ConnectionPair, for the whole system: no sockets, no clock, one shared
simulated time. Everything the autopilot sends is encoded by the sim's codec
and parsed by the guardian; everything the guardian sends is parsed by the
sim's codec, so both sides meet as they would on a wire.

The link between them can be made faulty (``faults``, sim/faults.py): each
packet, either way, is lost, delayed, duplicated, held back or corrupted as
the seeded fault model decides, and a delayed packet is delivered at the first
step (``dt``, 20 ms) at or after its delivery time. The operator's channel
(arming, the start of the delivery) stays clean: it is not guardian's link.

A third party can be put on the link (tests/test_attacks_beliefs.py): ``each_step(pair)``
returns frames it sends as time passes, ``before_reply(message, pair)`` frames it
sends in answer to what guardian sent, delivered before the autopilot's own answer
(a forger racing the autopilot).

Used by the tests (tests/guardian_sim_pair.py) and by the link campaign (sim/link_campaign.py).
"""

from __future__ import annotations

import heapq

import numpy as np

from guardian.config import GuardianConfig
from guardian.service import GuardianService
from sim.autopilot import SimOptions
from sim.config import WorldConfig
from sim.faults import FaultConfig, LinkFaults
from sim.link import Codec, mavlink
from sim.scenarios import WORLD_KEY, Scenario, encounter_seed, generate
from sim.world import World

GUARDIAN_CHANNEL, OPERATOR_CHANNEL = 0, 1
TO_GUARDIAN, TO_AUTOPILOT = 0, 1


def _autopilot_class(firmware: str):
    from sim.serve import autopilot_class  # the serving module picks the personality, for --firmware too

    return autopilot_class(firmware)


class PairError(AssertionError):
    """The pair could not get where it was asked to (no mission loaded, an encounter that never ends)."""


class GuardianSimPair:
    def __init__(self, guardian: GuardianConfig, world: WorldConfig, scenario: Scenario, seed: int = 2017,
                 options: SimOptions = SimOptions(), key: bytes | None = None, before_reply=None,
                 core_rng: np.random.Generator | None = None, faults: FaultConfig | None = None,
                 fault_seed: np.random.SeedSequence | None = None, firmware: str = "ardupilot"):
        rng = np.random.default_rng(encounter_seed(seed, scenario.index, WORLD_KEY))
        self.firmware = firmware
        self.autopilot = _autopilot_class(firmware)(World(world), scenario, rng, options)
        self.service = GuardianService(guardian, core_rng if core_rng is not None else np.random.default_rng(0),
                                       signing_timestamp=1_000_000)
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
        # One fault model per direction, each with its own generator, so what one side sends never
        # shifts the faults the other side's packets meet.
        self.faults: dict[int, LinkFaults] = {}
        if faults is not None and faults.active:
            seeds = (fault_seed or np.random.SeedSequence(0)).spawn(2)
            self.faults = {direction: LinkFaults(faults, np.random.default_rng(seeds[direction]))
                           for direction in (TO_GUARDIAN, TO_AUTOPILOT)}
        # A faulty link is a datagram link (UDP, as guardian's udpout: to a companion router): a corrupted
        # length byte then costs one packet, not the stream's next ones.
        self._datagrams = bool(self.faults)
        self._in_flight: list[tuple[float, int, int, bytes]] = []  # (delivery time, order, direction, packet)
        self._sent_count = 0
        self._deliver(self.autopilot.greeting())

    @classmethod
    def for_set(cls, guardian: GuardianConfig, world: WorldConfig, set_index: int, seed: int = 2017,
                key: bytes | None = None, before_reply=None, firmware: str = "ardupilot", **options):
        return cls(guardian, world, generate(seed, set_index, world), seed, SimOptions(**options), key, before_reply,
                   firmware=firmware)

    # ------------------------------------------------------------ the link

    def _send(self, direction: int, packet: bytes) -> list[bytes]:
        """What of ``packet`` arrives now; the rest is put in flight (or lost)."""
        faults = self.faults.get(direction)
        if faults is None:
            return [packet]
        now_packets = []
        for when, data in faults.apply(packet, self.now):
            if when <= self.now:
                now_packets.append(data)
            else:
                self._sent_count += 1
                heapq.heappush(self._in_flight, (when, self._sent_count, direction, data))
        return now_packets

    def _to_guardian(self, packet: bytes) -> None:
        for data in self._send(TO_GUARDIAN, packet):
            self.service.receive(data, self.now, datagram=self._datagrams)

    def _autopilot_receives(self, data: bytes) -> list:
        """The autopilot's answers to one packet from the guardian (its race with a forger first)."""
        replies = []
        for item in self.codec.decode(data, whole=self._datagrams):
            self.guardian_sent.append(item)
            if self.before_reply is not None:
                for forged in self.before_reply(item, self):
                    self.service.receive(forged, self.now)
            replies.extend(self.autopilot.handle(item, self.now, GUARDIAN_CHANNEL))
        return replies

    def _land_due(self) -> None:
        """Packets in flight whose delivery time has come, in delivery order."""
        replies = []
        while self._in_flight and self._in_flight[0][0] <= self.now + 1e-9:
            _, _, direction, data = heapq.heappop(self._in_flight)
            if direction == TO_GUARDIAN:
                self.service.receive(data, self.now, datagram=self._datagrams)
            else:
                replies.extend(self._autopilot_receives(data))
        self._deliver(replies, answer=False)

    # ------------------------------------------------------------ the two sides

    def _deliver(self, outs, answer: bool = True) -> None:
        """Autopilot output to the guardian (operator-only replies are dropped, as on its own link)."""
        for out in outs:
            if out.channel not in (None, GUARDIAN_CHANNEL):
                continue
            if out.msg.get_type() == "HEARTBEAT" and out.src == (1, 1):
                self.modes_seen.append(out.msg.custom_mode)
            self._to_guardian(self.codec.encode(out.msg, *out.src))
        if answer:
            self._from_guardian()

    def _from_guardian(self) -> None:
        for _ in range(20):  # replies may prompt further commands; bounded
            packets = self.service.take_outgoing()
            if not packets:
                return
            replies = []
            for packet in packets:
                for data in self._send(TO_AUTOPILOT, packet):
                    replies.extend(self._autopilot_receives(data))
            for out in replies:
                if out.channel in (None, GUARDIAN_CHANNEL):
                    self._to_guardian(self.codec.encode(out.msg, *out.src))

    def step(self, dt: float = 0.02) -> None:
        self.now = round(self.now + dt, 6)
        self._deliver(self.autopilot.advance_to(self.now))
        self._land_due()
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
                    self._to_guardian(self.codec.encode(out.msg, *out.src))
        self._from_guardian()
        return results[-1] if results else None

    def start_delivery(self) -> None:
        """Arm and start the mission, as the operator would: ArduPilot's AUTO is mode 10, PX4's Mission is 4/4."""
        if self.operator_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) != mavlink.MAV_RESULT_ACCEPTED:
            raise PairError("the autopilot refused to arm")
        mission = (4, 4) if self.firmware == "px4" else (10,)
        if self.operator_command(mavlink.MAV_CMD_DO_SET_MODE, 1, *mission) != mavlink.MAV_RESULT_ACCEPTED:
            raise PairError("the autopilot refused AUTO")

    def mission_loaded(self) -> bool:
        return self.service.core.goal is not None and bool(self.service.core.refuges)

    def guardian_ready(self) -> bool:
        """What an operator would wait for before starting a delivery: the mission and rally points loaded,
        home believed, and own positions trusted (not degraded)."""
        return self.mission_loaded() and self.service.places.home.origin is not None and self.service.degraded is None

    def run_until_mission_loaded(self, limit_s: float = 10.0) -> None:
        while not self.mission_loaded():
            if self.now >= limit_s:
                raise PairError("the guardian did not load the mission and rally points")
            self.step()

    def run_encounter(self, limit_s: float = 200.0) -> dict:
        while self.autopilot.world_state is None or self.autopilot.world_state.outcome is None:
            if self.now >= limit_s:
                ap = self.autopilot
                raise PairError(f"the encounter did not end by {limit_s:.1f} s (phase {ap.phase}, mode {ap.mode}, "
                                f"armed {ap.armed}, guardian degraded: {self.service.degraded})")
            self.step()
        return {"outcome": self.autopilot.world_state.outcome, "t": self.autopilot.world_state.t}
