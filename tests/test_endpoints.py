"""guardian/mavlink/endpoints.py: one meaning of a connection string for the daemon and the simulator, pymavlink's."""

import pytest

from guardian.mavlink.endpoints import Endpoint, parse_endpoint
from sim.link import parse_endpoint as sim_endpoint


@pytest.mark.parametrize("text, kind", [("tcp:h:5760", "tcp"), ("tcpin:h:5760", "tcpin"), ("udp:h:14550", "udpin"),
                                        ("udpin:h:14550", "udpin"), ("udpout:h:14550", "udpout")])
def test_pymavlink_meanings(text, kind):
    assert parse_endpoint(text).kind == kind


def test_the_daemon_and_the_simulator_read_a_string_alike():
    for text in ("tcpin:127.0.0.1:0", "udpin:0.0.0.0:14550", "udp:127.0.0.1:14551", "udpout:127.0.0.1:14550"):
        assert sim_endpoint(text) == parse_endpoint(text)


def test_a_listener_reports_the_port_it_really_got():
    asked = parse_endpoint("udpin:127.0.0.1:0")
    assert str(asked.with_port(40123)) == "udpin:127.0.0.1:40123" and asked.listens


def test_serial_forms():
    assert parse_endpoint("/dev/ttyACM0:115200") == Endpoint("serial", device="/dev/ttyACM0", baud=115200)
    assert str(parse_endpoint("serial:COM3")) == "serial:COM3:57600"
    with pytest.raises(ValueError, match="not a number"):
        parse_endpoint("serial:/dev/ttyS0:fast")


@pytest.mark.parametrize("text, message", [
    ("udpout:127.0.0.1:0", "port from 1 to 65535"),
    ("tcpin:127.0.0.1:65536", r"port from 0 to 65535 \(0: any free port\)"),
    ("pigeon:1:2", "unknown link type 'pigeon'"),
    ("udpin:5760", "expected udpin:HOST:PORT"),
])
def test_bad_strings_say_what_is_wrong(text, message):
    with pytest.raises(ValueError, match=message):
        parse_endpoint(text)


def test_the_simulator_serves_and_says_so_when_asked_to_connect_or_open_a_serial_port():
    with pytest.raises(ValueError, match="the simulator cannot use tcp:, which connects"):
        sim_endpoint("tcp:127.0.0.1:5760")
    with pytest.raises(ValueError, match="the simulator cannot use a serial port"):
        sim_endpoint("serial:/dev/ttyS0")
