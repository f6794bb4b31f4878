"""guardian check: the findings from what a service saw (the daemon part is in tests/integration)."""

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.check import format_readiness, readiness
from guardian.config import GuardianConfig
from guardian.service import GuardianService

from .mavlink_helpers import heartbeat as scripted_heartbeat
from .scripted import ROVER, approach, booted


def checked(firmware=ROVER, seconds=4.0):
    pilot = booted(GuardianConfig().advisory(), firmware)
    approach(pilot, 0.1, seconds - 0.1, start_m=12.0)
    return readiness(pilot.service, seconds)


def test_a_rover_that_gives_everything_is_ready():
    report = checked()
    assert report["ready"] and report["problems"] == []
    assert report["autopilot"].startswith("ArduPilot Rover, armed, AUTO, ")
    assert report["own_state"] == "GLOBAL_POSITION_INT at 10.0 Hz"  # the script's rate
    assert report["mission"] and report["refuges"] == 1
    assert list(report["threats"]) == ["mavlink:2"] and 8.0 < report["threats"]["mavlink:2"] < 12.0
    # The script sends no SYS_STATUS or MISSION_CURRENT: guardian asked for them.
    assert set(report["streams_asked"]) == {"SYS_STATUS", "MISSION_CURRENT"}
    assert report["streams_hint"] == "SRn_EXT_STAT >= 1"  # both are in ArduPilot's extended-status group
    assert format_readiness(report).splitlines()[-1] == "ready:     yes (after 4 s)"
    assert report["beliefs"]["identity"] == "LATCHED" and report["beliefs"]["mode"] == "AUTO, armed (STEADY)"
    assert report["beliefs"]["target_feedback"] == "none seen"  # the script sends no POSITION_TARGET_GLOBAL_INT


def test_refusals_are_listed_by_reason():
    pilot = booted(GuardianConfig().advisory())
    pilot.send(pilot.heartbeat())
    pilot.send(scripted_heartbeat(mode=0))  # a forged MANUAL: not believed, counted
    report = readiness(pilot.service, 1.0)
    assert report["rejected"]["mode_change_unconfirmed"] == 1
    assert "mode_change_unconfirmed 1" in format_readiness(report)


def test_an_autopilot_guardian_cannot_command_is_not_ready():
    report = checked(firmware=(mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_QUADROTOR))
    assert not report["ready"]
    assert report["problems"] == ["no command profile for PX4 QUADROTOR: guardian could only advise"]


def test_an_own_position_that_stops_is_not_ready():
    pilot = booted(GuardianConfig().advisory())
    approach(pilot, 0.1, 2.0)
    pilot.poll(4.0)  # two seconds of nothing since
    report = readiness(pilot.service, 4.0)
    assert "own position stopped 2.1 s before the end" in report["problems"]  # the last at 1.9 s


def test_silence_is_not_ready_and_says_what_is_missing():
    report = readiness(GuardianService(GuardianConfig(), np.random.default_rng(0)), 2.0)
    assert not report["ready"]
    assert report["problems"] == [
        "no HEARTBEAT from system 1 component 1",
        "own position at 0.0 Hz, under half of 10 Hz",
        "no HOME_POSITION",
        "no delivery goal (no mission waypoint, and daemon.goal is not set)",
    ]
    text = format_readiness(report)
    assert "ready:     no (after 2 s)" in text and "  - no HOME_POSITION" in text


def test_check_says_what_the_signed_link_holds_and_what_each_link_refused():
    from .signing_helpers import KEY, T0, heartbeat, poison, signed

    config = GuardianConfig.model_validate({"daemon": {"signing": {"key_hex": KEY.hex(),
                                                                   "require_signed_telemetry": True}}})
    service = GuardianService(config, np.random.default_rng(0), signing_timestamp=T0)
    assert readiness(service, 1.0)["signing"] == "signed (autopilot not heard signed yet; 0 of 64 streams)"
    service.receive(signed(heartbeat(), timestamp=T0 + 1), 0.5)
    service.receive(poison(), 0.6)
    report = readiness(service, 1.0)
    assert report["signing"] == "signed (autopilot signs on link id 0; 1 of 64 streams)"
    assert report["rejected"]["autopilot_link_bad_signature"] == 1
    assert report["rejected"]["unsigned_or_badly_signed"] == 1
