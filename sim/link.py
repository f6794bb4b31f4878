"""One MAVLink channel as bytes in / messages out, and back (sans-I/O).

``Codec.decode(data)`` turns received bytes into decoded pymavlink messages
and :class:`LinkError` records (garbage, corrupted or truncated frames,
unknown message ids, signing refusals) and never raises on bad input.
``Codec.encode(msg, sysid, compid)`` packs a message as MAVLink 2, signed when
a key is set. Each source (system, component) keeps its own sequence number
and signing stream, as a real router would.

Framing, signature checks, signing keys and timestamps, and connection
strings are guardian's (guardian/mavlink/framing.py, signing.py,
endpoints.py): the daemon and the simulator share one link layer. The
import goes this way only: guardian never imports sim.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")  # for pymavlink.mavutil importers after us (docs/design.md, "MAVLink profile")

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from guardian.mavlink.endpoints import Endpoint, parse_endpoint as parse_any_endpoint  # noqa: E402
from guardian.mavlink.framing import Framer, LinkError, decode, decoder  # noqa: E402
from guardian.mavlink.signing import REFUSALS as SIGNING_REFUSALS  # noqa: E402,F401
from guardian.mavlink.signing import SigningState, signing_key, signing_timestamp  # noqa: E402,F401
from sim.ardupilot_rover import UNSIGNED_ALLOWED_MSG_IDS  # noqa: E402  (the firmware's rule, the sim's copy)

#: The connection strings the simulator serves on; it never connects out (tcp:).
SERVED = frozenset({"tcpin", "udpin", "udpout"})
EndpointSpec = Endpoint  # the simulator's old name for a parsed connection string


@dataclass(frozen=True, slots=True)
class Out:
    """A message the emulation wants sent: from system/component ``src``, on
    ``channel`` (the one a request came in on) or on every channel when None."""

    msg: mavlink.MAVLink_message
    src: tuple[int, int] = (1, 1)
    channel: int | None = None


class Codec:
    """Decoder and encoders for one channel. ``key`` enables signing both ways.

    ``signing`` shares one signing state (stream table, local timestamp) between
    channels, as the MAVLink C library asks, so that a packet replayed from one
    channel onto another is a replay; without it the channel has its own.
    """

    def __init__(
        self,
        key: bytes | None = None,
        initial_timestamp: int = 0,
        link_id: int = 0,
        allow_unsigned: Collection[int] = UNSIGNED_ALLOWED_MSG_IDS,
        signing: SigningState | None = None,
    ):
        self.key = key
        self.link_id = link_id
        if signing is None and key is not None:
            signing = SigningState(key, initial_timestamp, unsigned_allowed=allow_unsigned)
        self.signing = signing
        self._initial_timestamp = initial_timestamp
        self._framer = Framer(signing)
        self._parser = decoder()
        self._encoders: dict[tuple[int, int], mavlink.MAVLink] = {}

    # ------------------------------------------------------------ decoding

    def decode(self, data: bytes, whole: bool = False) -> list[mavlink.MAVLink_message | LinkError]:
        """Everything ``data`` completes, in order. Partial frames wait for the next call, unless ``whole``
        says the data ends on a packet boundary (a datagram)."""
        return [item if isinstance(item, LinkError) else decode(item, self._parser)
                for item in self._framer.receive(data, whole)]

    # ------------------------------------------------------------ encoding

    def encode(self, msg: mavlink.MAVLink_message, sysid: int, compid: int) -> bytes:
        encoder = self._encoders.get((sysid, compid))
        if encoder is None:
            encoder = mavlink.MAVLink(None, sysid, compid)
            if self.key is not None:
                encoder.signing.secret_key = self.key
                encoder.signing.sign_outgoing = True
                encoder.signing.link_id = self.link_id
                encoder.signing.timestamp = self._initial_timestamp
            self._encoders[(sysid, compid)] = encoder
        if self.signing is not None:
            # "Timestamp Handling": what is signed next follows the newest timestamp accepted.
            encoder.signing.timestamp = max(encoder.signing.timestamp, self.signing.local_timestamp)
        data = msg.pack(encoder)
        encoder.seq = (encoder.seq + 1) % 256
        return bytes(data)


# ---------------------------------------------------------------- connection strings

def parse_endpoint(text: str) -> Endpoint:
    """A connection string the simulator serves on: ``tcpin:HOST:PORT`` (TCP clients), ``udpin:`` (or
    ``udp:``; every sender its own channel) or ``udpout:`` (to a ground station's 14550). Port 0 lets the
    system choose. ``tcp:`` connects out, as in pymavlink, which a simulator does not do: it says to write
    ``tcpin:``."""
    return parse_any_endpoint(text, SERVED, what="the simulator")
