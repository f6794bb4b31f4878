"""How fast ``guardian sim`` runs while serving one client at full telemetry rates.

Starts the sim as a process (one core: it is a single asyncio thread) on
loopback UDP, as fast as it can go (``--speed 0``), with every stream on: the
rover's default streams, the drone's position, Remote ID and the obstacle
sensor. A plain pymavlink-based client in this process registers, sends a
heartbeat every second like a ground station, and decodes everything it gets.
The simulated time comes from the messages' own timestamps.

Then the same at a paced ``--speed 50``, to show the sim holds 50x.

Prints a few lines, then as its last line one JSON object with
``realtime_factor`` (simulated seconds per wall second, flat out) and
``msgs_per_s`` (messages the client received per wall second).

    python bench/sim.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402


def start_sim(workdir: Path, speed: str) -> tuple[subprocess.Popen, int]:
    scenario = workdir / "long.toml"
    # The rover drives north for hours; the drone, as fast as the rover, chases it from 32 m and
    # stays within the obstacle sensor's 50 m, so every stream carries data the whole time.
    scenario.write_text("drone = [20.0, 25.0]\ngoal = [5000.0, 0.0]\nrefuge = [-5.0, 2.0]\n")
    preset = workdir / "long-world.toml"
    preset.write_text("[world]\ntime_limit_s = 1000000\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "guardian.cli", "sim", "--listen", "udpin:127.0.0.1:0", "--scenario", str(scenario),
         "--config", str(preset), "--autostart", "--speed", speed, "--remote-id", "--obstacle"],
        cwd=REPO, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    for line in proc.stderr:
        match = re.search(r"listening udpin:127\.0\.0\.1:(\d+)", line)
        if match:
            port = int(match.group(1))
        if "ready" in line:
            return proc, port
    raise RuntimeError("the sim did not start")


def stop_sim(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


ROVER_STREAMS = (mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                 mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                 mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
                 mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, mavlink.MAVLINK_MSG_ID_HOME_POSITION,
                 mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, mavlink.MAVLINK_MSG_ID_VFR_HUD)


def serve_one_client(port: int, seconds: float, max_rates: bool = False) -> dict:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.settimeout(0.1)
    encoder = mavlink.MAVLink(None, 255, 190)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    heartbeat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    addr = ("127.0.0.1", port)
    sock.sendto(bytes(heartbeat.pack(encoder)), addr)
    if max_rates:  # every rover stream at 50 Hz, the most the sim gives
        for msg_id in ROVER_STREAMS:
            command = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                           msg_id, 20_000, 0, 0, 0, 0, 0)
            sock.sendto(bytes(command.pack(encoder)), addr)
            encoder.seq = (encoder.seq + 1) % 256
    count, bad, first, last, next_hb = 0, 0, None, None, time.monotonic() + 1.0
    seqs: dict[tuple[int, int], int] = {}
    gaps = 0
    start = time.monotonic()
    while (now := time.monotonic()) - start < seconds:
        if now >= next_hb:
            sock.sendto(bytes(heartbeat.pack(encoder)), addr)
            next_hb += 1.0
        try:
            data = sock.recv(65536)
        except socket.timeout:
            continue
        msg = parser.parse_char(data)
        while msg is not None:
            if msg.get_type() == "BAD_DATA":
                bad += 1
            else:
                count += 1
                src = (msg.get_srcSystem(), msg.get_srcComponent())
                seq = msg.get_seq()
                if src in seqs:
                    gaps += (seq - seqs[src] - 1) % 256
                seqs[src] = seq
                if msg.get_type() == "GLOBAL_POSITION_INT" and src == (1, 1):
                    stamp = (time.monotonic(), msg.time_boot_ms / 1000.0)
                    first = first or stamp
                    last = stamp
            msg = parser.parse_char(b"")
    sock.close()
    wall = last[0] - first[0]
    return {
        "realtime_factor": (last[1] - first[1]) / wall,
        "msgs_per_s": count / (time.monotonic() - start),
        "messages": count,
        "bad_frames": bad,
        "lost_by_client": gaps,
        "sim_s": last[1] - first[1],
        "wall_s": wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="wall seconds per measurement")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        proc, port = start_sim(Path(tmp), "0")
        try:
            flat = serve_one_client(port, args.seconds)
        finally:
            server = stop_sim(proc)
        print(f"flat out: {flat['sim_s']:.0f} s simulated in {flat['wall_s']:.2f} s wall = {flat['realtime_factor']:.0f}x; "
              f"client got {flat['messages']} messages ({flat['msgs_per_s']:.0f}/s), "
              f"{flat['lost_by_client']} lost in the client's socket, {flat['bad_frames']} bad")
        print("  server: " + server.strip().splitlines()[-1])
        proc, port = start_sim(Path(tmp), "50")
        try:
            paced = serve_one_client(port, min(args.seconds, 3.0))
        finally:
            stop_sim(proc)
        print(f"paced at --speed 50: {paced['realtime_factor']:.1f}x, {paced['msgs_per_s']:.0f} messages/s")
        proc, port = start_sim(Path(tmp), "0")
        try:
            heavy = serve_one_client(port, min(args.seconds, 3.0), max_rates=True)
        finally:
            stop_sim(proc)
        print(f"flat out, every rover stream at 50 Hz: {heavy['realtime_factor']:.0f}x, "
              f"{heavy['msgs_per_s']:.0f} messages/s, {heavy['lost_by_client']} lost in the client's socket")
    print(json.dumps({
        "realtime_factor": round(flat["realtime_factor"], 1),
        "msgs_per_s": round(flat["msgs_per_s"]),
        "paced_50x_factor": round(paced["realtime_factor"], 2),
        "paced_50x_msgs_per_s": round(paced["msgs_per_s"]),
        "client_lost": flat["lost_by_client"],
        "max_rates_realtime_factor": round(heavy["realtime_factor"], 1),
        "max_rates_msgs_per_s": round(heavy["msgs_per_s"]),
    }))


if __name__ == "__main__":
    main()
