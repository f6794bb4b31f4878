"""Fuzzing guardian live: `guardian sim` and `guardian run` as processes on loopback, fuzz by UDP. Last line: JSON.

    python bench/fuzz_live.py [--frames 1000000] [--rate 5000] [--seed 0] [--out runs/fuzz_live]

Where bench/fuzz.py fuzzes GuardianService in memory, this runs the real
daemon: its asyncio links, sockets, logs and signal handling. Topology, all
on 127.0.0.1 with ports the system picks (port 0, read back from each
process's log, never probed for):

- ``guardian run`` listens for the autopilot (``udpin``) and for threat
  sources (``--threats udpin``): guardian's preset, the efficacy suite's fast
  world, set 9, as ``guardian demo`` plays it;
- ``guardian sim`` sends to guardian's autopilot port (``udpout``) and serves
  the operator on its own port, where this script arms the rover and sets
  AUTO once guardian has the mission (guardian/demo.py's start_delivery);
- once the encounter has begun, ``--frames`` frames from bench/fuzz.py's
  generator (random valid messages from random system ids, a quarter claiming
  the autopilot's, and mutated frames) go by UDP to guardian's two ports,
  ``--autopilot-share`` of them to the autopilot's, at ``--rate`` a second;
- then guardian gets SIGTERM.

Checked: guardian stayed up throughout, exited 0 on SIGTERM, and its decision
log holds no advisory, no believed reboot, no home change and no identity
change (the simulated autopilot makes none: it never reboots, and its home is
fixed). Counted from guardian's own "stopped" record: what it took and
refused. UDP may drop frames a busy guardian has no room for (the kernel's
receive buffer): the sent count is what left this process.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from bench.fuzz import FrameSource  # noqa: E402
from guardian.demo import (  # noqa: E402
    DEMO_SET, DEMO_WORLD, GUARDIAN_PRESET, STOP_TIMEOUT_S, Processes, daemon_endpoint, mission_loaded,
    sim_endpoints, start_delivery, wait_for)
from guardian.logs.decisions import read_decisions  # noqa: E402

READY_TIMEOUT_S = 90.0  # a loaded machine (a campaign beside it) can take a minute to start both
ENCOUNTER_START_S = 3.0  # wall seconds after AUTO before the fuzz: the drone is up, guardian deciding
BURST = 100  # frames sent back to back, then a pause to hold --rate
#: What the simulated autopilot never does, so any of these in guardian's log came from the fuzz.
FALSE_KINDS = ("advisory", "autopilot_rebooted", "home_moved")
IDENTITY_CHANGED = "autopilot identity changed"


@dataclass
class LiveFuzzResult:
    frames_sent: int
    to_autopilot_port: int
    to_threats_port: int
    stayed_up: bool
    exit_status: int | None
    false_changes: dict[str, int]
    counters: dict
    links_refused: dict
    decisions: int
    wall_s: float
    fuzz_s: float

    @property
    def ok(self) -> bool:
        return self.stayed_up and self.exit_status == 0 and not any(self.false_changes.values())

    def as_dict(self) -> dict:
        return {**self.__dict__, "ok": self.ok}


def port_of(endpoint: str) -> int:
    return int(endpoint.rsplit(":", 1)[1])


def send_fuzz(frames: int, rate: float, seed: int, valid_share: float, autopilot_share: float,
              ports: dict[str, int], alive: subprocess.Popen) -> dict[str, int]:
    """``frames`` fuzz frames to guardian's ports at ``rate`` a second; how many went to each. Stops early
    only if guardian exits (which the caller reports)."""
    source = FrameSource(np.random.default_rng(seed), valid_share)
    sent = {"autopilot": 0, "threats": 0}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        started = time.monotonic()
        total = 0
        while total < frames:
            for _ in range(min(BURST, frames - total)):
                link = "autopilot" if source.rng.random() < autopilot_share else "threats"
                data = source.next()
                if data:
                    sock.sendto(data, ("127.0.0.1", ports[link]))
                sent[link] += 1
                total += 1
            if alive.poll() is not None:
                break
            ahead = total / rate - (time.monotonic() - started)
            if ahead > 0:
                time.sleep(ahead)
    return sent


def run_live_fuzz(frames: int, rate: float, seed: int, out: Path, valid_share: float = 0.7,
                  autopilot_share: float = 0.5, speed: float = 1.0, processes: Processes | None = None) -> LiveFuzzResult:
    """The whole run; every process it started is stopped before it returns or raises (``processes``, if
    given, is where they are listed, for a caller to check)."""
    started = time.perf_counter()
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("guardian.tlog", "decisions.jsonl"):
        (out / stale).unlink(missing_ok=True)
    processes = processes if processes is not None else Processes()
    guardian_lines: list[str] = []
    try:
        guardian = processes.start(
            ["run", "--connect", "udpin:127.0.0.1:0", "--threats", "udpin:127.0.0.1:0",
             "--config", str(GUARDIAN_PRESET), "--log-dir", str(out)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        threading.Thread(target=lambda: guardian_lines.extend(iter(guardian.stderr.readline, "")),
                         daemon=True).start()
        ports = {role: port_of(daemon_endpoint(guardian_lines, role, guardian, READY_TIMEOUT_S))
                 for role in ("autopilot", "threats")}
        sim = processes.start(
            ["sim", "--listen", f"udpout:127.0.0.1:{ports['autopilot']}", "--listen", "udpin:127.0.0.1:0",
             "--set", str(DEMO_SET), "--config", str(DEMO_WORLD), "--speed", str(speed)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        operator_port = port_of(sim_endpoints(sim, lambda line: None, READY_TIMEOUT_S)[1])
        decisions = out / "decisions.jsonl"
        wait_for(lambda: mission_loaded(decisions), READY_TIMEOUT_S, "guardian downloading the mission",
                 [sim, guardian])
        start_delivery(operator_port)
        time.sleep(ENCOUNTER_START_S)
        fuzz_started = time.perf_counter()
        sent = send_fuzz(frames, rate, seed, valid_share, autopilot_share, ports, guardian)
        fuzz_s = time.perf_counter() - fuzz_started
        stayed_up = guardian.poll() is None
        if stayed_up:
            guardian.send_signal(signal.SIGTERM)
            try:
                guardian.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                pass  # stop_all kills it; exit_status stays None: not a clean stop
        exit_status = guardian.poll()
    finally:
        processes.stop_all()
    records, _ = read_decisions(out / "decisions.jsonl")
    false = {kind: sum(1 for r in records if r.get("kind") == kind) for kind in FALSE_KINDS}
    false["identity_changed"] = sum(1 for r in records
                                    if r.get("kind") == "status" and IDENTITY_CHANGED in r.get("text", ""))
    stopped = next((r for r in reversed(records) if r.get("kind") == "stopped"), {})
    return LiveFuzzResult(
        frames_sent=sent["autopilot"] + sent["threats"], to_autopilot_port=sent["autopilot"],
        to_threats_port=sent["threats"], stayed_up=stayed_up, exit_status=exit_status, false_changes=false,
        counters=stopped.get("counters", {}), links_refused=stopped.get("links_refused", {}),
        decisions=sum(1 for r in records if r.get("kind") == "decision"),
        wall_s=round(time.perf_counter() - started, 1), fuzz_s=round(fuzz_s, 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--rate", type=float, default=5000.0, help="fuzz frames a second")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--valid", type=float, default=0.7, help="share of valid frames (the rest are mutated)")
    parser.add_argument("--autopilot-share", type=float, default=0.5,
                        help="share of the frames sent to guardian's autopilot port (the rest: its threats port)")
    parser.add_argument("--out", type=Path, default=Path("runs/fuzz_live"))
    args = parser.parse_args()
    if args.frames < 1 or args.rate <= 0 or not 0 <= args.valid <= 1 or not 0 <= args.autopilot_share <= 1:
        parser.error("--frames >= 1, --rate > 0, and --valid and --autopilot-share in [0, 1]")
    result = run_live_fuzz(args.frames, args.rate, args.seed, args.out, args.valid, args.autopilot_share)
    counters = result.counters
    print(f"{result.frames_sent} frames sent in {result.fuzz_s:.0f} s ({result.to_autopilot_port} to the autopilot "
          f"port, {result.to_threats_port} to the threats port); guardian took {counters.get('received', 0)} "
          f"packets in all, {result.decisions} decision records")
    print(f"guardian stayed up: {result.stayed_up}; exit status on SIGTERM: {result.exit_status}; "
          f"false changes: {result.false_changes}")
    print(json.dumps({**result.as_dict(), "seed": args.seed, "rate": args.rate}))


if __name__ == "__main__":
    main()
