"""Links the daemon speaks over, named with pymavlink-style connection strings (guardian/mavlink/endpoints.py).

- ``tcp:HOST:PORT``    connect (and reconnect) to a TCP server, as to SITL's 5760
- ``tcpin:HOST:PORT``  accept one TCP client at a time
- ``udpin:HOST:PORT``  listen for datagrams (``udp:`` too); answer the autopilot's address
- ``udpout:HOST:PORT`` send to HOST:PORT; read its replies
- ``serial:DEVICE[:BAUD]`` or a bare ``/dev/...[:BAUD]`` (default 57600)

Each link only moves bytes: ``start(on_bytes)``, ``send(data)``, ``close()``;
``datagrams`` says whether what it delivers ends on packet boundaries, and a
listener's ``endpoint`` carries the port it really got (port 0: any free one).
:class:`MemoryLink` is a link without a socket, for tests.

A listening UDP link answers the address the autopilot's packets come from
(the daemon tells it with ``heard_autopilot``), never simply whoever sent
last: one junk datagram every few milliseconds would otherwise divert
guardian's heartbeats and commands to its sender.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from guardian.mavlink.endpoints import Endpoint, parse_endpoint

__all__ = ["Endpoint", "MemoryLink", "PeerChoice", "SerialLink", "TcpLink", "UdpLink", "open_link", "parse_endpoint"]

log = logging.getLogger("guardian.transport")

OnBytes = Callable[[bytes], None]
RECONNECT_S = 1.0
#: A listening UDP link moves to another autopilot address only after the current one was silent this long.
PEER_SWITCH_S = 3.0


class PeerChoice:
    """Whom a listening UDP link answers (sans-I/O, time as an argument).

    The first address the autopilot is heard from is kept; another address the
    autopilot is heard from takes over only once the kept one has been silent
    for ``switch_after_s`` (the autopilot restarted on another port, a router
    moved), so packets forged with the autopilot's identity from elsewhere do
    not take guardian's replies while the real autopilot still speaks.
    """

    def __init__(self, switch_after_s: float = PEER_SWITCH_S):
        self.switch_after_s = switch_after_s
        self.address: tuple | None = None
        self.heard_at = float("-inf")
        self.switches = 0

    def heard_autopilot(self, address: tuple, now: float) -> None:
        if address == self.address:
            self.heard_at = now
        elif self.address is None or now - self.heard_at > self.switch_after_s:
            if self.address is not None:
                self.switches += 1
                log.warning("the autopilot now answers from %s (was %s)", address, self.address)
            self.address, self.heard_at = address, now


class UdpLink(asyncio.DatagramProtocol):
    datagrams = True

    def __init__(self, endpoint: Endpoint):
        self.endpoint = endpoint
        self.peers = PeerChoice() if endpoint.kind == "udpin" else None
        self.transport: asyncio.DatagramTransport | None = None
        self.on_bytes: OnBytes = lambda data: None
        self._sender: tuple | None = None  # the address of the datagram being delivered

    async def start(self, on_bytes: OnBytes) -> None:
        self.on_bytes = on_bytes
        loop = asyncio.get_running_loop()
        if self.endpoint.kind == "udpin":
            await loop.create_datagram_endpoint(lambda: self, local_addr=(self.endpoint.host, self.endpoint.port))
            self.endpoint = self.endpoint.with_port(self.transport.get_extra_info("sockname")[1])
        else:
            await loop.create_datagram_endpoint(lambda: self, remote_addr=(self.endpoint.host, self.endpoint.port))

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        self._sender = addr
        try:
            self.on_bytes(data)
        finally:
            self._sender = None

    def heard_autopilot(self, now: float) -> None:
        """The datagram being delivered carried the autopilot's own packets: answer that address."""
        if self.peers is not None and self._sender is not None:
            self.peers.heard_autopilot(self._sender, now)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable while the peer is not up yet: keep going.
        log.debug("udp error on %s: %s", self.endpoint, exc)

    def send(self, data: bytes) -> None:
        if self.transport is None:
            return
        if self.peers is None:
            self.transport.sendto(data)
        elif self.peers.address is not None:
            self.transport.sendto(data, self.peers.address)

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


class TcpLink:
    datagrams = False

    def __init__(self, endpoint: Endpoint):
        self.endpoint = endpoint
        self.writer: asyncio.StreamWriter | None = None
        self.task: asyncio.Task | None = None
        self.server: asyncio.AbstractServer | None = None
        self.on_bytes: OnBytes = lambda data: None

    async def start(self, on_bytes: OnBytes) -> None:
        self.on_bytes = on_bytes
        if self.endpoint.kind == "tcpin":
            self.server = await asyncio.start_server(self._serve, self.endpoint.host, self.endpoint.port)
            self.endpoint = self.endpoint.with_port(self.server.sockets[0].getsockname()[1])
        else:
            self.task = asyncio.get_running_loop().create_task(self._connect_forever())

    async def _connect_forever(self) -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection(self.endpoint.host, self.endpoint.port)
            except OSError as error:
                log.debug("tcp connect to %s failed: %s", self.endpoint, error)
                await asyncio.sleep(RECONNECT_S)
                continue
            await self._serve(reader, writer)
            await asyncio.sleep(RECONNECT_S)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.writer = writer
        try:
            while data := await reader.read(65536):
                self.on_bytes(data)
        except ConnectionError as error:
            log.info("tcp link %s dropped: %s", self.endpoint, error)
        finally:
            if self.writer is writer:
                self.writer = None
            writer.close()

    def send(self, data: bytes) -> None:
        if self.writer is not None and not self.writer.is_closing():
            self.writer.write(data)

    def heard_autopilot(self, now: float) -> None:
        """One peer per connection: nothing to choose."""

    def close(self) -> None:
        if self.task is not None:
            self.task.cancel()
        if self.server is not None:
            self.server.close()
        if self.writer is not None:
            self.writer.close()


class SerialLink:
    """A serial port through pyserial, read when the event loop says it is readable."""

    datagrams = False

    def __init__(self, endpoint: Endpoint):
        self.endpoint = endpoint
        self.port = None

    async def start(self, on_bytes: OnBytes) -> None:
        import serial  # pyserial; imported here so UDP/TCP users never load it

        self.port = serial.Serial(self.endpoint.device, self.endpoint.baud, timeout=0, write_timeout=0)
        asyncio.get_running_loop().add_reader(self.port.fileno(), lambda: on_bytes(self.port.read(4096)))

    def send(self, data: bytes) -> None:
        if self.port is not None:
            self.port.write(data)

    def heard_autopilot(self, now: float) -> None:
        """A wire has one peer."""

    def close(self) -> None:
        if self.port is not None:
            asyncio.get_running_loop().remove_reader(self.port.fileno())
            self.port.close()


class MemoryLink:
    """A link without a socket: ``deliver(data)`` plays bytes in, ``sent`` keeps what the daemon sent."""

    def __init__(self, name: str = "memory", datagrams: bool = True):
        self.endpoint = name
        self.datagrams = datagrams
        self.sent: list[bytes] = []
        self.on_bytes: OnBytes | None = None
        self.closed = False
        self.autopilot_heard = 0

    async def start(self, on_bytes: OnBytes) -> None:
        self.on_bytes = on_bytes

    def deliver(self, data: bytes) -> None:
        if self.on_bytes is None:
            raise RuntimeError("the memory link was not started")
        self.on_bytes(data)

    def send(self, data: bytes) -> None:
        self.sent.append(data)

    def heard_autopilot(self, now: float) -> None:
        self.autopilot_heard += 1

    def close(self) -> None:
        self.closed = True


Link = UdpLink | TcpLink | SerialLink | MemoryLink


def open_link(text: str) -> UdpLink | TcpLink | SerialLink:
    endpoint = parse_endpoint(text)
    if endpoint.kind in ("udpin", "udpout"):
        return UdpLink(endpoint)
    if endpoint.kind in ("tcp", "tcpin"):
        return TcpLink(endpoint)
    return SerialLink(endpoint)
