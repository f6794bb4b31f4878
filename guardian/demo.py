"""``guardian demo``: the bundled simulator and the guardian daemon as two processes on loopback.

1. ``guardian sim`` serves one seeded encounter (an ArduPilot-like rover and a drone) on
   two UDP ports: one for the guardian, one for the operator.
2. ``guardian run`` connects to the first, downloads the mission and the rally points.
3. This process, as the operator's ground station, arms the rover and sets AUTO: the
   delivery starts and the drone takes off.
4. When the sim reports the end (goal, capture or time-out) both processes are stopped
   and the guardian's decision log is summarised.
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from guardian.logs.decisions import read_decisions
from guardian.replay import behaviour_changes
from guardian.resources import config_root

#: Where the guardian package lives: the children import it from here whether it runs from a
#: checkout (not installed) or a wheel.
PACKAGE_PARENT = Path(__file__).resolve().parents[1]
OPERATOR_SYSTEM = 255
READY_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 10.0
SIM_LINGER_S = 5.0  # the sim keeps serving this long after the encounter ends
WIND_DOWN_S = 0.5  # then the guardian is stopped, with the sim still there to answer


class DemoError(RuntimeError):
    pass


#: What ``guardian demo`` plays with no options: guardian's own preset in the efficacy suite's "fast"
#: world, on a set (9 of the tuning seed) that doing nothing loses: C is caught at 20 s.
GUARDIAN_PRESET = config_root() / "guardian.toml"
DEMO_WORLD = config_root() / "campaigns" / "efficacy" / "fast.toml"
DEMO_SET = 9
#: ``--config A|B|C``: the paper's configurations in the paper's world, as before.
PAPER_PRESET = config_root() / "paper-2017.toml"
PAPER_SET = 7


@dataclass
class DemoPlan:
    seed: int = 2017
    set_index: int = DEMO_SET
    mode: str = "persistent"
    preset: Path = GUARDIAN_PRESET  # the guardian's configuration
    configuration: str | None = None  # A, B or C restricts the preset's trigger; None keeps its own
    world: Path | None = DEMO_WORLD  # what the simulator serves (a preset's or campaign's [world]); None: preset
    speed: float = 10.0
    out: Path = Path("runs/demo")
    time_limit_s: float = 180.0  # wall seconds for the whole encounter
    firmware: str = "ardupilot"  # the simulated autopilot's personality (guardian sim --firmware)

    @property
    def world_file(self) -> Path:
        return self.preset if self.world is None else self.world


def sim_endpoints(sim: subprocess.Popen, on_line: Callable[[str], None], timeout: float = READY_TIMEOUT_S) -> list[str]:
    """What ``guardian sim`` serves on, with the ports it really got (``--listen ...:0``), in order.

    Read from its stderr as it starts: ``listening udpin:127.0.0.1:PORT`` for each endpoint, then ``ready``. No
    port is probed for and given up, for another process to take in between. A thread goes on reading; every
    line goes to ``on_line``.
    """
    lines: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        try:
            for line in sim.stderr:
                on_line(line)
                lines.put(line)
        except (OSError, ValueError):  # the stream closed under the reader: the process is being stopped
            pass
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    endpoints, deadline = [], time.monotonic() + timeout
    while True:
        try:
            line = lines.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            raise DemoError(f"the simulator did not start within {timeout:.0f} s") from None
        if line is None:
            raise DemoError(f"the simulator exited early with status {sim.wait()}")
        if line.startswith("guardian sim: listening "):
            endpoints.append(line.split()[-1])
        elif line.startswith("guardian sim: ready"):
            return endpoints


def daemon_endpoint(log_lines: list[str], role: str, daemon: subprocess.Popen, timeout: float = READY_TIMEOUT_S) -> str:
    """The endpoint ``guardian run``'s ``role`` link is on, as it logged it (a listener's real port, for
    ``udpin:...:0``); ``log_lines``: its stderr so far, filled by the caller's reader."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in list(log_lines):
            match = re.search(rf"guardian {role} link on (\S+)", line)
            if match:
                return match.group(1)
        if daemon.poll() is not None:
            raise DemoError(f"guardian exited with {daemon.returncode} before logging its {role} link")
        time.sleep(0.05)
    raise DemoError(f"guardian logged no {role} link within {timeout:.0f} s")


def _logger(log) -> Callable[[str], None]:
    def write(line: str) -> None:
        try:
            log.write(line)
            log.flush()
        except ValueError:  # the demo closed the log before the sim's last line: nothing left to keep it for
            pass
    return write


@dataclass
class Processes:
    started: list[subprocess.Popen] = field(default_factory=list)

    def start(self, args: list[str], **kwargs) -> subprocess.Popen:
        path = os.pathsep.join(filter(None, (str(PACKAGE_PARENT), os.environ.get("PYTHONPATH"))))
        process = subprocess.Popen([sys.executable, "-m", "guardian.cli", *args], env={**os.environ, "PYTHONPATH": path},
                                   **kwargs)
        self.started.append(process)
        return process

    def stop_all(self) -> None:
        for process in self.started:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process in self.started:
            try:
                process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def wait_for(condition, timeout: float, what: str, alive: list[subprocess.Popen]) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        for process in alive:
            if process.poll() is not None:
                raise DemoError(f"{what}: a process exited early with status {process.returncode}")
        if time.monotonic() > deadline:
            raise DemoError(f"{what}: not within {timeout:.0f} s")
        time.sleep(0.05)


def mission_loaded(decisions: Path) -> bool:
    if not decisions.exists():
        return False
    records, _ = read_decisions(decisions)
    kinds = {r.get("kind") for r in records}
    return "mission" in kinds and "refuges" in kinds


#: DO_SET_MODE params 1-3 that start the mission, as each firmware numbers it: ArduPilot Rover's AUTO is custom
#: mode 10 (Rover/mode.h); PX4's Mission is main mode 4 (AUTO), sub mode 4 (MISSION) (px4_custom_mode.h).
MISSION_MODE = {"ardupilot": (1, 10, 0), "px4": (1, 4, 4)}


def start_delivery(port: int, timeout: float = 10.0, firmware: str = "ardupilot", key: bytes | None = None) -> None:
    """As the operator's ground station: arm the rover and start its mission, each confirmed by its ACK.
    ``key``: the link is signed (a ``guardian sim --signing-key`` refuses unsigned commands)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    from guardian.mavlink.signing import signing_timestamp

    link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=OPERATOR_SYSTEM, source_component=190)
    if key is not None:
        link.setup_signing(key, sign_outgoing=True, initial_timestamp=signing_timestamp(time.time()))
    try:
        deadline = time.monotonic() + timeout
        while True:
            link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if link.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is not None:
                break
            if time.monotonic() > deadline:
                raise DemoError("the simulator never answered the operator's heartbeat")
        for command, params in (
            (mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0)),
            (mavutil.mavlink.MAV_CMD_DO_SET_MODE, MISSION_MODE[firmware]),
        ):
            for attempt in range(4):
                link.mav.command_long_send(1, 1, command, attempt, *params, 0, 0, 0, 0)
                ack = link.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5,
                                      condition=f"COMMAND_ACK.command=={command}")
                if ack is not None:
                    break
            else:
                raise DemoError(f"no COMMAND_ACK for command {command}")
            if ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
                raise DemoError(f"command {command} refused (result {ack.result})")
    finally:
        link.close()


def run_demo(plan: DemoPlan) -> dict:
    plan.out = plan.out.resolve()  # the children are handed it by path
    plan.out.mkdir(parents=True, exist_ok=True)
    for stale in ("guardian.tlog", "decisions.jsonl"):
        (plan.out / stale).unlink(missing_ok=True)
    processes = Processes()
    sim_log = open(plan.out / "sim.log", "w")
    daemon_log = open(plan.out / "guardian.log", "w")
    try:
        sim = processes.start(
            ["sim", "--listen", "udpin:127.0.0.1:0", "--listen", "udpin:127.0.0.1:0",  # the guardian's, the operator's
             "--seed", str(plan.seed), "--set", str(plan.set_index), "--mode", plan.mode, "--speed", str(plan.speed),
             "--config", str(plan.world_file), "--once", "--linger", str(SIM_LINGER_S), "--firmware", plan.firmware],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        guardian_port, operator_port = [int(e.rsplit(":", 1)[1]) for e in sim_endpoints(sim, _logger(sim_log))]
        outcome_line: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: [outcome_line.put(line) for line in sim.stdout], daemon=True).start()
        run_args = ["run", "--connect", f"udpout:127.0.0.1:{guardian_port}", "--config", str(plan.preset),
                    "--log-dir", str(plan.out)]
        if plan.configuration:
            run_args += ["--configuration", plan.configuration]
        daemon = processes.start(run_args, stdout=daemon_log, stderr=subprocess.STDOUT)
        decisions = plan.out / "decisions.jsonl"
        wait_for(lambda: mission_loaded(decisions), READY_TIMEOUT_S, "guardian downloading the mission", [sim, daemon])
        start_delivery(operator_port, firmware=plan.firmware)
        try:
            outcome = json.loads(outcome_line.get(timeout=plan.time_limit_s))
        except queue.Empty:
            raise DemoError(f"the encounter did not end within {plan.time_limit_s:.0f} s of wall time") from None
        # The sim lingers: let the guardian see the rover parked, then stop it while the sim still answers.
        time.sleep(WIND_DOWN_S)
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(STOP_TIMEOUT_S)
    finally:
        processes.stop_all()
        sim_log.close()
        daemon_log.close()
    return summarise(outcome, plan, daemon.returncode)


def summarise(outcome: dict, plan: DemoPlan, daemon_status: int | None) -> dict:
    """The run in the encounter's own time (seconds since the delivery started, as the campaign counts)."""
    records, _ = read_decisions(plan.out / "decisions.jsonl")
    start = outcome.get("started_at_s") or 0.0
    end_t = outcome.get("t_s")

    def since_start(t: float | None) -> float | None:
        return None if t is None else round(t - start, 3)

    # The sim keeps serving a moment after the end; what the guardian did then is not the encounter.
    if end_t is not None:
        records = [r for r in records if r.get("t") is None or r["t"] - start <= end_t + 1e-6]
    behaviours: list[dict] = []
    for t, behaviour in behaviour_changes(records):
        if behaviours and behaviours[-1]["end_s"] is None:
            behaviours[-1]["end_s"] = since_start(t)
        if behaviour not in ("goal", "done"):
            behaviours.append({"name": behaviour, "start_s": since_start(t), "end_s": None})
    if behaviours and behaviours[-1]["end_s"] is None:
        behaviours[-1]["end_s"] = end_t
    acks = {}
    for record in records:
        if record.get("kind") == "ack":
            acks.setdefault((record["command"], record["t"]), record["ack"])
    commands = [{"command": r["command"], "sent_s": since_start(r["t"]), "ack": acks.get((r["command"], r["t"]))}
                for r in records if r.get("kind") == "command"]
    return {
        "outcome": outcome.get("outcome"),
        "end_time_s": end_t,
        "final_distance_m": outcome.get("final_distance_m"),
        "seed": plan.seed,
        "set": plan.set_index,
        "mode": plan.mode,
        "configuration": plan.configuration,
        "preset": str(plan.preset),
        "world": str(plan.world_file),
        "behaviours": behaviours,
        "commands": commands,
        "guardian_exit_status": daemon_status,
        "tlog": str(plan.out / "guardian.tlog"),
        "decision_log": str(plan.out / "decisions.jsonl"),
        "sim": outcome,
    }


def format_summary(summary: dict) -> str:
    configuration = summary["configuration"] or f"{Path(summary['preset']).name}'s own"
    lines = [
        f"encounter: set {summary['set']} of seed {summary['seed']} in {Path(summary['world']).name}, "
        f"{summary['mode']} drone, configuration {configuration}",
        f"outcome:   {summary['outcome']} at t = {summary['end_time_s']} s, final distance "
        f"{summary['final_distance_m']:.2f} m" if summary["final_distance_m"] is not None
        else f"outcome:   {summary['outcome']}",
    ]
    baseline = summary.get("doing_nothing")
    if baseline is not None:
        lines.append(f"doing nothing (C, the same set, computed in-process): {baseline['outcome']} at "
                     f"t = {baseline['end_time_s']} s")
    lines.append("behaviours:" if summary["behaviours"] else "behaviours: none triggered")
    for b in summary["behaviours"]:
        end = f"{b['end_s']:.1f}" if b["end_s"] is not None else "end"
        lines.append(f"  {b['name']:<11} {b['start_s']:6.1f} s -> {end} s")
    acked = sum(1 for c in summary["commands"] if c["ack"] == "ACCEPTED")
    needing = sum(1 for c in summary["commands"] if not c["command"].startswith("SET_POSITION_TARGET"))
    lines.append(f"commands:  {len(summary['commands'])} sent; {acked} of the {needing} that take a COMMAND_ACK "
                 f"accepted (position targets have none)")
    for c in summary["commands"]:
        lines.append(f"  {c['sent_s']:6.1f} s  {c['command']:<32} {c['ack'] or '-'}")
    lines.append(f"logs:      {summary['tlog']}  {summary['decision_log']}")
    return "\n".join(lines)
