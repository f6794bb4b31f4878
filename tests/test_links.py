"""guardian/mavlink/links.py and the daemon's links: one framer a link, a threats link that never speaks for the
rover, refusals said once an interval, and a listening UDP link that answers the autopilot, not the last sender."""

import asyncio
import socket
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig, SigningConfig
from guardian.daemon.runner import Daemon
from guardian.daemon.transport import MemoryLink, PeerChoice
from guardian.mavlink.framing import Frame, Framer
from guardian.service import GuardianService

from .mavlink_helpers import global_position, heartbeat
from .scripted import booted
from .signing_helpers import KEY, T0, signed

ADSB_ICAO = 0xABC123


def adsb_datagram(seq=0):
    sender = mavlink.MAVLink(None, srcSystem=9, srcComponent=156)
    sender.seq = seq % 256
    return bytes(mavlink.MAVLink_adsb_vehicle_message(ADSB_ICAO, 514545000, -25879000, 0, 30000, 0, 0, 0, b"THREAT", 0,
                                                      1, 0x1FF, 0).pack(sender))


def positions(count, start_ms=10_000):
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return [bytes(global_position(start_ms + 100 * k, 0.5, 0.5).pack(autopilot)) for k in range(count)]


def interleaved(stream: bytes, chunk: int):
    """The autopilot's stream in ``chunk``-byte reads, a threat datagram landing after each one."""
    for start in range(0, len(stream), chunk):
        yield "autopilot", stream[start:start + chunk]
        yield "threats", adsb_datagram(start)


def test_one_shared_framer_loses_autopilot_packets_to_threat_datagrams_landing_mid_read():
    """How it was: one framer for every link. A datagram cuts the packet being read in two."""
    stream = b"".join(positions(50))
    shared = Framer()
    taken = [item for _, data in interleaved(stream, 17) for item in shared.receive(data)]
    own = [item for item in taken if isinstance(item, Frame) and item.system == 1]
    assert len(own) < 25


def test_each_link_has_its_own_framer_so_every_autopilot_packet_survives():
    pilot = booted(GuardianConfig(), seed=1)
    service = pilot.service
    own_before = service.counters["own_states"]
    packets = positions(50)
    stream, size = b"".join(packets), len(packets[0])
    read = 0
    for role, data in interleaved(stream, 17):
        read += len(data) if role == "autopilot" else 0
        # The link's clock keeps pace with the stamps (10 Hz from 10 s), as the clock belief expects.
        service.receive(data, 10.0 + 0.1 * read / size, link=role, datagram=role == "threats")
    assert service.counters["own_states"] - own_before == 50
    assert service.links["threats"].received == len(range(0, len(stream), 17))  # every datagram, too
    assert service.counters["refused_by_link_role"] == 0 and service.counters["bad_data"] == 0


def test_the_threats_link_refuses_the_rovers_identity_and_anything_not_a_threat_report():
    pilot = booted(GuardianConfig(), seed=1)
    service = pilot.service
    status = service.autopilot_status
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    sensor = mavlink.MAVLink(None, srcSystem=9, srcComponent=156)
    forged = [heartbeat(mode=0).pack(autopilot),  # MANUAL: "a person took over"
              global_position(99_000, 500.0, 0.0).pack(autopilot),  # the rover 500 m away
              mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, 2, 0, 0, 1, 191).pack(sensor)]
    for packet in forged:
        assert service.receive(bytes(packet), 5.0, link="threats", datagram=True) == []  # not even logged
    assert service.autopilot_status == status and service.core.own is None
    assert dict(service.links["threats"].refused) == {"claims_own_system": 2, "not_a_threat_source": 1}
    texts = [r["text"] for r in service.take_records() if r.get("kind") == "status"]
    assert "guardian: threats link refused claims_own_system: 1" in texts
    # A threat report from a sensor is what the link is for.
    service.receive(adsb_datagram(), 5.0, link="threats", datagram=True)
    assert service.links["threats"].received == 1


def test_a_flood_of_refused_packets_gives_one_notice_per_cause_per_interval():
    config = GuardianConfig.model_validate(
        {"daemon": {"signing": SigningConfig(key_hex=KEY.hex(), require_signed_telemetry=True).model_dump()}})
    service = GuardianService(config, np.random.default_rng(0), signing_timestamp=T0)
    spoofer = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
    for k in range(1000):  # 1,000 unsigned datagrams in one second
        service.receive(bytes(heartbeat().pack(spoofer)), 1.0 + k / 1000, datagram=True)
    service.receive(bytes(heartbeat().pack(spoofer)), 7.0, datagram=True)  # the interval (5 s) has passed
    texts = [r["text"] for r in service.take_records() if r.get("kind") == "status"]
    refused = [t for t in texts if "refused unsigned" in t]
    assert refused == ["guardian: autopilot link refused unsigned: 1",
                       "guardian: autopilot link refused unsigned: 1000 more in 6 s (1001 in all)"]
    assert service.counters["unsigned_or_badly_signed"] == 1001
    assert sum(packet[7] == mavlink.MAVLINK_MSG_ID_STATUSTEXT for packet in service.take_outgoing()) == 2
    # A signed autopilot still gets through.
    assert service.receive(signed(heartbeat(), timestamp=T0 + 1), 7.1, datagram=True)


def test_a_listening_udp_link_keeps_answering_the_autopilot_while_it_speaks():
    peers = PeerChoice(switch_after_s=3.0)
    peers.heard_autopilot(("10.0.0.1", 5760), 0.0)
    peers.heard_autopilot(("10.0.0.66", 4444), 1.0)  # someone else claims the autopilot's identity
    peers.heard_autopilot(("10.0.0.1", 5760), 2.0)
    assert peers.address == ("10.0.0.1", 5760)
    peers.heard_autopilot(("10.0.0.2", 5760), 5.5)  # the old address silent for 3.5 s: the autopilot moved
    assert peers.address == ("10.0.0.2", 5760) and peers.switches == 1


def test_udpin_answers_the_autopilots_address_not_whoever_sent_last():
    """The issue's attack, on 127.0.0.1: one junk datagram every 2 ms used to take guardian's heartbeats."""
    daemon = Daemon(GuardianConfig(), "udpin:127.0.0.1:0")
    autopilot_sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    async def scenario():
        running = asyncio.create_task(daemon.run())
        try:
            for _ in range(100):
                await asyncio.sleep(0.01)
                if daemon.links["autopilot"].endpoint.port:
                    break
            address = ("127.0.0.1", daemon.links["autopilot"].endpoint.port)  # the port it really got
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as autopilot, \
                    socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as junk:
                for sock in (autopilot, junk):
                    sock.bind(("127.0.0.1", 0))
                    sock.setblocking(False)
                deadline = time.monotonic() + 2.5
                next_beat = 0.0
                while time.monotonic() < deadline:
                    if time.monotonic() >= next_beat:
                        autopilot.sendto(bytes(heartbeat().pack(autopilot_sender)), address)
                        next_beat = time.monotonic() + 0.1
                    junk.sendto(b"\xfd\x09\x00junk", address)
                    await asyncio.sleep(0.002)
                return drain(autopilot), drain(junk)
        finally:
            daemon.stopping.set()
            await asyncio.wait_for(running, 5)

    to_autopilot, to_junk = asyncio.run(scenario())
    assert to_junk == []
    assert any(p[7] == mavlink.MAVLINK_MSG_ID_HEARTBEAT for p in to_autopilot)  # guardian's own heartbeats


def drain(sock) -> list[bytes]:
    out = []
    while True:
        try:
            out.append(sock.recv(65536))
        except BlockingIOError:
            return out


def test_the_daemon_in_memory_reads_each_link_by_its_role_and_answers_on_the_autopilots():
    autopilot_link, threats_link = MemoryLink("autopilot"), MemoryLink("threats")
    daemon = Daemon(GuardianConfig(), autopilot_link, threats_link)
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    async def scenario():
        running = asyncio.create_task(daemon.run())
        try:
            while threats_link.on_bytes is None:
                await asyncio.sleep(0.01)
            threats_link.deliver(bytes(heartbeat(mode=0).pack(autopilot)))  # claims the autopilot: refused
            assert daemon.service.autopilot_status is None and autopilot_link.autopilot_heard == 0
            autopilot_link.deliver(bytes(heartbeat(mode=10).pack(autopilot)))
            await asyncio.sleep(0.2)
        finally:
            daemon.stopping.set()
        return await asyncio.wait_for(running, 5)

    assert asyncio.run(scenario()) == 0
    assert daemon.service.autopilot_status.mode == 10 and autopilot_link.autopilot_heard == 1
    assert threats_link.sent == [] and autopilot_link.sent  # guardian speaks on the autopilot's link only
    assert daemon.service.links["threats"].refused == {"claims_own_system": 1}
    assert autopilot_link.closed and threats_link.closed


def signing_service(**signing) -> GuardianService:
    config = GuardianConfig.model_validate({"daemon": {"signing": {"key_hex": KEY.hex(), **signing}}})
    return GuardianService(config, np.random.default_rng(0), signing_timestamp=T0)


def test_the_threats_link_may_take_unsigned_reports_while_the_autopilot_link_requires_signing():
    service = signing_service(require_signed_telemetry=True, link_policy={"threats": "accept_unsigned"})
    service.receive(adsb_datagram(), 1.0, link="threats", datagram=True)  # a receiver that cannot sign
    assert service.links["threats"].received == 1
    unsigned_position = positions(1)[0]
    service.receive(unsigned_position, 1.0, datagram=True)  # the autopilot's link still requires signing
    assert service.links["autopilot"].received == 0 and service.links["autopilot"].refused["unsigned"] == 1
    service.receive(signed(global_position(10_000, 0.5, 0.5), timestamp=T0 + 1), 1.1, datagram=True)
    assert service.links["autopilot"].received == 1
    # The threats link's policy takes unsigned threat reports, not the rover's identity.
    service.receive(unsigned_position, 1.2, link="threats", datagram=True)
    assert service.links["threats"].refused["claims_own_system"] == 1


def test_without_a_link_policy_require_signed_telemetry_holds_on_every_link_and_a_policy_can_tighten_one():
    strict = signing_service(require_signed_telemetry=True)
    strict.receive(adsb_datagram(), 1.0, link="threats", datagram=True)
    assert strict.links["threats"].refused["unsigned"] == 1
    tightened = signing_service(link_policy={"autopilot": "require_signed"})  # unsigned threats still taken
    tightened.receive(adsb_datagram(), 1.0, link="threats", datagram=True)
    tightened.receive(positions(1)[0], 1.0, datagram=True)
    assert tightened.links["threats"].received == 1 and tightened.links["autopilot"].refused["unsigned"] == 1


def test_a_link_policy_is_validated_by_name():
    import pytest

    from guardian.config import ConfigError, validate

    for signing, key in (({"link_policy": {"radio": "accept_unsigned"}}, "daemon.signing.link_policy.radio.[key]"),
                         ({"link_policy": {"threats": "sometimes"}}, "daemon.signing.link_policy.threats")):
        with pytest.raises(ConfigError) as bad:  # an unknown link, an unknown policy: each named
            validate(GuardianConfig, {"daemon": {"signing": {"key_hex": KEY.hex(), **signing}}}, "test.toml")
        assert bad.value.key == key
    with pytest.raises(ConfigError, match="no key_hex"):  # nothing to check signatures with
        validate(GuardianConfig, {"daemon": {"signing": {"link_policy": {"autopilot": "require_signed"}}}}, "t.toml")
