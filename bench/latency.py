"""Reaction latency, CPU and memory of ``guardian run`` at 50 Hz telemetry. Last line: one JSON object.

    python bench/latency.py [--steady-s 15] [--reactions 200]

This script plays the autopilot and the drone over UDP on 127.0.0.1 and runs
the daemon as a separate process.
1. Steady phase: own state and a distant drone at 50 Hz each, heartbeats at
   1 Hz; the daemon's CPU time (/proc/PID/stat) over the phase is reported as
   a percentage of one core, its peak RSS (VmHWM) in MB.
2. Reaction phase: the drone jumps close for one message, then far again. The
   daemon runs a deliberately twitchy preset (a 2-sample distance slope at
   50 Hz, flee above 1) so that every jump is a reaction: the time from
   sending that threat message to receiving the daemon's DO_SET_MODE GUIDED
   is one latency sample (it includes two loopback hops). The rover's own
   state follows each threat message, as telemetry interleaves: the factors
   sample on the autopilot's clock, which own state carries, so a reading
   between two own states is acted on at the next one (at most one sample
   period later, 20 ms here; 1 s with the paper's windows). Every command is
   acknowledged at once.
3. Floor: the same steady traffic sent to a bare asyncio UDP receiver that
   does nothing with it (``floor_cpu_percent``): what the machine charges any
   Python process for waking up on 100 datagrams a second, so the guardian's
   own share is ``cpu_percent - floor_cpu_percent``.
Targets: p99 <= 2 ms, CPU <= 2 % of a core, RSS <= 80 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from guardian.mavlink.units import Geodetic, degE7_from_deg, geodetic_from_ned, mm_from_m  # noqa: E402

HOME = Geodetic(51.4545, -2.5879, 20.0)
RATE_HZ = 50
TWITCHY = """
[risk.distance]
samples = 2
period_s = 0.02
window = "sliding"
beta = 1.0
weight = 1.0
[risk.sound]
enabled = false
[risk.approach_speed]
enabled = false
[risk.battery]
enabled = false
[trigger]
enabled = ["flee"]
[trigger.thresholds]
flee = 1.0
protean = 1000.0
refuge = 1000.0
"""


class FakeVehicles:
    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.peer = None
        self.autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.drone = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
        self.reader = mavlink.MAVLink(None)
        self.reader.robust_parsing = True
        self.mode = 10
        self.start = time.monotonic()

    def ms(self) -> int:
        return int((time.monotonic() - self.start) * 1000)

    def send(self, message, sender=None) -> float:
        data = message.pack(sender or self.autopilot)
        stamp = time.perf_counter()
        if self.peer is not None:
            self.sock.sendto(data, self.peer)
        return stamp

    def position(self, north: float, east: float, down: float, sender=None) -> float:
        place = geodetic_from_ned(north, east, down, HOME)
        return self.send(mavlink.MAVLink_global_position_int_message(
            self.ms(), degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), mm_from_m(place.alt_m),
            mm_from_m(-down), 0, 0, 0, 0), sender)

    def heartbeat(self) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED, self.mode, 4, 3))

    def home(self) -> None:
        self.send(mavlink.MAVLink_home_position_message(
            degE7_from_deg(HOME.lat_deg), degE7_from_deg(HOME.lon_deg), mm_from_m(HOME.alt_m), 0, 0, 0,
            [1, 0, 0, 0], 0, 0, 0))

    def answer(self, timeout: float) -> list:
        """Read for up to ``timeout`` s, answering what an autopilot must; returns (time, message) pairs."""
        got = []
        deadline = time.perf_counter() + timeout
        while (left := deadline - time.perf_counter()) > 0:
            self.sock.settimeout(left)
            try:
                data, self.peer = self.sock.recvfrom(65536)
            except socket.timeout:
                break
            stamp = time.perf_counter()
            for message in self.reader.parse_buffer(data) or []:
                got.append((stamp, message))
                self._reply(message)
        return got

    def _reply(self, message) -> None:
        kind = message.get_type()
        if kind == "COMMAND_LONG":
            if message.command == mavlink.MAV_CMD_DO_SET_MODE:
                self.mode = int(message.param2)
            if message.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
                self.home()
            self.send(mavlink.MAVLink_command_ack_message(message.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 1, 191))
        elif kind == "MISSION_REQUEST_LIST":
            self.send(mavlink.MAVLink_mission_count_message(1, 191, 0, message.mission_type))


def proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def proc_peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


BARE_RECEIVER = """
import asyncio, socket, sys
class Sink(asyncio.DatagramProtocol):
    def connection_made(self, transport):
        transport.sendto(b"hello")  # so the sender learns where it is, as from the daemon's heartbeat
    def datagram_received(self, data, addr):
        pass
async def main():
    loop = asyncio.get_running_loop()
    await loop.create_datagram_endpoint(Sink, remote_addr=("127.0.0.1", int(sys.argv[1])))
    while True:
        await asyncio.sleep(0.1)
asyncio.run(main())
"""


def floor_cpu_percent(sock: socket.socket, seconds: float) -> float:
    receiver = subprocess.Popen([sys.executable, "-c", BARE_RECEIVER, str(sock.getsockname()[1])])
    try:
        vehicles = FakeVehicles(sock)
        vehicles.answer(1.0)
        period = 1.0 / RATE_HZ
        cpu_start, wall_start = proc_cpu_s(receiver.pid), time.monotonic()
        k = 0
        while time.monotonic() - wall_start < seconds:
            if k % RATE_HZ == 0:
                vehicles.heartbeat()
            vehicles.position(30.0, 0.0, -1.7, vehicles.drone)
            vehicles.position(0.0, 0.0, 0.0)
            vehicles.answer(period)
            k += 1
        return 100.0 * (proc_cpu_s(receiver.pid) - cpu_start) / (time.monotonic() - wall_start)
    finally:
        receiver.terminate()
        receiver.wait(10)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steady-s", type=float, default=15.0)
    parser.add_argument("--reactions", type=int, default=200)
    args = parser.parse_args()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "twitchy.toml"
        config.write_text(TWITCHY)
        daemon = subprocess.Popen(
            [sys.executable, "-m", "guardian.cli", "run", "--connect", f"udpout:127.0.0.1:{port}",
             "--config", str(config), "--log-dir", tmp],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )
        try:
            result = measure(FakeVehicles(sock), daemon.pid, args)
        finally:
            daemon.terminate()
            try:
                daemon.wait(10)
            except subprocess.TimeoutExpired:
                daemon.kill()
                daemon.wait()
    result["floor_cpu_percent"] = round(floor_cpu_percent(sock, args.steady_s), 2)
    print(json.dumps(result))


def measure(vehicles: FakeVehicles, pid: int, args) -> dict:
    period = 1.0 / RATE_HZ
    vehicles.answer(5.0)  # the daemon's first heartbeat tells us where it is
    if vehicles.peer is None:
        raise SystemExit("the daemon never sent a heartbeat")
    vehicles.heartbeat()
    vehicles.home()

    def tick(k: int, drone_north: float) -> float:
        # The drone's report, then the rover's own state that carries the new autopilot time: the
        # risk factors sample on that clock, so this is the earliest the guardian can react.
        if k % RATE_HZ == 0:
            vehicles.heartbeat()
        sent_at = vehicles.position(drone_north, 0.0, -1.7, vehicles.drone)
        vehicles.position(0.0, 0.0, 0.0)
        return sent_at

    k = 0
    for _ in range(2 * RATE_HZ):  # settle: home, mission download
        tick(k, 30.0)
        vehicles.answer(period)
        k += 1
    cpu_start, wall_start = proc_cpu_s(pid), time.monotonic()
    while time.monotonic() - wall_start < args.steady_s:
        tick(k, 30.0)
        vehicles.answer(period)
        k += 1
    cpu_percent = 100.0 * (proc_cpu_s(pid) - cpu_start) / (time.monotonic() - wall_start)

    latencies: list[float] = []
    misses = 0
    while len(latencies) + misses < args.reactions:
        sent_at = tick(k, 2.0)  # the jump
        k += 1
        reply = [(t, m) for t, m in vehicles.answer(period)
                 if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_DO_SET_MODE and m.param2 == 15]
        if reply:
            latencies.append((reply[0][0] - sent_at) * 1000.0)
        else:
            misses += 1
        for _ in range(6):  # far again long enough for the trigger to return to the task
            tick(k, 30.0)
            vehicles.answer(period)
            k += 1
    return {
        "p50_ms": round(percentile(latencies, 50), 3),
        "p99_ms": round(percentile(latencies, 99), 3),
        "max_ms": round(max(latencies), 3),
        "reactions": len(latencies),
        "missed": misses,
        "cpu_percent": round(cpu_percent, 2),
        "rss_mb": round(proc_peak_rss_mb(pid), 1),
        "telemetry_hz": RATE_HZ,
    }


if __name__ == "__main__":
    main()
