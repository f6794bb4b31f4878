"""The link layer under attack: framer cost a byte, and the signing stream table under a flood. Last line: JSON.

    python bench/link_layer.py [--megabytes 2] [--streams 100000]

- ``framer_us_per_byte``: guardian/mavlink/framing.py on 4 KiB datagrams of
  each kind of input: random bytes, runs of 0xFD or 0xFE (the old framer paid
  90 times more for 0xFD than for random bytes), the densest headers that pass
  its pattern (a v2 header with an unknown id every 3 bytes, a plausible v2
  header with a bad CRC every 12), and real telemetry (GLOBAL_POSITION_INT).
- ``stream_table``: what 100,000 packets each claiming a stream of its own
  leave behind, in entries and in bytes still allocated (tracemalloc): forged
  ones (a wrong key, the largest timestamp) into pymavlink 2.4.50's
  check_signature and into guardian's SigningState, and genuine ones (the key,
  a key holder opening streams without end) into guardian's, capped at 64.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from guardian.mavlink.framing import Framer  # noqa: E402
from guardian.mavlink.signing import MAX_TIMESTAMP, SigningState  # noqa: E402
from tests.signing_helpers import KEY, T0, WRONG_KEY, heartbeat, sign  # noqa: E402

CHUNK = 4096


def inputs(size: int) -> dict[str, bytes]:
    sender = mavlink.MAVLink(None, 1, 1)
    position = bytes(mavlink.MAVLink_global_position_int_message(1, 2, 3, 4, 5, 6, 7, 8, 9).pack(sender))
    ftp = mavlink.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL
    plausible = bytes([0xFD, 254, 0, 0, 0, 1, 1, ftp & 0xFF, ftp >> 8, 0, 0, 0])  # claims 279 bytes, CRC fails
    return {
        "random": random.Random(1).randbytes(size),
        "0xFD run": b"\xfd" * size,
        "0xFE run": b"\xfe" * size,
        "v2 unknown-id header every 3 bytes": b"\xfd\xff\x00" * (size // 3),
        "plausible v2 header every 12 bytes": plausible * (size // 12),
        "telemetry": position * (size // len(position)),
    }


def framer_cost(data: bytes) -> dict:
    framer = Framer()
    start = time.perf_counter()
    for at in range(0, len(data), CHUNK):
        framer.receive(data[at:at + CHUNK], whole=True)
    seconds = time.perf_counter() - start
    return {"us_per_byte": round(seconds / len(data) * 1e6, 4), "candidates_per_byte": round(
        framer.candidates / len(data), 4), "frames": framer.frames}


def retained(feed, count: int) -> int:
    """Bytes still allocated after ``feed(k)`` for k < count (packets made and dropped one at a time)."""
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        for k in range(count):
            feed(k)
        return tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()


def stream_table(count: int) -> dict:
    template = bytes(heartbeat().pack(mavlink.MAVLink(None, 1, 1)))

    def stream(k: int, key: bytes, timestamp: int) -> bytes:
        return sign(template, k % 255 + 1, k // 255 % 255 + 1, k // 65025 % 256, timestamp, key)

    parser = mavlink.MAVLink(None)
    parser.signing.secret_key = KEY
    parser.signing.allow_unsigned_callback = lambda _mav, _msg_id: False

    def pymavlink_forged(k: int) -> None:
        try:
            parser.decode(bytearray(stream(k, WRONG_KEY, MAX_TIMESTAMP)))
        except mavlink.MAVError:
            pass

    forged_state = SigningState(KEY)
    forged_framer = Framer(forged_state)
    genuine_state = SigningState(KEY)
    genuine_framer = Framer(genuine_state)
    out = {
        "packets": count,
        "pymavlink_forged_bytes": retained(pymavlink_forged, count),
        "guardian_forged_bytes": retained(
            lambda k: forged_framer.receive(stream(k, WRONG_KEY, MAX_TIMESTAMP), whole=True), count),
        "guardian_genuine_bytes": retained(
            lambda k: genuine_framer.receive(stream(k, KEY, T0 + k), whole=True), count),
    }
    out.update(pymavlink_forged_entries=len(parser.signing.stream_timestamps),
               guardian_forged_entries=len(forged_state.streams), guardian_genuine_entries=len(genuine_state.streams),
               guardian_cap=genuine_state.max_streams)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=2.0, help="bytes of each input for the framer")
    parser.add_argument("--streams", type=int, default=100_000, help="packets in the stream-table flood")
    args = parser.parse_args()
    size = int(args.megabytes * 1e6)
    costs = {name: framer_cost(data) for name, data in inputs(size).items()}
    for name, cost in costs.items():
        print(f"framer  {name:36} {cost['us_per_byte']:8.4f} us/byte  {cost['candidates_per_byte']:.3f} starts/byte")
    table = stream_table(args.streams)
    print(f"streams {table['packets']} forged: pymavlink {table['pymavlink_forged_entries']} entries "
          f"(+{table['pymavlink_forged_bytes'] / 1e6:.1f} MB), guardian {table['guardian_forged_entries']} "
          f"(+{table['guardian_forged_bytes'] / 1e3:.1f} kB); genuine: guardian {table['guardian_genuine_entries']} "
          f"of {table['guardian_cap']} (+{table['guardian_genuine_bytes'] / 1e3:.1f} kB)")
    random_cost = costs["random"]["us_per_byte"]
    print(json.dumps({"framer_us_per_byte": {k: v["us_per_byte"] for k, v in costs.items()},
                      "worst_over_random": round(max(v["us_per_byte"] for v in costs.values()) / random_cost, 1),
                      "stream_table": table, "cpu": os.cpu_count()}))


if __name__ == "__main__":
    main()
