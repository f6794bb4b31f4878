"""guardian run and guardian sim as separate processes on 127.0.0.1: logs, degradation, signing, the demo."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from guardian.logs.decisions import read_decisions  # noqa: E402
from guardian.logs.tlog import TlogReader  # noqa: E402
from guardian.replay import before_stop, behaviour_changes, commands_of, replay  # noqa: E402

from guardian_procs import REPO, kinds, link_endpoint, running_daemon, wait_for_records  # noqa: E402
from mavsim_procs import running_sim  # noqa: E402

PRESET = str(REPO / "config" / "paper-2017.toml")
KEY = "677561726469616e2d746573742d6b65792d30313233343536373839616263646566"[:64]


def loaded(records):
    return bool(kinds(records, "mission")) and bool(kinds(records, "refuges"))


def test_demo_runs_an_encounter_and_its_log_replays_to_the_same_decisions(tmp_path):
    out, summary_path = tmp_path / "demo", tmp_path / "summary.json"
    result = subprocess.run(
        [sys.executable, "-m", "guardian.cli", "demo", "--out", str(out), "--json", str(summary_path)],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(summary_path.read_text())
    assert {"outcome", "end_time_s", "final_distance_m", "behaviours", "commands", "tlog", "decision_log"} <= set(summary)
    # guardian's own preset on a set of the "fast" world that doing nothing loses (computed in-process).
    assert summary["outcome"] == "goal"
    assert summary["doing_nothing"]["outcome"] == "captured"
    assert "doing nothing (C, the same set, computed in-process): captured" in result.stdout
    assert {b["name"] for b in summary["behaviours"]} == {"evade"}
    assert summary["commands"][0] == {"command": "DO_SET_MODE GUIDED", "sent_s": summary["behaviours"][0]["start_s"],
                                      "ack": "ACCEPTED"}
    assert "outcome:   goal" in result.stdout and "plot:" in result.stdout
    assert summary["guardian_exit_status"] == 0  # SIGTERM is a clean stop

    everything, _ = read_decisions(summary["decision_log"])
    assert everything[-1]["kind"] == "stopped" and everything[-1]["commands"]
    recorded = before_stop(everything)  # the stop's own hand-back is not in the telemetry
    assert len(recorded) < len(everything)
    config = next(r for r in recorded if r["kind"] == "config")
    from guardian.config import GuardianConfig

    same = replay((out / "guardian.tlog").read_bytes(), GuardianConfig.model_validate(config["config"]), config["seed"])
    assert same.skipped == []
    stop_t = next(r["link_t"] for r in everything if r["kind"] == "stopping")
    replayed = [r for r in same.records if r["link_t"] <= stop_t]  # telemetry may still arrive while stopping
    assert behaviour_changes(replayed) == behaviour_changes(recorded)
    assert commands_of(replayed) == commands_of(recorded)
    live_decisions = [r for r in recorded if r["kind"] == "decision"]
    replayed_decisions = [r for r in replayed if r["kind"] == "decision"]
    first_difference = next(((a, b) for a, b in zip(live_decisions, replayed_decisions) if a != b), None)
    assert first_difference is None and len(live_decisions) == len(replayed_decisions), (
        f"{len(live_decisions)} live, {len(replayed_decisions)} replayed; first difference {first_difference}")

    calm = tmp_path / "calm.toml"
    calm.write_text("[trigger]\nenabled = ['flee']\n[trigger.thresholds]\nflee = 900\nprotean = 950\nrefuge = 990\n")
    compared = subprocess.run([sys.executable, "-m", "guardian.cli", "replay", str(out / "guardian.tlog"),
                               "--compare", str(calm)], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert compared.returncode == 0, compared.stderr
    assert "difference(s)" in compared.stdout and "behaviour #1" in compared.stdout and "(none)" in compared.stdout


def test_the_demo_on_a_px4_rover_is_saved_by_hold_and_reposition_and_replays_to_the_same_decisions(tmp_path):
    out, summary_path = tmp_path / "demo", tmp_path / "summary.json"
    result = subprocess.run(
        [sys.executable, "-m", "guardian.cli", "demo", "--firmware", "px4", "--out", str(out), "--json",
         str(summary_path)], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(summary_path.read_text())
    assert summary["outcome"] == "goal" and summary["behaviours"]
    commands = summary["commands"]
    assert commands[0]["command"] == "DO_SET_MODE HOLD"  # PX4's Hold: DO_SET_MODE(1, 4, 3)
    assert any(c["command"].startswith("DO_REPOSITION") for c in commands)
    assert all(c["ack"] == "ACCEPTED" for c in commands)  # on PX4 every command guardian sends takes an ACK
    everything, _ = read_decisions(summary["decision_log"])
    assert not any(r["kind"] == "advisory" for r in everything)
    assert any(r["kind"] == "profile" and r["name"] == "PX4 rover" for r in everything)
    recorded = before_stop(everything)
    config = next(r for r in recorded if r["kind"] == "config")
    from guardian.config import GuardianConfig

    same = replay((out / "guardian.tlog").read_bytes(), GuardianConfig.model_validate(config["config"]), config["seed"])
    stop_t = next(r["link_t"] for r in everything if r["kind"] == "stopping")
    replayed = [r for r in same.records if r["link_t"] <= stop_t]
    assert behaviour_changes(replayed) == behaviour_changes(recorded)
    assert commands_of(replayed) == commands_of(recorded)


def test_sigkill_leaves_both_logs_readable(tmp_path):
    with running_sim("--listen", "udpin:127.0.0.1:0", "--autostart", "--speed", "4", "--set", "3",
                     "--config", PRESET) as sim:
        with running_daemon(f"udpout:127.0.0.1:{sim.port('udpin')}", tmp_path, "--config", PRESET) as daemon:
            wait_for_records(tmp_path, lambda r: len(kinds(r, "decision")) >= 40, 30, daemon)
            daemon.send_signal(signal.SIGKILL)
            daemon.wait(10)
    reader = TlogReader((tmp_path / "guardian.tlog").read_bytes())
    records = list(reader)
    assert len(records) > 100
    assert all("truncated" in s.reason for s in reader.skipped) and len(reader.skipped) <= 1
    connection = mavutil.mavlink_connection(str(tmp_path / "guardian.tlog"))
    seen = 0
    while connection.recv_match(type="GLOBAL_POSITION_INT") is not None:
        seen += 1
    connection.close()
    assert seen > 20
    decisions, bad = read_decisions(tmp_path / "decisions.jsonl")
    lines = (tmp_path / "decisions.jsonl").read_text().count("\n")
    assert len(decisions) >= 40 and all(b.line > lines for b in bad)  # only a cut final line may be lost


def test_stale_telemetry_degrades_holds_and_recovers(tmp_path):
    with running_sim("--listen", "udpin:127.0.0.1:0", "--autostart", "--speed", "1", "--set", "0") as sim:
        with running_daemon(f"udpout:127.0.0.1:{sim.port('udpin')}", tmp_path) as daemon:
            wait_for_records(tmp_path, lambda r: len(kinds(r, "decision")) >= 10, 20, daemon)
            sim.proc.send_signal(signal.SIGSTOP)  # the autopilot goes quiet
            try:
                records = wait_for_records(tmp_path, lambda r: kinds(r, "degraded"), 8, daemon)
            finally:
                sim.proc.send_signal(signal.SIGCONT)
            reason = kinds(records, "degraded")[0]["reason"]
            assert "autopilot silent" in reason or "stale" in reason  # whichever 3 s rule is judged first
            assert any(c["command"] == "DO_SET_MODE HOLD" for c in kinds(records, "command"))
            records = wait_for_records(tmp_path, lambda r: kinds(r, "recovered"), 10, daemon)
            texts = [r["text"] for r in kinds(records, "status")]
            assert any(t.startswith("guardian: degraded:") for t in texts)
            assert any("telemetry back" in t for t in texts)


def test_signed_link_and_an_unsigned_spoof_from_a_third_process(tmp_path):
    config = tmp_path / "signed.toml"
    config.write_text(f'extends = "{PRESET}"\n[daemon.signing]\nkey_hex = "{KEY}"\nrequire_signed_telemetry = true\n')
    with running_sim("--listen", "udpin:127.0.0.1:0", "--listen", "udpin:127.0.0.1:0", "--signing-key", KEY,
                     "--set", "0") as sim:
        guardian_port, spoof_port = [int(e.rsplit(":", 1)[1]) for e in sim.endpoints]
        with running_daemon(f"udpout:127.0.0.1:{guardian_port}", tmp_path, "--config", str(config)) as daemon:
            wait_for_records(tmp_path, loaded, 20, daemon)  # the mission protocol ran signed, both ways
            spoofer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{spoof_port}", source_system=77)
            try:
                for attempt in range(3):
                    spoofer.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, attempt,
                                                  mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, 0, 0, 0, 0, 0)
                    time.sleep(0.3)
                ack = spoofer.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
            finally:
                spoofer.close()
            assert ack is None  # refused, unanswered, as a signing autopilot does
            records = wait_for_records(
                tmp_path, lambda r: any("refused unsigned commands" in s["text"] for s in kinds(r, "status")), 10, daemon)
            assert not any("someone else" in s["text"] for s in kinds(records, "status"))  # the mode did not change
            assert kinds(records, "decision")  # and the guardian kept deciding on signed telemetry


def test_threats_from_a_second_link(tmp_path):
    from guardian.mavlink.units import Geodetic, degE7_from_deg, geodetic_from_ned, mm_from_m

    home = Geodetic(-35.363261, 149.165230, 584.0)  # the sim's default home (ArduPilot SITL's)
    with running_sim("--listen", "udpin:127.0.0.1:0", "--no-drone-position", "--set", "0") as sim:
        with running_daemon(f"udpout:127.0.0.1:{sim.port('udpin')}", tmp_path,
                            "--threats", "udpin:127.0.0.1:0") as daemon:
            threat_port = int(link_endpoint(daemon, "threats").rsplit(":", 1)[1])  # the port it got
            assert threat_port != 0
            wait_for_records(tmp_path, loaded, 20, daemon)
            radar = mavutil.mavlink_connection(f"udpout:127.0.0.1:{threat_port}", source_system=9)
            place = geodetic_from_ned(6.0, -2.0, -3.0, home)
            try:
                def seen(records):
                    radar.mav.global_position_int_send(
                        1000, degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), mm_from_m(place.alt_m),
                        3000, 0, 0, 0, 0)
                    return any("mavlink:9" in r.get("threats", {}) for r in kinds(records, "decision"))
                records = wait_for_records(tmp_path, seen, 15, daemon)
            finally:
                radar.close()
    position = next(r["threats"]["mavlink:9"] for r in kinds(records, "decision") if "mavlink:9" in r["threats"])
    assert position == pytest.approx([6.0, -2.0, -3.0], abs=0.05)


def test_daemon_over_tcp_like_sitl_port_5760(tmp_path):
    with running_sim("--listen", "tcpin:127.0.0.1:0", "--autostart", "--speed", "4", "--set", "7",
                     "--config", PRESET) as sim:
        with running_daemon(f"tcp:127.0.0.1:{sim.port('tcpin')}", tmp_path, "--config", PRESET) as daemon:
            records = wait_for_records(tmp_path, lambda r: loaded(r) and len(kinds(r, "decision")) >= 20, 30, daemon)
    assert kinds(records, "mission")[0]["goal"] and kinds(records, "refuges")[0]["refuges"]
    assert all(d["own"] is not None for d in kinds(records, "decision"))


def test_a_sim_port_without_streams_is_asked_for_them(tmp_path):
    """guardian sim --no-streams is an ArduPilot port with SRn_* = 0: only HEARTBEAT until guardian asks."""
    with running_sim("--listen", "udpin:127.0.0.1:0", "--autostart", "--speed", "4", "--set", "7", "--no-streams",
                     "--config", PRESET) as sim:
        with running_daemon(f"udpout:127.0.0.1:{sim.port('udpin')}", tmp_path, "--config", PRESET) as daemon:
            records = wait_for_records(tmp_path, lambda r: len(kinds(r, "decision")) >= 20 and sum(
                "ack" in s for s in kinds(r, "stream_request")) >= 3, 30, daemon)
    answered = {r["message"]: r["ack"] for r in kinds(records, "stream_request") if "ack" in r}
    assert answered == {"GLOBAL_POSITION_INT": "ACCEPTED", "SYS_STATUS": "ACCEPTED", "MISSION_CURRENT": "ACCEPTED"}
    assert not kinds(records, "degraded")
    assert all(d["own"] is not None for d in kinds(records, "decision"))


def test_check_says_ready_against_the_sim_and_not_ready_against_silence(tmp_path):
    def check(port):
        return subprocess.run(
            [sys.executable, "-m", "guardian.cli", "check", "--connect", f"udpout:127.0.0.1:{port}", "--seconds", "3",
             "--json", str(tmp_path / "check.json")],
            capture_output=True, text=True, timeout=30)

    with running_sim("--listen", "udpin:127.0.0.1:0", "--no-streams", "--config", PRESET) as sim:
        ready = check(sim.port("udpin"))
        modes = []
        with mavutil.mavlink_connection(f"udpout:127.0.0.1:{sim.port('udpin')}", source_system=255) as ground:
            ground.mav.heartbeat_send(6, 8, 0, 0, 0)
            beat = ground.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
            modes.append(beat.custom_mode)
    assert ready.returncode == 0, ready.stdout + ready.stderr
    assert "ready:     yes" in ready.stdout and "asked for: GLOBAL_POSITION_INT (ACCEPTED)" in ready.stdout
    assert json.loads((tmp_path / "check.json").read_text())["ready"] is True
    assert modes == [4]  # the check commanded nothing: the rover is still in HOLD
    with running_sim("--listen", "udpin:127.0.0.1:0", "--config", PRESET) as sim:
        port = sim.port("udpin")
    silent = check(port)  # the sim is gone: nobody answers
    assert silent.returncode == 1 and "no HEARTBEAT from system 1 component 1" in silent.stdout
