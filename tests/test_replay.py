"""Replay: the same log and configuration give the same decisions; another configuration shows where it differs."""

import numpy as np
import pytest
from click.testing import CliRunner
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.cli import EXIT_SKIPPED, main
from guardian.config import GuardianConfig
from guardian.logs.tlog import TlogWriter
from guardian.replay import behaviour_changes, commands_of, differences, replay

from .scripted import approach, booted, commands

CONFIG = GuardianConfig().with_configuration("B")


def record_session():
    """A guardian run against the scripted autopilot: its tlog and the records it wrote live."""
    pilot = booted(CONFIG)
    service = pilot.service
    sent = approach(pilot, 1.0, 16.0, until_command=True)
    for command, _ in commands(sent):
        pilot.send(mavlink.MAVLink_command_ack_message(command, 0, 0, 0, 1, 191))
    for command, _ in commands(pilot.read()):
        pilot.send(mavlink.MAVLink_command_ack_message(command, 0, 0, 0, 1, 191))
    approach(pilot, pilot.now + 0.1, 6.0, start_m=0.2, speed=0.0)  # the drone hovers overhead
    return pilot.tlog, service.take_records()


def tlog_bytes(entries):
    import io

    handle = io.BytesIO()
    writer = TlogWriter(handle)
    for stamp, packet in entries:
        writer.write(stamp, packet)
    return handle.getvalue()


def test_replay_with_the_recording_configuration_reproduces_the_decisions():
    entries, live = record_session()
    assert [b for _, b in behaviour_changes(live)][:1] == ["flee"]
    result = replay(tlog_bytes(entries), CONFIG, seed=0)
    assert result.skipped == []
    assert behaviour_changes(result.records) == behaviour_changes(live)
    assert commands_of(result.records) == commands_of(live)
    decisions = [r for r in result.records if r["kind"] == "decision"]
    assert decisions == [r for r in live if r["kind"] == "decision"]


def test_replay_counts_what_guardian_refused_by_reason_as_the_daemon_does():
    entries, _ = record_session()
    copter = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                               0, 0, 4, 3)
    forged = bytes(copter.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1)))
    assert replay(tlog_bytes(entries), CONFIG).rejected.get("heartbeat_from_another_identity", 0) == 0
    attacked = replay(tlog_bytes([*entries, (entries[-1][0] + 1000, forged)]), CONFIG)
    assert attacked.rejected["heartbeat_from_another_identity"] == 1


def test_another_configuration_reports_where_decisions_differ():
    entries, live = record_session()
    calm = GuardianConfig.model_validate(
        {"trigger": {"enabled": ["flee"], "thresholds": {"flee": 500.0, "protean": None, "refuge": None}}})
    other = replay(tlog_bytes(entries), calm)
    lines = differences(live, other.records)
    assert lines and lines[0].startswith("behaviour #1: t=") and "flee" in lines[0] and "(none)" in lines[0]


def test_cli_replay_exit_status_says_whether_records_were_skipped(tmp_path):
    entries, _ = record_session()
    log = tmp_path / "guardian.tlog"
    log.write_bytes(tlog_bytes(entries))
    clean = CliRunner().invoke(main, ["replay", str(log), "--out", str(tmp_path / "out")])
    assert clean.exit_code == 0, clean.output
    assert "0 skipped" in clean.output and "flee" in clean.output
    assert (tmp_path / "out/decisions.jsonl").stat().st_size > 0
    log.write_bytes(tlog_bytes(entries)[:-5])
    cut = CliRunner().invoke(main, ["replay", str(log)])
    assert cut.exit_code == EXIT_SKIPPED and "truncated record" in cut.output


def test_cli_compare_prints_differences(tmp_path):
    entries, _ = record_session()
    log = tmp_path / "guardian.tlog"
    log.write_bytes(tlog_bytes(entries))
    calm = tmp_path / "calm.toml"
    calm.write_text("[trigger]\nenabled = ['flee']\n[trigger.thresholds]\nflee = 500\nprotean = 600\nrefuge = 700\n")
    result = CliRunner().invoke(main, ["replay", str(log), "--compare", str(calm)])
    assert result.exit_code == 0, result.output
    assert "difference(s)" in result.output and "behaviour #1" in result.output


def test_empty_log_is_reported_and_exit_status_says_so(tmp_path):
    log = tmp_path / "empty.tlog"
    log.write_bytes(b"")
    result = CliRunner().invoke(main, ["replay", str(log)])
    assert result.exit_code == EXIT_SKIPPED and "byte 0: skipped: empty log" in result.output


def test_a_long_silence_in_a_log_is_one_step_of_time_not_thousands_of_polls():
    entries, _ = record_session()
    half = len(entries) // 2
    resumed_us = entries[half][0] + 2 * 3_600_000_000  # the second half two hours later
    shifted = entries[:half] + [(stamp + 2 * 3_600_000_000, packet) for stamp, packet in entries[half:]]
    result = replay(tlog_bytes(shifted), CONFIG, seed=0)
    assert result.skipped == []
    degraded = [r for r in result.records if r["kind"] == "degraded"]
    assert degraded and degraded[0]["link_t"] == resumed_us / 1e6  # judged when time next moved, at once


@pytest.mark.parametrize("seed", range(8))  # 60 ran clean when this was written
def test_randomly_damaged_logs_replay_what_is_left(seed):
    """Bit flips, a cut, inserted garbage or a hole: replay reads on, reports the damage, and decides."""
    entries, _ = record_session()
    data = bytearray(tlog_bytes(entries))
    rng = np.random.default_rng(seed)
    at = int(rng.integers(len(data) // 4, 3 * len(data) // 4))  # damage in the middle: a good head and tail
    if seed % 4 == 0:
        for spot in rng.integers(at, len(data), size=20):
            data[spot] ^= 1 << int(rng.integers(8))
    elif seed % 4 == 1:
        del data[at:]
    elif seed % 4 == 2:
        data[at:at] = bytes(rng.integers(0, 256, size=200, dtype=np.uint8))
    else:
        del data[at:at + 300]
    result = replay(bytes(data), CONFIG, seed=0)
    assert result.skipped, "damage went unreported"
    assert result.messages > 100 and any(r["kind"] == "decision" for r in result.records)
