"""Replay speed: messages per second through the tlog reader, codec and decision core. Last line: JSON.

    python bench/replay.py [--minutes 10] [--rate 10]

Two logs, built in memory, each replayed with `guardian.replay.replay` on one core:
- ``msgs_per_s``: what an autopilot really streams, as the daemon logs it: the
  bundled simulator's rover autopilot (heartbeat, GLOBAL_POSITION_INT,
  LOCAL_POSITION_NED, ATTITUDE, SYS_STATUS, BATTERY_STATUS, GPS_RAW_INT,
  VFR_HUD, HOME_POSITION, MISSION_CURRENT at its default rates) and the drone
  (heartbeat, GLOBAL_POSITION_INT at 10 Hz), through the paper's encounter for
  set 3 and then served on for the rest of --minutes. The messages guardian does
  not use are checked, not decoded. Target: at least 40,000 per second.
- ``relevant_msgs_per_s``: the worst case, a log of nothing but what guardian acts
  on (own position, drone position at --rate Hz, heartbeat and battery at 1 Hz),
  with a drone that sweeps in and out once a minute.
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
        put(t, position(t, 11.0 + 10.0 * math.cos(2 * math.pi * t / 60), 0.5, -1.7), drone)
    return handle.getvalue(), count


def autopilot_tlog(minutes: float) -> tuple[bytes, int]:
    """What the bundled simulator's autopilot and drone stream over ``minutes``, as a .tlog."""
    import numpy as np

    from sim.autopilot import RoverAutopilot, SimOptions
    from sim.campaign import load_campaign
    from sim.link import Codec
    from sim.scenarios import generate
    from sim.world import World

    campaign = load_campaign(ROOT / "config/campaigns/paper.toml")
    world = campaign.world_for("persistent").model_copy(update={"time_limit_s": 80.0})
    autopilot = RoverAutopilot(World(world), generate(campaign.seed, 3, world), np.random.default_rng(3),
                               SimOptions(autostart=True))
    codec = Codec()
    handle = io.BytesIO()
    writer = TlogWriter(handle)
    count = 0
    now = 0.0
    while now < minutes * 60:
        now = round(now + 0.02, 6)
        for out in autopilot.advance_to(now):
            writer.write(T0_US + int(now * 1e6), codec.encode(out.msg, *out.src))
            count += 1
    return handle.getvalue(), count


def timed_replay(data: bytes) -> tuple[float, object]:
    best, result = None, None
    for _ in range(3):  # best of three: the machine may be busy
        started = time.perf_counter()
        result = replay(data, GuardianConfig())
        wall = time.perf_counter() - started
        best = wall if best is None else min(best, wall)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=10.0)
    args = parser.parse_args()
    realistic, written = autopilot_tlog(args.minutes)
    wall, result = timed_replay(realistic)
    relevant, relevant_written = synthetic_tlog(args.minutes, args.rate)
    relevant_wall, relevant_result = timed_replay(relevant)
    print(f"autopilot log: {result.messages} messages ({written} written), {len(result.behaviours())} behaviour "
          f"changes, {wall:.2f} s; relevant-only log: {relevant_result.messages} messages in {relevant_wall:.2f} s",
          file=sys.stderr)
    print(json.dumps({
        "messages": result.messages, "wall_s": round(wall, 3), "msgs_per_s": round(result.messages / wall),
        "behaviour_changes": len(result.behaviours()), "skipped": len(result.skipped),
        "relevant_messages": relevant_result.messages,
        "relevant_msgs_per_s": round(relevant_result.messages / relevant_wall), "log_minutes": args.minutes,
    }))


if __name__ == "__main__":
    main()
