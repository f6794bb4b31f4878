"""Advisory only: guardian decides, logs and reports, but sends no commands, by choice or for an autopilot
whose mode numbers it does not know (a PX4 quadrotor, ArduCopter)."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.events import Behaviour
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.profiles import unsupported_autopilot
from guardian.service import GuardianService

from . import scripted
from .scripted import ROVER, ScriptedAutopilot, approach, commands

ARDUPILOT_ROVER = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_GROUND_ROVER)

PX4 = (mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_GROUND_ROVER)
PX4_COPTER = (mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_QUADROTOR)
ARDUCOPTER = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_QUADROTOR)
ARDUPILOT_BOAT = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_SURFACE_BOAT)


def booted(config=None, firmware=ROVER):
    return scripted.booted(config or GuardianConfig().with_configuration("B"), firmware, seed=1)


def texts(messages):
    return [m.text for m in messages if m.get_type() == "STATUSTEXT"]


@pytest.mark.parametrize("status, name", [
    (AutopilotStatus(0, True, *PX4), None),
    (AutopilotStatus(0, True, *PX4_COPTER), "PX4 QUADROTOR"),
    (AutopilotStatus(0, True, *ARDUCOPTER), "ArduPilot QUADROTOR"),
    (AutopilotStatus(0, True, 99, 77), "MAV_AUTOPILOT 99 MAV_TYPE 77"),
    (AutopilotStatus(0, True, *ARDUPILOT_BOAT), None),
    (AutopilotStatus(0, True, *ARDUPILOT_ROVER), None),
])
def test_only_ardupilot_rovers_and_boats_and_px4_rovers_have_a_command_profile(status, name):
    assert unsupported_autopilot(status) == name


@pytest.mark.parametrize("firmware", [PX4_COPTER, ARDUCOPTER], ids=["px4-copter", "arducopter"])
def test_an_unknown_autopilot_is_advised_not_commanded(firmware):
    pilot = booted(firmware=firmware)
    sent = approach(pilot, 1.0, 16.0)
    service = pilot.service
    assert service.core.behaviour is Behaviour.FLEE  # it still decides ...
    assert commands(sent) == [] and not any(m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT" for m in sent)
    assert service.commander.records == []  # ... and never commands
    assert any(m.get_type() == "COLLISION" for m in sent)  # ... but still reports
    records = service.take_records()
    (advisory,) = [r for r in records if r["kind"] == "advisory"]
    assert advisory["reason"].startswith("no command profile for ")
    assert service.counters["unsupported_autopilot"] == 1
    assert any(r["kind"] == "decision" and r["behaviour"] == "flee" for r in records)


def test_the_unknown_autopilot_is_said_once_in_a_statustext():
    pilot = booted(firmware=PX4_COPTER)
    first = [r["text"] for r in pilot.service.take_records() if r["kind"] == "status"]
    assert first == ["guardian: advisory only: no command profile for PX4 QUADROTOR"]
    later = approach(pilot, 1.0, 3.0)  # more heartbeats
    assert not any("advisory" in t for t in texts(later))


def test_configured_advisory_decides_but_never_commands_even_when_telemetry_goes_stale():
    pilot = booted(GuardianConfig().with_configuration("B").advisory())
    assert "guardian: advisory only: set in the configuration" in [
        r["text"] for r in pilot.service.take_records() if r["kind"] == "status"]
    sent = approach(pilot, 1.0, 16.0)
    assert pilot.service.core.behaviour is Behaviour.FLEE
    pilot.now = 20.0
    sent += pilot.poll(20.0)  # telemetry stopped at 16.9 s: degraded, which would otherwise HOLD
    assert pilot.service.degraded is not None
    assert commands(sent) == []


def test_an_ardupilot_boat_is_commanded_as_a_rover():
    pilot = booted(firmware=ARDUPILOT_BOAT)
    sent = approach(pilot, 1.0, 16.0, until_command=True)
    assert commands(sent) == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0)]
    assert pilot.service.advisory is None


@pytest.mark.parametrize("config, firmware, severity", [
    (GuardianConfig().advisory(), (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_GROUND_ROVER),
     mavlink.MAV_SEVERITY_NOTICE),
    (GuardianConfig(), PX4_COPTER, mavlink.MAV_SEVERITY_CRITICAL),
], ids=["asked-for", "unsupported"])
def test_advisory_asked_for_is_a_notice_and_forced_is_critical(config, firmware, severity):
    pilot = ScriptedAutopilot(GuardianService(config, np.random.default_rng(0)), *firmware)
    (text,) = [m for m in pilot.send(pilot.heartbeat()) if m.get_type() == "STATUSTEXT"]
    assert text.text.startswith("guardian: advisory only: ") and text.severity == severity
