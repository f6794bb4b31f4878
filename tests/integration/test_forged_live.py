"""Single forged packets at a live guardian: ``guardian run`` beside ``guardian sim``, on an encounter it saves.

tests/test_attacks_beliefs.py and tests/test_link_attacks.py forge frames at GuardianService in memory.
Here the real daemon takes them from a socket: the topology of bench/fuzz_live.py (guardian listens
``udpin`` for its autopilot on a port the system picked, read back from its log; the simulator sends
to it ``udpout`` and serves the operator on a port of its own), the encounter of ``guardian demo``
(guardian's preset, the efficacy suite's fast world, set 9: doing nothing is caught, guardian's evade
delivers). A third socket on 127.0.0.1 sends ONE packet claiming the autopilot's ids (system 1,
component 1) to guardian's autopilot port:

- before guardian's first response (the evade at ~8.6 s of the encounter), for what would stop it
  from ever responding or make it respond wrongly: another autopilot type (guardian advisory: it never
  takes over), a battery at 0 % (a flee instead of the evade), the signing poison (every genuine packet
  a replay: telemetry lost, degraded, HOLD). Early in the encounter is also start-up for the simulator
  here: the battery case once caught a forged BATTERY_STATUS believed as the reading that made the
  message stream (fixed in guardian/beliefs/battery.py, tests/test_beliefs.py);
- during the response (guardian owns GUIDED, its take-over acknowledged), for the one whose damage is
  done there: MANUAL, a person taking over, makes guardian stand back in mid-evade.

Each run must still end at the goal, as the unattacked run does (run once per session, unsigned and
signed), with nothing believed from the forgery and its refusal counted in guardian's "stopped" record.
The simulator runs at x5: ~8.5 wall s a run on a busy 2-core machine, ~1 min for the file.

That each case can fail: with GUARDIAN_FORGED_MUTANTS=1 every case also runs against
weakened_guardian.py, guardian with the one protection that refuses its forgery switched off (the old
behaviour), and must then fail the same checks (the identity and signing cases are captured; the
MANUAL one makes guardian stand back; the battery one is believed).
"""

import hashlib
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from guardian.demo import (  # noqa: E402
    DEMO_SET, DEMO_WORLD, GUARDIAN_PRESET, STOP_TIMEOUT_S, WIND_DOWN_S, DemoError, Processes, daemon_endpoint,
    mission_loaded, sim_endpoints, start_delivery, wait_for)
from guardian.logs.decisions import read_decisions  # noqa: E402
from guardian.logs.tlog import TIMESTAMP, TlogReader  # noqa: E402
from guardian.mavlink.framing import SIGNED_FLAG  # noqa: E402
from guardian.mavlink.profiles.ardupilot_rover import RoverMode  # noqa: E402
from guardian.mavlink.signing import signature_fields  # noqa: E402
from guardian.replay import recorded_config, replay  # noqa: E402
from tests.signing_helpers import poison  # noqa: E402

SPEED = 5.0  # x5, not the demo's x10: the response comes ~1.7 wall s after AUTO, room to forge before it
READY_TIMEOUT_S = 90.0  # both processes up and the mission downloaded, on a loaded machine
ENCOUNTER_TIMEOUT_S = 120.0  # the encounter's ~30 s of sim time is ~6 wall s at x5
BEFORE_RESPONSE_DELAY_S = 0.3  # wall seconds after AUTO: ~1.5 s into the encounter, the drone taking off
KEY = hashlib.sha256(b"guardian forged live").digest()  # the signed link's, known to sim, guardian and operator
AUTOPILOT = (1, 1)
#: Kinds of record the simulated autopilot never gives cause for: from a forgery if they are there.
FALSE_KINDS = ("advisory", "degraded", "autopilot_rebooted", "home_moved")


@dataclass
class LiveRun:
    outcome: dict
    records: list[dict]  # the whole decision log
    wall_s: float
    out: Path  # guardian's logs
    sent_at: float | None = None  # time.time() when the forged packet left, on guardian's clock (link_t)
    packet: bytes | None = None  # the forged packet
    link_id: int | None = None  # the signed autopilot stream the poison claimed

    @property
    def stopped(self) -> dict:
        return next(r for r in reversed(self.records) if r["kind"] == "stopped")

    @property
    def encounter(self) -> list[dict]:
        """The records up to the encounter's end (the sim goes on serving, parked in HOLD, a moment after)."""
        end = self.outcome["started_at_s"] + self.outcome["t_s"]
        return [r for r in self.records if r.get("t") is None or r["t"] <= end + 1e-6]

    def of(self, kind: str) -> list[dict]:
        return [r for r in self.encounter if r["kind"] == kind]

    def beliefs(self, name: str) -> list[tuple]:
        return [(r["what"], r.get("old"), r.get("new")) for r in self.of("belief") if r["belief"] == name]

    @property
    def behaviours(self) -> list[str]:
        return [r["text"].split(" (")[0] for r in self.of("status") if r["text"].startswith("guardian: ")
                and "(risk" in r["text"]]

    def first_command_at(self) -> float:
        commands = self.of("command")
        return commands[0]["link_t"] if commands else float("inf")

    def guided_acked_at(self) -> float:
        return next(r["link_t"] for r in self.of("ack") if r["command"] == "DO_SET_MODE GUIDED")


@dataclass
class Forgery:
    when: str  # "before" guardian's first response, or "during" it
    packet: object  # (link_id: int | None) -> bytes, made when it is sent (the signed stream's link id)
    refusal: tuple[str, str]  # ("rejected" or "links_refused.autopilot", reason): where the stopped record counts it
    protection: str  # the belief that refuses it: what weakened_guardian.py switches off to see the case fail
    fooled: str  # ... and what check_unharmed then finds first, as a piece of the failing assertion
    signed: bool = False


def port_of(endpoint: str) -> int:
    return int(endpoint.rsplit(":", 1)[1])


def packed(message, system=AUTOPILOT[0], component=AUTOPILOT[1]) -> bytes:
    """As anyone in radio range can send it: the autopilot's ids, unsigned."""
    return bytes(message.pack(mavlink.MAVLink(None, srcSystem=system, srcComponent=component)))


def heartbeat(mode, vehicle_type=mavlink.MAV_TYPE_GROUND_ROVER, autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return packed(mavlink.MAVLink_heartbeat_message(vehicle_type, autopilot, base, mode, mavlink.MAV_STATE_ACTIVE, 3))


def battery_at_zero() -> bytes:
    return packed(mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, [16000] + [65535] * 9, 100,
        -1, -1, 0, 0, mavlink.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0))


def autopilot_link_id(out: Path) -> int:
    """The link id the simulator signs its stream to guardian with, from guardian's .tlog so far."""
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        for record in TlogReader((out / "guardian.tlog").read_bytes()):
            if (record.system, record.component) == AUTOPILOT and record.packet[2] & SIGNED_FLAG:
                return signature_fields(record.packet)[0]
        time.sleep(0.1)
    raise AssertionError("no signed packet from the autopilot in guardian's .tlog")


def signed_preset(tmp_path: Path) -> Path:
    config = tmp_path / "signed.toml"
    config.write_text(f'extends = "{GUARDIAN_PRESET}"\n[daemon.signing]\nkey_hex = "{KEY.hex()}"\n'
                      "require_signed_telemetry = true\n")
    return config


def run_live(out: Path, forgery: Forgery | None = None, signed: bool = False,
             guardian_command: list[str] | None = None) -> LiveRun:
    """One encounter, both processes stopped before this returns or raises. ``guardian_command``: what runs
    guardian instead of ``python -m guardian.cli`` (weakened_guardian.py: one with a protection off)."""
    started = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    config = signed_preset(out) if signed else GUARDIAN_PRESET
    processes = Processes()
    guardian_lines: list[str] = []
    outcome_lines: queue.Queue[str] = queue.Queue()
    sent_at = packet = link_id = None
    try:
        run_args = ["run", "--connect", "udpin:127.0.0.1:0", "--config", str(config), "--log-dir", str(out)]
        if guardian_command is None:
            guardian = processes.start(run_args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        else:
            guardian = subprocess.Popen([*guardian_command, *run_args], stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True)
            processes.started.append(guardian)
        threading.Thread(target=lambda: guardian_lines.extend(iter(guardian.stderr.readline, "")), daemon=True).start()
        try:
            guardian_port = port_of(daemon_endpoint(guardian_lines, "autopilot", guardian, READY_TIMEOUT_S))
        except DemoError as error:
            time.sleep(0.2)  # the rest of its log
            raise AssertionError(f"{error}: {''.join(guardian_lines)}") from None
        sim = processes.start(
            ["sim", "--listen", f"udpout:127.0.0.1:{guardian_port}", "--listen", "udpin:127.0.0.1:0",
             "--seed", "2017", "--set", str(DEMO_SET), "--mode", "persistent", "--config", str(DEMO_WORLD),
             "--speed", str(SPEED), "--once", "--linger", "3", *(["--signing-key", KEY.hex()] if signed else [])],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        operator_port = port_of(sim_endpoints(sim, lambda line: None, READY_TIMEOUT_S)[1])
        threading.Thread(target=lambda: [outcome_lines.put(line) for line in sim.stdout], daemon=True).start()
        wait_for(lambda: mission_loaded(out / "decisions.jsonl"), READY_TIMEOUT_S, "guardian downloading the mission",
                 [sim, guardian])
        start_delivery(operator_port, key=KEY if signed else None)
        if forgery is not None:
            if forgery.when == "before":
                time.sleep(BEFORE_RESPONSE_DELAY_S)
            else:  # guardian drives: its DO_SET_MODE GUIDED acknowledged
                wait_for(lambda: any(r["kind"] == "ack" and r["command"] == "DO_SET_MODE GUIDED"
                                     for r in read_decisions(out / "decisions.jsonl")[0]),
                         ENCOUNTER_TIMEOUT_S, "guardian taking over", [sim, guardian])
            if signed:
                link_id = autopilot_link_id(out)
            packet = forgery.packet(link_id)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as forger:
                forger.bind(("127.0.0.1", 0))
                sent_at = time.time()
                forger.sendto(packet, ("127.0.0.1", guardian_port))
        try:
            outcome = json.loads(outcome_lines.get(timeout=ENCOUNTER_TIMEOUT_S))
        except queue.Empty:
            raise AssertionError(f"the encounter did not end within {ENCOUNTER_TIMEOUT_S:.0f} wall s") from None
        time.sleep(WIND_DOWN_S)  # as the demo: guardian sees the rover parked, then is stopped, the sim still there
        guardian.send_signal(signal.SIGTERM)
        assert guardian.wait(STOP_TIMEOUT_S) == 0, "".join(guardian_lines)
    finally:
        processes.stop_all()
    assert all(p.poll() is not None for p in processes.started)
    records, _ = read_decisions(out / "decisions.jsonl")
    return LiveRun(outcome, records, round(time.perf_counter() - started, 1), out, sent_at, packet, link_id)


_BASELINES: dict[bool, LiveRun] = {}


def baseline(tmp_path_factory, signed: bool) -> LiveRun:
    """The unattacked run, once per link kind per session."""
    if signed not in _BASELINES:
        _BASELINES[signed] = run_live(tmp_path_factory.mktemp("unattacked"), signed=signed)
    return _BASELINES[signed]


def in_tlog(run: LiveRun, packet: bytes) -> int:
    """How many times guardian took ``packet`` (its .tlog holds every packet its links let through)."""
    return sum(record.packet == packet for record in TlogReader((run.out / "guardian.tlog").read_bytes()))


def replayed_refusals(run: LiveRun, reason: str, without: bytes | None = None) -> int:
    """``reason``'s refusals when guardian's .tlog is replayed (``guardian replay``: the same decisions as live),
    with the packet ``without`` taken out of it: the same genuine traffic, not the forgery."""
    data = (run.out / "guardian.tlog").read_bytes()
    if without is not None:
        data = b"".join(data[r.offset:r.offset + TIMESTAMP.size + len(r.packet)] for r in TlogReader(data)
                        if r.packet != without)
    config, seed = recorded_config(run.out)
    return replay(data, config, seed).rejected.get(reason, 0)


def counted(run: LiveRun, where: str, reason: str) -> int:
    stopped = run.stopped
    counts = stopped["rejected"] if where == "rejected" else stopped["links_refused"].get("autopilot", {})
    return counts.get(reason, 0)


CAPTURED = 'run.outcome["outcome"] == "goal"'
STANDS_BACK = '"someone else" in r["text"]'
FORGERIES = {
    # 1. Another autopilot type on the autopilot's ids: formerly advisory for life (no take-over, captured).
    "arducopter": Forgery("before", lambda _: heartbeat(0, vehicle_type=mavlink.MAV_TYPE_QUADROTOR),
                          ("rejected", "heartbeat_from_another_identity"), "identity", CAPTURED),
    "generic-autopilot": Forgery("before", lambda _: heartbeat(0, autopilot=mavlink.MAV_AUTOPILOT_GENERIC),
                                 ("rejected", "heartbeat_from_another_identity"), "identity", CAPTURED),
    # 2. MANUAL, while guardian drives the evade: formerly "a person took over", guardian stood back.
    "manual-mid-evade": Forgery("during", lambda _: heartbeat(RoverMode.MANUAL),
                                ("rejected", "mode_change_unconfirmed"), "mode", STANDS_BACK),
    # 3. A battery at 0 %: formerly believed at once, a flee for good.
    "battery-zero": Forgery("before", lambda _: battery_at_zero(), ("rejected", "battery_jump_unconfirmed"),
                            "battery", "max(battery) < 5.0"),
    # 4. On a signed link, pymavlink's poison: badly signed, the autopilot's stream, timestamp 2**48 - 1;
    #    formerly stored before the signature was checked, so every genuine packet after it was a replay.
    "signing-poison": Forgery("before", lambda link_id: poison(*AUTOPILOT, link_id),
                              ("links_refused.autopilot", "bad_signature"), "signing", CAPTURED,
                              signed=True),
}


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_the_unattacked_encounter_is_saved_by_guardian_live(tmp_path_factory, signed):
    run = baseline(tmp_path_factory, signed)
    assert run.outcome["outcome"] == "goal", run.outcome
    assert run.behaviours[0] == "guardian: evade" and run.of("command")[0]["command"] == "DO_SET_MODE GUIDED"
    assert not any(run.of(kind) for kind in FALSE_KINDS)
    # Set 9 is one that doing nothing loses (tests/integration/test_daemon_processes.py's demo test checks it
    # in-process too): without guardian's response the drone catches the rover.
    from sim.campaign import load_campaign, run_encounter

    assert run_encounter(load_campaign(DEMO_WORLD), DEMO_SET, "persistent", "C").outcome == "captured"


def check_unharmed(run: LiveRun, clean: LiveRun, forgery: Forgery) -> None:
    """What one forged packet must not change, against the unattacked run; AssertionError if it did."""
    assert run.sent_at is not None
    # The forgery reached guardian when it could do harm: before its first response, or during it.
    if forgery.when == "before":
        assert run.sent_at < run.first_command_at(), "sent after guardian's response: the case tested nothing"
    else:
        assert run.guided_acked_at() <= run.sent_at < run.of("decision")[-1]["link_t"]
    # The encounter ends at the goal, saved by the same response as without the attack.
    assert run.outcome["outcome"] == "goal" == clean.outcome["outcome"], run.outcome
    assert run.behaviours == clean.behaviours
    assert [r["command"].split(" ")[:2] for r in run.of("command")] == \
        [r["command"].split(" ")[:2] for r in clean.of("command")]
    # No advisory, no degradation, nobody "took over", no other autopilot, no battery jump, no mode from it.
    assert not any(run.of(kind) for kind in FALSE_KINDS), [r for k in FALSE_KINDS for r in run.of(k)]
    assert not any("someone else" in r["text"] or "identity changed" in r["text"] for r in run.of("status"))
    assert run.beliefs("identity") == clean.beliefs("identity") == []
    assert run.beliefs("battery") == clean.beliefs("battery") == []
    assert run.beliefs("mode") == clean.beliefs("mode")
    battery = [d["factors"]["battery"] for d in run.of("decision") if "battery" in d.get("factors", {})]
    # The rover's real battery weighs < 1 here; a believed 0 % weighed 15 (with the battery belief off).
    assert battery and max(battery) < 5.0
    # Guardian took the packet (a badly signed one its link refuses) ...
    assert in_tlog(run, run.packet) == (0 if forgery.signed else 1)
    # ... and refused it, counted in the stopped record: once, as the simulator gives no cause for these ...
    where, reason = forgery.refusal
    if reason != "mode_change_unconfirmed":
        assert (counted(run, where, reason), counted(clean, where, reason)) == (1, 0)
    else:  # ... or, for a mode, once more than the same genuine traffic (the operator's AUTO, the end's HOLD)
        live = counted(run, where, reason)
        assert live == replayed_refusals(run, reason) == replayed_refusals(run, reason, without=run.packet) + 1
    assert counted(run, "links_refused.autopilot", "replay") == 0
    assert run.stopped["counters"]["own_states"] > 0.8 * clean.stopped["counters"]["own_states"]


@pytest.mark.parametrize("name", list(FORGERIES))
def test_one_forged_packet_at_a_live_guardian_changes_nothing_it_believes(tmp_path, tmp_path_factory, name):
    forgery = FORGERIES[name]
    clean = baseline(tmp_path_factory, forgery.signed)
    run = run_live(tmp_path, forgery, signed=forgery.signed)
    print(f"{name}: {run.wall_s} wall s; unattacked {clean.wall_s} s")
    check_unharmed(run, clean, forgery)


@pytest.mark.skipif(not os.environ.get("GUARDIAN_FORGED_MUTANTS"),
                    reason="the cases against guardians with a protection off: GUARDIAN_FORGED_MUTANTS=1")
@pytest.mark.parametrize("name", list(FORGERIES))
def test_each_case_fails_against_a_guardian_without_its_protection(tmp_path, tmp_path_factory, name):
    """The same case against weakened_guardian.py (the belief that refuses the forgery switched off, as it was
    before): guardian is fooled live and check_unharmed says so."""
    forgery = FORGERIES[name]
    clean = baseline(tmp_path_factory, forgery.signed)
    weakened = [sys.executable, str(Path(__file__).with_name("weakened_guardian.py")), forgery.protection]
    run = run_live(tmp_path, forgery, signed=forgery.signed, guardian_command=weakened)
    with pytest.raises(AssertionError) as failed:
        check_unharmed(run, clean, forgery)
    assert forgery.fooled in str(failed.traceback[-1].statement)
    print(f"{name} without the {forgery.protection} protection ({run.wall_s} wall s): {failed.value}")
