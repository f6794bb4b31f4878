"""The simulator's MAVLink endpoint: the only asyncio, sockets and clock around the sans-I/O autopilot.

It opens the listen endpoints (TCP servers, UDP in/out), gives every client
its own channel (codec, signing state, link faults), paces the autopilot
against the wall clock at ``speed`` times real time (0: as fast as it can),
feeds it what arrives and sends what it returns.
"""

from __future__ import annotations

import asyncio
import math
import signal
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, TextIO

import numpy as np

from sim.autopilot import RoverAutopilot
from sim.faults import FaultConfig, LinkFaults
from sim.link import UNSIGNED_ALLOWED_MSG_IDS, Codec, EndpointSpec, Out, SigningState, signing_timestamp

MAX_TCP_BACKLOG = 1 << 20  # bytes queued for a TCP client that does not read; beyond it, drop
GRACE_S = 0.2  # default wall time after --once's outcome, to let the last messages leave


@dataclass
class EndpointStats:
    sent: int = 0
    received: int = 0
    dropped_backpressure: int = 0
    channels_opened: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0


@dataclass
class _Channel:
    id: int
    name: str
    codec: Codec
    write: Callable[[bytes], None]
    faults_out: LinkFaults | None
    faults_in: LinkFaults | None
    datagrams: bool = False  # what arrives ends on packet boundaries (UDP)
    closed: bool = False


@dataclass
class _UdpPeers:
    channels: dict = field(default_factory=dict)  # addr -> channel


class SimEndpoint:
    def __init__(
        self,
        autopilot: RoverAutopilot,
        specs: list[EndpointSpec],
        speed: float = 1.0,
        key: bytes | None = None,
        faults: FaultConfig = FaultConfig(),
        fault_seed: int = 0,
        fault_direction: str = "both",
        once: bool = False,
        linger_s: float = GRACE_S,
        log: TextIO = sys.stderr,
    ):
        self.ap = autopilot
        self.specs = specs
        self.speed = speed
        self.key = key
        self.faults = faults
        self.fault_seed = fault_seed
        self.fault_direction = fault_direction
        self.once = once
        self.linger_s = linger_s
        self.on_outcome: Callable[[dict], None] | None = None  # told the moment the encounter ends
        self.log = log
        self.stats = EndpointStats()
        # One signing state for every channel, so a packet replayed from one client onto another is a replay.
        self.signing = None
        if key is not None:
            self.signing = SigningState(key, signing_timestamp(time.time()), unsigned_allowed=UNSIGNED_ALLOWED_MSG_IDS)
        self.listening: list[str] = []
        self._channels: dict[int, _Channel] = {}
        self._next_id = 0
        self._closers: list[Callable[[], None]] = []
        self._stop: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wall0 = 0.0
        self._sim0 = 0.0

    # ------------------------------------------------------------ running

    async def serve(self) -> dict | None:
        """Serve until stopped (or, with ``once``, until the encounter ends); the outcome if there was one."""
        self._loop = loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, self._stop.set)
            except (NotImplementedError, RuntimeError):  # not the main thread, or no signals here
                pass
        try:
            for spec in self.specs:
                await self._open(spec)
            for name in self.listening:
                print(f"guardian sim: listening {name}", file=self.log, flush=True)
            print("guardian sim: ready", file=self.log, flush=True)
            self._wall0, self._sim0 = loop.time(), self.ap.now
            clock = asyncio.create_task(self._clock())
            stopper = asyncio.create_task(self._stop.wait())
            done, _ = await asyncio.wait({clock, stopper}, return_when=asyncio.FIRST_COMPLETED)
            for task in (clock, stopper):
                task.cancel()
            if clock in done and not clock.cancelled() and clock.exception() is not None:
                raise clock.exception()
        finally:
            self.stats.wall_s = loop.time() - self._wall0
            self.stats.sim_s = self.ap.now - self._sim0
            for close in self._closers:
                close()
            await asyncio.sleep(0)
        return self.ap.outcome

    async def _linger(self) -> None:
        ap, loop = self.ap, self._loop
        end = loop.time() + self.linger_s
        while loop.time() < end:
            # Streams (heartbeats with the post-encounter HOLD) keep flowing at the sim's pace.
            if self.speed > 0:
                self._dispatch(ap.advance_to(self.sim_now()))
            await asyncio.sleep(min(0.05, max(0.0, end - loop.time())))

    def sim_now(self) -> float:
        if self.speed <= 0:
            return self.ap.now
        return self._sim0 + (self._loop.time() - self._wall0) * self.speed

    async def _clock(self) -> None:
        ap, loop = self.ap, self._loop
        while True:
            if self.speed > 0:
                self._dispatch(ap.advance_to(self.sim_now()))
            else:
                self._dispatch(ap.advance_to(ap.now + ap.dt))
            if self.once and ap.outcome is not None:
                if self.on_outcome is not None:
                    self.on_outcome(ap.outcome)
                # Keep answering (commands, ACKs) while the clients wind down, the world stopped.
                await self._linger()
                self._stop.set()
                return
            if self.speed > 0:
                wake = self._wall0 + (ap.next_event() - self._sim0) / self.speed
                await asyncio.sleep(max(0.0, wake - loop.time()))
            else:
                await asyncio.sleep(0)

    # ------------------------------------------------------------ channels

    def _new_channel(self, name: str, write: Callable[[bytes], None], datagrams: bool = False) -> _Channel:
        cid = self._next_id
        self._next_id += 1
        seeds = np.random.SeedSequence(entropy=self.fault_seed, spawn_key=(cid,)).spawn(2)
        faults_out = faults_in = None
        if self.faults.active and self.fault_direction in ("both", "out"):
            faults_out = LinkFaults(self.faults, np.random.default_rng(seeds[0]))
        if self.faults.active and self.fault_direction in ("both", "in"):
            faults_in = LinkFaults(self.faults, np.random.default_rng(seeds[1]))
        codec = Codec(self.key, signing_timestamp(time.time()) if self.key else 0, link_id=cid & 0xFF,
                      signing=self.signing)
        channel = _Channel(cid, name, codec, write, faults_out, faults_in, datagrams)
        self._channels[cid] = channel
        self.stats.channels_opened += 1
        self._dispatch(self.ap.greeting(), only=channel)
        return channel

    def _close_channel(self, channel: _Channel) -> None:
        channel.closed = True
        self._channels.pop(channel.id, None)

    def _dispatch(self, outs: list[Out], only: _Channel | None = None) -> None:
        for out in outs:
            if only is not None:
                targets = (only,)
            elif out.channel is None:
                targets = tuple(self._channels.values())
            else:
                target = self._channels.get(out.channel)
                targets = (target,) if target is not None else ()
            for channel in targets:
                self._send(channel, channel.codec.encode(out.msg, *out.src))

    def _send(self, channel: _Channel, data: bytes) -> None:
        self.stats.sent += 1
        if channel.faults_out is None:
            channel.write(data)
            return
        now = self._loop.time()
        for when, packet in channel.faults_out.apply(data, now):
            if when <= now:
                channel.write(packet)
            else:
                self._loop.call_at(when, self._late_write, channel, packet)

    @staticmethod
    def _late_write(channel: _Channel, packet: bytes) -> None:
        if not channel.closed:
            channel.write(packet)

    def _received(self, channel: _Channel, data: bytes) -> None:
        if channel.faults_in is None:
            self._decode(channel, data)
            return
        now = self._loop.time()
        for when, packet in channel.faults_in.apply(data, now):
            if when <= now:
                self._decode(channel, packet)
            else:
                self._loop.call_at(when, self._late_decode, channel, packet)

    def _late_decode(self, channel: _Channel, packet: bytes) -> None:
        if not channel.closed:
            self._decode(channel, packet)

    def _decode(self, channel: _Channel, data: bytes) -> None:
        now = self.sim_now()
        for item in channel.codec.decode(data, whole=channel.datagrams):
            self.stats.received += 1
            self._dispatch(self.ap.handle(item, now, channel.id))

    # ------------------------------------------------------------ transports

    async def _open(self, spec: EndpointSpec) -> None:
        loop = self._loop
        if spec.kind == "tcpin":
            server = await asyncio.start_server(self._on_tcp_client, spec.host, spec.port)
            port = server.sockets[0].getsockname()[1]
            self.listening.append(f"tcpin:{spec.host}:{port}")
            self._closers.append(server.close)
        elif spec.kind == "udpout":
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _UdpOut(self, str(spec)), remote_addr=(spec.host, spec.port))
            self.listening.append(str(spec))
            self._closers.append(transport.close)
        else:
            peers = _UdpPeers()
            transport, _ = await loop.create_datagram_endpoint(lambda: _UdpIn(self, peers), local_addr=(spec.host, spec.port))
            port = transport.get_extra_info("sockname")[1]
            self.listening.append(f"udpin:{spec.host}:{port}")
            self._closers.append(transport.close)

    async def _on_tcp_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        transport = writer.transport

        def write(data: bytes) -> None:
            if transport.is_closing():
                return
            if transport.get_write_buffer_size() > MAX_TCP_BACKLOG:
                self.stats.dropped_backpressure += 1
                return
            transport.write(data)

        channel = self._new_channel(f"tcp {peer}", write)
        self._closers.append(transport.close)
        try:
            while True:
                data = await reader.read(65536)
                if not data:
                    break
                self._received(channel, data)
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            self._close_channel(channel)
            transport.close()


class _UdpOut(asyncio.DatagramProtocol):
    def __init__(self, endpoint: SimEndpoint, name: str):
        self.endpoint, self.name, self.channel = endpoint, name, None

    def connection_made(self, transport) -> None:
        def write(data: bytes) -> None:
            if not transport.is_closing():
                transport.sendto(data)

        self.channel = self.endpoint._new_channel(self.name, write, datagrams=True)

    def datagram_received(self, data: bytes, addr) -> None:
        self.endpoint._received(self.channel, data)

    def error_received(self, exc: OSError) -> None:
        pass  # nobody listening (yet): keep sending, as SITL does

    def connection_lost(self, exc) -> None:
        if self.channel is not None:
            self.endpoint._close_channel(self.channel)


class _UdpIn(asyncio.DatagramProtocol):
    """Listens; every new sender address becomes a channel of its own."""

    def __init__(self, endpoint: SimEndpoint, peers: _UdpPeers):
        self.endpoint, self.peers, self.transport = endpoint, peers, None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        channel = self.peers.channels.get(addr)
        if channel is None:
            transport = self.transport

            def write(packet: bytes, addr=addr) -> None:
                if not transport.is_closing():
                    transport.sendto(packet, addr)

            channel = self.endpoint._new_channel(f"udp {addr}", write, datagrams=True)
            self.peers.channels[addr] = channel
        self.endpoint._received(channel, data)

    def error_received(self, exc: OSError) -> None:
        pass

    def connection_lost(self, exc) -> None:
        for channel in self.peers.channels.values():
            self.endpoint._close_channel(channel)


def run(endpoint: SimEndpoint) -> dict | None:
    """Serve in a fresh event loop until stopped; the encounter's outcome if it ended."""
    return asyncio.run(endpoint.serve())


def realtime_factor(stats: EndpointStats) -> float:
    return stats.sim_s / stats.wall_s if stats.wall_s > 0 else math.inf
