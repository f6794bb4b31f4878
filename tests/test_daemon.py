"""The asyncio shell: link strings, and a failing handler that must not be swallowed."""

import asyncio
import logging

import pytest

from guardian.config import GuardianConfig
from guardian.daemon.runner import Daemon
from guardian.daemon.transport import Endpoint, MemoryLink, parse_endpoint


@pytest.mark.parametrize("text, endpoint", [
    ("udpin:127.0.0.1:14550", Endpoint("udpin", "127.0.0.1", 14550)),
    ("udp:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550)),  # pymavlink's and MAVProxy's udp: listens
    ("udpout:10.0.0.2:14550", Endpoint("udpout", "10.0.0.2", 14550)),
    ("udpin:127.0.0.1:0", Endpoint("udpin", "127.0.0.1", 0)),  # a listener may let the system pick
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
    ("udpout:127.0.0.1:0", "port from 1 to 65535"),  # nobody to send to on port 0
    ("carrier-pigeon:1:2", "unknown link type"),
    ("/dev/ttyACM0:fast", "not a number"),
])
def test_bad_connection_strings_say_what_is_wrong(text, message):
    with pytest.raises(ValueError, match=message):
        parse_endpoint(text)


def test_a_failing_handler_stops_the_daemon_with_status_1_and_a_logged_traceback(tmp_path, caplog):
    link = MemoryLink()
    daemon = Daemon(GuardianConfig(), link, log_dir=tmp_path)

    def broken(data, now, **link_and_framing):
        raise RuntimeError("handler exploded")

    daemon.service.receive = broken

    async def scenario():
        running = asyncio.create_task(daemon.run())
        await asyncio.sleep(0.3)
        link.deliver(b"\xfd\x00")
        return await asyncio.wait_for(running, 5)

    with caplog.at_level(logging.ERROR, logger="guardian.daemon"):
        status = asyncio.run(scenario())
    assert status == 1
    assert "handler failed" in caplog.text and "handler exploded" in caplog.text
    assert (tmp_path / "decisions.jsonl").read_text().rstrip().endswith("}")  # logs closed cleanly
    assert link.closed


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


def test_protean_randomness_is_seeded_from_the_os_and_the_seed_recorded_for_replay(tmp_path):
    from guardian.replay import recorded_config

    first, second = Daemon(GuardianConfig(), MemoryLink()), Daemon(GuardianConfig(), MemoryLink(), log_dir=tmp_path)
    assert first.seed != second.seed  # 64 bits from the OS: equal once in 2^64
    assert Daemon(GuardianConfig(), MemoryLink(), seed=7).seed == 7  # an explicit seed is kept

    async def briefly():
        running = asyncio.create_task(second.run())
        await asyncio.sleep(0.2)
        second.stopping.set()
        return await asyncio.wait_for(running, 5)

    assert asyncio.run(briefly()) == 0
    config, seed = recorded_config(tmp_path)
    assert seed == second.seed and config == second.config  # what `guardian replay` seeds its service with
