"""Links the daemon speaks over, named with pymavlink-style connection strings.

- ``udpin:HOST:PORT``  listen for datagrams; reply to whoever sent the last one
- ``udpout:HOST:PORT`` (or ``udp:``) send to HOST:PORT; read its replies
- ``tcp:HOST:PORT``    connect (and reconnect) to a TCP server, as to SITL's 5760
- ``tcpin:HOST:PORT``  accept one TCP client at a time
- ``serial:DEVICE[:BAUD]`` or a bare ``/dev/...[:BAUD]`` (default 57600)
Each link only moves bytes: ``start(on_bytes)``, ``send(data)``, ``close()``.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import dataclass

log = logging.getLogger("guardian.transport")

OnBytes = Callable[[bytes], None]
RECONNECT_S = 1.0


@dataclass(frozen=True)
class Endpoint:
    kind: str  # udpin, udpout, tcp, tcpin, serial
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600


def parse_endpoint(text: str) -> Endpoint:
    """A pymavlink-style connection string as an :class:`Endpoint`; ValueError says what is wrong."""
    if text.startswith("/dev/") or text.startswith("serial:") or text.upper().startswith("COM"):
        rest = text.removeprefix("serial:")
        device, _, baud = rest.partition(":")
        if not device:
            raise ValueError(f"{text!r}: a serial link needs a device, e.g. serial:/dev/ttyACM0:115200")
        try:
            return Endpoint("serial", device=device, baud=int(baud) if baud else 57600)
        except ValueError:
            raise ValueError(f"{text!r}: baud rate {baud!r} is not a number") from None
    kind, _, address = text.partition(":")
    kind = {"udp": "udpout"}.get(kind, kind)
    if kind not in ("udpin", "udpout", "tcp", "tcpin"):
        raise ValueError(f"{text!r}: unknown link type {kind!r}; use udpin:, udpout:, tcp:, tcpin: or serial:")
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{text!r}: expected {kind}:HOST:PORT with a port from 1 to 65535")
    return Endpoint(kind, host=host, port=int(port))


class UdpLink(asyncio.DatagramProtocol):
    def __init__(self, endpoint: Endpoint):
        self.endpoint = endpoint
        self.peer = None if endpoint.kind == "udpin" else (endpoint.host, endpoint.port)
        self.transport: asyncio.DatagramTransport | None = None
        self.on_bytes: OnBytes = lambda data: None

    async def start(self, on_bytes: OnBytes) -> None:
        self.on_bytes = on_bytes
        loop = asyncio.get_running_loop()
        if self.endpoint.kind == "udpin":
            await loop.create_datagram_endpoint(lambda: self, local_addr=(self.endpoint.host, self.endpoint.port))
        else:
            await loop.create_datagram_endpoint(lambda: self, remote_addr=(self.endpoint.host, self.endpoint.port))

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        if self.endpoint.kind == "udpin":
            self.peer = addr
        self.on_bytes(data)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable while the peer is not up yet: keep going.
        log.debug("udp error on %s: %s", self.endpoint, exc)

    def send(self, data: bytes) -> None:
        if self.transport is None or self.peer is None:
            return
        if self.endpoint.kind == "udpin":
            self.transport.sendto(data, self.peer)
        else:
            self.transport.sendto(data)

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


class TcpLink:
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

    def close(self) -> None:
        if self.task is not None:
            self.task.cancel()
        if self.server is not None:
            self.server.close()
        if self.writer is not None:
            self.writer.close()


class SerialLink:
    """A serial port through pyserial, read when the event loop says it is readable."""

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

    def close(self) -> None:
        if self.port is not None:
            asyncio.get_running_loop().remove_reader(self.port.fileno())
            self.port.close()


def open_link(text: str) -> UdpLink | TcpLink | SerialLink:
    endpoint = parse_endpoint(text)
    if endpoint.kind in ("udpin", "udpout"):
        return UdpLink(endpoint)
    if endpoint.kind in ("tcp", "tcpin"):
        return TcpLink(endpoint)
    return SerialLink(endpoint)
