"""``guardian sim`` as a process: --once outcomes, UDP in and out, signing, robustness and faults over real sockets."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import pytest
from mavsim_procs import REPO, running_sim, write_scenario

from sim.campaign import load_campaign, run_encounter
from sim.link import Codec, LinkError, mavlink, signing_key, signing_timestamp

M = mavlink


class UdpClient:
    """A bare ground station: a UDP socket, a pymavlink encoder and our codec to read replies."""

    def __init__(self, key: bytes | None = None, sysid: int = 255, sock: socket.socket | None = None):
        self.sock = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(0.2)
        self.encoder = mavlink.MAVLink(None, sysid, 190)
        if key is not None:
            self.encoder.signing.secret_key = key
            self.encoder.signing.sign_outgoing = True
            self.encoder.signing.timestamp = signing_timestamp(time.time())
        self.reader = Codec(key, initial_timestamp=0)
        self.peer = None

    def send(self, msg, addr=None) -> None:
        data = bytes(msg.pack(self.encoder))
        self.encoder.seq = (self.encoder.seq + 1) % 256
        self.send_raw(data, addr)

    def send_raw(self, data: bytes, addr=None) -> None:
        self.sock.sendto(data, addr or self.peer)

    def collect(self, seconds: float, stop=None) -> list:
        got, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            self.peer = addr
            for item in self.reader.decode(data):
                if not isinstance(item, LinkError):
                    got.append(item)
                    if stop is not None and stop(item):
                        return got
        return got

    def close(self) -> None:
        self.sock.close()


def named(messages, name, sysid=None):
    return [m for m in messages if m.get_type() == name and (sysid is None or m.get_srcSystem() == sysid)]


def set_mode(mode):
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, mode, 0, 0, 0, 0, 0)


def is_ack(msg) -> bool:
    return msg.get_type() == "COMMAND_ACK"


@pytest.mark.parametrize("mode,set_index", [("persistent", 3), ("cautious", 5)])
def test_autostart_once_prints_the_campaigns_outcome(mode, set_index):
    proc = subprocess.run(
        [sys.executable, "-m", "guardian.cli", "sim", "--listen", "udpin:127.0.0.1:0", "--config",
         "config/paper-2017.toml", "--mode", mode, "--seed", "2017", "--set", str(set_index), "--autostart", "--once",
         "--speed", "0"], cwd=REPO, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    outcome = json.loads(lines[0])
    expected = run_encounter(load_campaign(REPO / "config/campaigns/paper.toml", sets=set_index + 1), set_index, mode, "C")
    assert (outcome["outcome"], outcome["t_s"], outcome["set"]) == (expected.outcome, expected.end_time_s, set_index)
    assert outcome["min_distance_m"] == pytest.approx(expected.min_distance_m, abs=1e-6)


def test_signing_over_udp_refuses_unsigned_and_accepts_signed(tmp_path):
    key = signing_key("loopback secret")
    scenario = write_scenario(tmp_path / "s.toml")
    with running_sim("--listen", "udpin:127.0.0.1:0", "--scenario", str(scenario), "--speed", "2",
                     "--signing-key", "loopback secret") as sim:
        addr = ("127.0.0.1", sim.port("udpin"))
        unsigned = UdpClient(None, sysid=200)
        signed = UdpClient(key, sysid=201)
        try:
            unsigned.send(set_mode(15), addr)
            replies = unsigned.collect(1.0)
            assert named(replies, "COMMAND_ACK") == []
            assert any("unsigned" in m.text for m in named(replies, "STATUSTEXT"))
            heartbeats = named(replies, "HEARTBEAT", sysid=1)
            assert heartbeats and all(m.custom_mode == 4 for m in heartbeats)  # still HOLD
            assert all(m.get_header().incompat_flags & 1 for m in replies)  # everything the sim sends is signed
            signed.send(set_mode(15), addr)
            (ack,) = named(signed.collect(2.0, stop=is_ack), "COMMAND_ACK")
            assert ack.result == M.MAV_RESULT_ACCEPTED
            assert any(m.custom_mode == 15 for m in named(signed.collect(1.5), "HEARTBEAT", sysid=1))
        finally:
            unsigned.close()
            signed.close()


def test_garbage_over_udp_never_stops_the_sim(tmp_path):
    with running_sim("--listen", "udpin:127.0.0.1:0", "--scenario", str(write_scenario(tmp_path / "s.toml")),
                     "--speed", "2") as sim:
        client = UdpClient()
        addr = ("127.0.0.1", sim.port("udpin"))
        try:
            good = bytes(set_mode(4).pack(client.encoder))
            for blob in (b"\x00" * 300, b"\xfd\xff\xff" + bytes(range(256)), good[:9], good[:-3] + good,
                         bytes([0xFD, 9, 0, 0, 1, 255, 190, 0x10, 0xC3, 0]) + b"\0" * 11):
                client.send_raw(blob, addr)
            acks = []
            for _ in range(6):  # a ground station resends an unanswered command, as MAVSDK does
                client.send(set_mode(15), addr)
                acks = named(client.collect(0.5, stop=is_ack), "COMMAND_ACK")
                if acks:
                    break
            assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED
            status = named(client.collect(1.5), "SYS_STATUS", sysid=1)
            assert status and status[-1].errors_comm >= 2  # the garbage was counted
            assert sim.proc.poll() is None
        finally:
            client.close()


def test_udpout_reaches_a_listening_ground_station(tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    client = UdpClient(sock=listener)
    try:
        with running_sim("--listen", f"udpout:127.0.0.1:{port}", "--scenario", str(write_scenario(tmp_path / "s.toml")),
                         "--speed", "2"):
            first = client.collect(3.0, stop=lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
            assert named(first, "HEARTBEAT", sysid=1)
            client.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                                       M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
            replies = client.collect(2.0, stop=lambda m: m.get_type() == "AUTOPILOT_VERSION")
            assert named(replies, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
            assert named(replies, "AUTOPILOT_VERSION")
    finally:
        client.close()


def test_packet_loss_flag_drops_about_that_share(tmp_path):
    with running_sim("--listen", "udpin:127.0.0.1:0", "--scenario", str(write_scenario(tmp_path / "s.toml")),
                     "--speed", "10", "--loss", "0.4", "--fault-direction", "out", "--fault-seed", "3") as sim:
        client = UdpClient()
        try:
            client.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), ("127.0.0.1", sim.port("udpin")))
            positions = named(client.collect(2.5), "GLOBAL_POSITION_INT", sysid=1)
        finally:
            client.close()
    assert len(positions) > 50
    span_s = (positions[-1].time_boot_ms - positions[0].time_boot_ms) / 1000
    delivered = len(positions) / (span_s * 10 + 1)  # the rover streams GLOBAL_POSITION_INT at 10 Hz
    assert 0.45 < delivered < 0.75


def test_bad_arguments_fail_with_a_reason(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('drone = [1, 2]\ngoal = [3, 4]\nrefuge = [0, 0]\nspeed = 3\n')
    for args, reason in ((["--listen", "serial:/dev/ttyS0"], "cannot use a serial port; use tcpin:HOST:PORT"),
                         (["--listen", "tcp:127.0.0.1:5760"], "tcp:, which connects to a TCP server"),
                         (["--scenario", str(bad)], "speed: unknown key"),
                         (["--home", "95,0"], "--home"),
                         (["--config", str(tmp_path / "missing.toml")], "no such file")):
        proc = subprocess.run([sys.executable, "-m", "guardian.cli", "sim", *args], cwd=REPO, capture_output=True,
                              text=True, timeout=30)
        assert proc.returncode != 0 and reason in proc.stderr, (args, proc.stderr)
