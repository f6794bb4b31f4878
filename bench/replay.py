"""Replay speed: messages per second through codec and decision core. Last line: one JSON object.

    python bench/replay.py [--minutes 10] [--rate 10]

Writes a synthetic .tlog in memory (an ArduPilot rover's heartbeat, home,
own position and battery, and a drone that comes and goes, at --rate Hz each),
then times `guardian.replay.replay` over it on one core. Target: at least
40,000 messages per second.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from guardian.config import GuardianConfig  # noqa: E402
from guardian.logs.tlog import TlogWriter  # noqa: E402
from guardian.mavlink.units import Geodetic, degE7_from_deg, geodetic_from_ned, mm_from_m  # noqa: E402
from guardian.replay import replay  # noqa: E402

HOME = Geodetic(51.4545, -2.5879, 20.0)
T0_US = 1_765_000_000_000_000


def synthetic_tlog(minutes: float, rate_hz: float) -> tuple[bytes, int]:
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    drone = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    handle = io.BytesIO()
    writer = TlogWriter(handle)
    count = 0

    def put(t: float, message, sender) -> None:
        nonlocal count
        writer.write(T0_US + int(t * 1e6), message.pack(sender))
        count += 1

    def position(t: float, north: float, east: float, down: float):
        place = geodetic_from_ned(north, east, down, HOME)
        return mavlink.MAVLink_global_position_int_message(
            int(t * 1000), degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), mm_from_m(place.alt_m),
            mm_from_m(-down), 0, 0, 0, 0)

    put(0.0, mavlink.MAVLink_home_position_message(degE7_from_deg(HOME.lat_deg), degE7_from_deg(HOME.lon_deg),
                                                   mm_from_m(HOME.alt_m), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), autopilot)
    steps = int(minutes * 60 * rate_hz)
    for k in range(steps):
        t = k / rate_hz
        if k % int(rate_hz) == 0:
            put(t, mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 10, 4, 3), autopilot)
            put(t, mavlink.MAVLink_battery_status_message(0, 0, 0, 0, [65535] * 10, -1, -1, -1,
                                                          max(0, 100 - int(t / 60))), autopilot)
        put(t, position(t, 0.5 * math.sin(t / 20), 0.0, 0.0), autopilot)
        # A drone that sweeps in to 1 m and back out to 21 m once a minute.
        put(t, position(t, 11.0 + 10.0 * math.cos(2 * math.pi * t / 60), 2.0, -1.7), drone)
    return handle.getvalue(), count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=10.0)
    args = parser.parse_args()
    data, count = synthetic_tlog(args.minutes, args.rate)
    started = time.perf_counter()
    result = replay(data, GuardianConfig())
    wall = time.perf_counter() - started
    changes = len(result.behaviours())
    print(f"{result.messages} messages ({count} written), {changes} behaviour changes, {wall:.2f} s", file=sys.stderr)
    print(json.dumps({"messages": result.messages, "wall_s": round(wall, 3),
                      "msgs_per_s": round(result.messages / wall), "behaviour_changes": changes,
                      "log_minutes": args.minutes}))


if __name__ == "__main__":
    main()
