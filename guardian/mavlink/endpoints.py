"""MAVLink connection strings, one meaning for the daemon and the simulator: pymavlink's and MAVProxy's.

- ``tcp:HOST:PORT``     connect to a TCP server (ArduPilot SITL's 5760)
- ``tcpin:HOST:PORT``   listen for TCP clients
- ``udpin:HOST:PORT``   listen for datagrams (``udp:`` too, as in pymavlink and MAVProxy)
- ``udpout:HOST:PORT``  send datagrams to HOST:PORT, and read the replies
- ``serial:DEVICE[:BAUD]``, or a bare ``/dev/...[:BAUD]`` or ``COMn[:BAUD]`` (default 57600)

A listener may ask for port 0: the system picks a free one, and whoever
opened it reports the real port (``Endpoint.with_port``).

Before this module the simulator read ``tcp:`` as "listen" (as SITL's own
``--serial0 tcp:0`` does) and the daemon read ``udp:`` as "send": both now
read them as pymavlink does, and the simulator, which only serves, says so
when asked to connect out.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, replace

LISTENERS = frozenset({"tcpin", "udpin"})
CONNECTORS = frozenset({"tcp", "udpout"})
KINDS = LISTENERS | CONNECTORS | {"serial"}
ALIASES = {"udp": "udpin"}
DEFAULT_BAUD = 57600


@dataclass(frozen=True, slots=True)
class Endpoint:
    kind: str  # tcp, tcpin, udpin, udpout, serial
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    @property
    def listens(self) -> bool:
        return self.kind in LISTENERS

    def with_port(self, port: int) -> Endpoint:
        """The same endpoint on the port it really got (a listener asked for port 0)."""
        return replace(self, port=port)

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str, allowed: Collection[str] = KINDS, what: str = "a link") -> Endpoint:
    """``text`` as an :class:`Endpoint`; ValueError says what is wrong, and what ``allowed`` takes instead."""
    text = text.strip()
    if text.startswith("/dev/") or text.lower().startswith("serial:") or text.upper().startswith("COM"):
        endpoint = _serial(text)
    else:
        kind, sep, address = text.partition(":")
        kind = ALIASES.get(kind.lower(), kind.lower())
        if not sep or kind not in KINDS:
            raise ValueError(f"{text!r}: unknown link type {text.partition(':')[0]!r}; use {_choices(allowed)}")
        host, sep, port_text = address.rpartition(":")
        low = 0 if kind in LISTENERS else 1
        if not sep or not host or not port_text.isdigit() or not low <= int(port_text) <= 65535:
            zero = " (0: any free port)" if low == 0 else ""
            raise ValueError(f"{text!r}: expected {kind}:HOST:PORT with a port from {low} to 65535{zero}")
        endpoint = Endpoint(kind, host=host, port=int(port_text))
    if endpoint.kind not in allowed:
        raise ValueError(f"{text!r}: {what} cannot use {_meaning(endpoint.kind)}; use {_choices(allowed)}")
    return endpoint


def _serial(text: str) -> Endpoint:
    rest = text[len("serial:"):] if text.lower().startswith("serial:") else text
    device, _, baud = rest.partition(":")
    if not device:
        raise ValueError(f"{text!r}: a serial link needs a device, e.g. serial:/dev/ttyACM0:115200")
    if baud and not baud.isdigit():
        raise ValueError(f"{text!r}: baud rate {baud!r} is not a number")
    return Endpoint("serial", device=device, baud=int(baud) if baud else DEFAULT_BAUD)


_MEANINGS = {
    "tcp": "tcp:, which connects to a TCP server (as in pymavlink)",
    "tcpin": "tcpin:, a TCP server",
    "udpin": "udpin: or udp:, which listen for datagrams (as in pymavlink)",
    "udpout": "udpout:, which sends datagrams",
    "serial": "a serial port",
}


def _meaning(kind: str) -> str:
    return _MEANINGS[kind]


def _choices(allowed: Collection[str]) -> str:
    order = ["tcp", "tcpin", "udpin", "udpout", "serial"]
    return ", ".join(f"{k}:HOST:PORT" if k != "serial" else "serial:DEVICE[:BAUD]" for k in order if k in allowed)
