"""The asyncio shell: link strings, and a failing handler that must not be swallowed."""

import asyncio
import logging
import socket

import pytest

from guardian.config import GuardianConfig
from guardian.daemon.runner import Daemon
from guardian.daemon.transport import Endpoint, parse_endpoint


@pytest.mark.parametrize("text, endpoint", [
    ("udpin:127.0.0.1:14550", Endpoint("udpin", "127.0.0.1", 14550)),
    ("udp:10.0.0.2:14550", Endpoint("udpout", "10.0.0.2", 14550)),
    ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
    ("tcpin:0.0.0.0:5762", Endpoint("tcpin", "0.0.0.0", 5762)),
    ("/dev/ttyACM0:115200", Endpoint("serial", device="/dev/ttyACM0", baud=115200)),
    ("serial:/dev/ttyUSB1", Endpoint("serial", device="/dev/ttyUSB1", baud=57600)),
])
def test_connection_strings(text, endpoint):
    assert parse_endpoint(text) == endpoint


@pytest.mark.parametrize("text, message", [
    ("udpin:127.0.0.1", "expected udpin:HOST:PORT"),
    ("tcp:host:99999", "port from 1 to 65535"),
    ("carrier-pigeon:1:2", "unknown link type"),
    ("/dev/ttyACM0:fast", "not a number"),
])
def test_bad_connection_strings_say_what_is_wrong(text, message):
    with pytest.raises(ValueError, match=message):
        parse_endpoint(text)


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_failing_handler_stops_the_daemon_with_status_1_and_a_logged_traceback(tmp_path, caplog):
    port = free_port()
    daemon = Daemon(GuardianConfig(), f"udpin:127.0.0.1:{port}", log_dir=tmp_path)

    def broken(data, now):
        raise RuntimeError("handler exploded")

    daemon.service.receive = broken

    async def scenario():
        running = asyncio.create_task(daemon.run())
        await asyncio.sleep(0.3)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            sender.sendto(b"\xfd\x00", ("127.0.0.1", port))
        return await asyncio.wait_for(running, 5)

    with caplog.at_level(logging.ERROR, logger="guardian.daemon"):
        status = asyncio.run(scenario())
    assert status == 1
    assert "handler failed" in caplog.text and "handler exploded" in caplog.text
    assert (tmp_path / "decisions.jsonl").read_text().rstrip().endswith("}")  # logs closed cleanly


def test_a_link_that_cannot_be_opened_is_a_clear_error():
    from click.testing import CliRunner

    from guardian.cli import main

    result = CliRunner().invoke(main, ["run", "--connect", "serial:/dev/guardian-no-such-port:57600"])
    assert result.exit_code == 1
    assert "cannot open the link" in result.output and "guardian-no-such-port" in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("flags, advisory", [([], False), (["--advisory"], True)])
def test_run_advisory_flag_reaches_the_daemon_config(monkeypatch, flags, advisory):
    from click.testing import CliRunner

    import guardian.daemon.runner as runner
    from guardian.cli import main

    seen = []
    monkeypatch.setattr(runner, "run_daemon", lambda config, *_: seen.append(config) or 0)
    result = CliRunner().invoke(main, ["run", "--connect", "udpin:127.0.0.1:14550", *flags])
    assert result.exit_code == 0, result.output
    (config,) = seen
    assert config.daemon.commands.advisory is advisory
