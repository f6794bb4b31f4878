"""One MAVLink channel as bytes in / messages out, and back (sans-I/O).

``Codec.decode(data)`` turns received bytes into decoded pymavlink messages
and :class:`LinkError` records (garbage, corrupted or truncated frames,
unknown message ids, signing rejections) and never raises on bad input.
``Codec.encode(msg, sysid, compid)`` packs a message as MAVLink 2, signed when
a key is set. Each source (system, component) keeps its own sequence number
and signing stream, as a real router would.

Also here: :func:`parse_endpoint` for the pymavlink-style connection strings
the simulator listens on (``tcpin:HOST:PORT``, ``udpin:``, ``udpout:``).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from typing import Literal

os.environ.setdefault("MAVLINK20", "1")  # for anyone importing pymavlink.mavutil after us (DESIGN.md)

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from guardian.mavlink.ardupilot import UNSIGNED_ALLOWED_MSG_IDS  # noqa: E402

LinkErrorKind = Literal["garbage", "bad_frame", "unknown_msg_id", "unsigned", "bad_signature"]

_STX_V1, _STX_V2 = 0xFE, 0xFD
_IFLAG_SIGNED = 0x01
_SIGNING_EPOCH_S = 1420070400  # 2015-01-01T00:00:00Z: MAVLink signing timestamps count 10 us from here


@dataclass(frozen=True, slots=True)
class Out:
    """A message the emulation wants sent: from system/component ``src``, on
    ``channel`` (the one a request came in on) or on every channel when None."""

    msg: mavlink.MAVLink_message
    src: tuple[int, int] = (1, 1)
    channel: int | None = None


@dataclass(frozen=True, slots=True)
class LinkError:
    """Something on the link that is not a usable message, with how many bytes it spanned."""

    kind: LinkErrorKind
    size: int
    msg_id: int | None = None
    detail: str = ""


def signing_key(text: str) -> bytes:
    """The 32-byte MAVLink signing key for ``text``: 64 hex digits are the key itself,
    anything else is a passphrase hashed with SHA-256 (as MAVProxy's ``signing setup``)."""
    text = text.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    if not text:
        raise ValueError("empty signing key")
    return hashlib.sha256(text.encode()).digest()


def signing_timestamp(unix_s: float) -> int:
    """A MAVLink signing timestamp (10 us units since 2015-01-01) for a Unix time in seconds."""
    return max(0, int((unix_s - _SIGNING_EPOCH_S) * 100_000))


class Codec:
    """Decoder and encoders for one channel. ``key`` enables signing both ways."""

    def __init__(
        self,
        key: bytes | None = None,
        initial_timestamp: int = 0,
        link_id: int = 0,
        allow_unsigned: frozenset[int] = UNSIGNED_ALLOWED_MSG_IDS,
    ):
        self.key = key
        self.link_id = link_id
        self._timestamp = initial_timestamp
        self._allow_unsigned = allow_unsigned
        self._parser = self._new_parser()
        self._encoders: dict[tuple[int, int], mavlink.MAVLink] = {}

    # ------------------------------------------------------------ decoding

    def decode(self, data: bytes) -> list[mavlink.MAVLink_message | LinkError]:
        """Everything ``data`` completes, in order. Partial frames wait for the next call."""
        out: list[mavlink.MAVLink_message | LinkError] = []
        pending = bytes(data)
        while True:
            try:
                m = self._parser.parse_char(pending)
            except Exception as error:  # pymavlink should not raise with robust_parsing; never let it kill us
                out.append(LinkError("bad_frame", len(pending), detail=str(error)))
                self._parser = self._new_parser()
                return out
            pending = b""
            if m is None:
                return out
            if isinstance(m, mavlink.MAVLink_bad_data):
                error = self._classify(m)
                out.append(error)
                if error.kind == "bad_frame" and len(m.data) > 1:
                    # A truncated frame swallows the start of the next one: look for
                    # a frame start inside what was consumed, as a robust parser should.
                    pending = bytes(m.data[1:]) + self._take_buffer()
                continue
            if isinstance(m, mavlink.MAVLink_unknown):
                out.append(LinkError("unknown_msg_id", len(m.data), msg_id=_msg_id(m.data)))
                continue
            out.append(m)

    def _classify(self, bad: mavlink.MAVLink_bad_data) -> LinkError:
        data, reason = bytes(bad.data), str(bad.reason)
        if reason.startswith("Bad prefix"):
            return LinkError("garbage", len(data), detail=reason)
        msg_id = _msg_id(data)
        if reason.startswith("Invalid signature"):
            signed = len(data) > 2 and data[0] == _STX_V2 and data[2] & _IFLAG_SIGNED
            return LinkError("bad_signature" if signed else "unsigned", len(data), msg_id=msg_id)
        return LinkError("bad_frame", len(data), msg_id=msg_id, detail=reason)

    def _take_buffer(self) -> bytes:
        parser = self._parser
        rest = bytes(parser.buf[parser.buf_index:])
        self._parser = self._new_parser(parser)
        return rest

    def _new_parser(self, previous: mavlink.MAVLink | None = None) -> mavlink.MAVLink:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        if previous is not None:
            parser.signing = previous.signing  # keep the replay-protection state
        elif self.key is not None:
            parser.signing.secret_key = self.key
            parser.signing.timestamp = self._timestamp
            allowed = self._allow_unsigned
            parser.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in allowed
        return parser

    # ------------------------------------------------------------ encoding

    def encode(self, msg: mavlink.MAVLink_message, sysid: int, compid: int) -> bytes:
        encoder = self._encoders.get((sysid, compid))
        if encoder is None:
            encoder = mavlink.MAVLink(None, sysid, compid)
            if self.key is not None:
                encoder.signing.secret_key = self.key
                encoder.signing.sign_outgoing = True
                encoder.signing.link_id = self.link_id
                encoder.signing.timestamp = self._timestamp
            self._encoders[(sysid, compid)] = encoder
        data = msg.pack(encoder)
        encoder.seq = (encoder.seq + 1) % 256
        return bytes(data)


def _msg_id(frame: bytes) -> int | None:
    if len(frame) >= 10 and frame[0] == _STX_V2:
        return frame[7] | frame[8] << 8 | frame[9] << 16
    if len(frame) >= 6 and frame[0] == _STX_V1:
        return frame[5]
    return None


# ---------------------------------------------------------------- connection strings

EndpointKind = Literal["tcpin", "udpin", "udpout"]


@dataclass(frozen=True, slots=True)
class EndpointSpec:
    kind: EndpointKind
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str) -> EndpointSpec:
    """A pymavlink-style connection string the simulator serves on.

    ``tcpin:HOST:PORT`` (or ``tcp:``, which ArduPilot SITL also uses for a
    listening port) accepts TCP clients; ``udpin:HOST:PORT`` listens for UDP
    and answers whoever sent last; ``udpout:HOST:PORT`` sends to a UDP
    listener (a ground station on 14550). Port 0 lets the system choose.
    """
    kind, sep, rest = text.strip().partition(":")
    kind = kind.lower()
    if kind == "tcp":
        kind = "tcpin"
    if not sep or kind not in ("tcpin", "udpin", "udpout"):
        raise ValueError(f"'{text}': expected tcpin:HOST:PORT, tcp:HOST:PORT, udpin:HOST:PORT or udpout:HOST:PORT")
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise ValueError(f"'{text}': expected HOST:PORT after '{kind}:'")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"'{text}': port '{port_text}' is not a number") from None
    if not 0 <= port <= 65535 or (port == 0 and kind == "udpout"):
        raise ValueError(f"'{text}': port {port} out of range")
    return EndpointSpec(kind, host, port)  # type: ignore[arg-type]
