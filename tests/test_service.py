"""GuardianService against a scripted autopilot, in memory: telemetry in, commands and reports out."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.config import GuardianConfig
from guardian.events import Behaviour
from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned

from .mavlink_helpers import HOME, heartbeat
from .scripted import GOAL, REFUGE, approach, booted, commands, kinds


@pytest.fixture
def pilot():
    return booted(GuardianConfig().with_configuration("B"), seed=1)


def test_mission_and_rally_points_become_goal_and_refuge(pilot):
    core = pilot.service.core
    assert core.goal == pytest.approx(GOAL, abs=0.02)
    assert core.refuges[0] == pytest.approx(REFUGE, abs=0.02)


def test_threat_triggers_guided_speed_and_target_with_a_statustext(pilot):
    sent = approach(pilot, 1.0, 16.0, until_command=True)
    assert commands(sent) == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0)]
    texts = [m.text for m in sent if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("guardian: flee (risk") and "mavlink:2" in t for t in texts)
    assert pilot.service.core.behaviour is Behaviour.FLEE
    after_mode = pilot.send(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 0, 1, 191))
    assert commands(after_mode) == [(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0)]
    (target,) = [m for m in after_mode if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    pilot.send(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 0, 1, 191))
    goal = geodetic_from_ned(GOAL[0], GOAL[1], 0.0, HOME)
    assert (target.lat_int, target.lon_int) == (degE7_from_deg(goal.lat_deg), degE7_from_deg(goal.lon_deg))
    records = pilot.service.take_records()
    assert [r["command"] for r in records if r["kind"] == "ack"] == ["DO_SET_MODE GUIDED", "DO_CHANGE_SPEED 1"]
    decisions = [r for r in records if r["kind"] == "decision"]
    assert decisions and {"risk", "factors", "behaviour", "threats", "own"} <= set(decisions[-1])


def test_stale_telemetry_degrades_and_holds(pilot):
    approach(pilot, 1.0, 2.0)  # telemetry flowing, no threat yet; the last own state at 2.9 s
    pilot.now = 5.5
    pilot.send(heartbeat(mode=10))  # the autopilot is alive, its position stream is not
    quiet = pilot.poll(6.2)
    assert commands(quiet) == [(mavlink.MAV_CMD_DO_SET_MODE, 4.0)]
    assert any("degraded: own-state telemetry stale" in m.text for m in quiet if m.get_type() == "STATUSTEXT")
    assert pilot.service.degraded == "own-state telemetry stale"
    heartbeats = [m for m in pilot.poll(7.2) if m.get_type() == "HEARTBEAT"]
    assert heartbeats and heartbeats[-1].system_status == mavlink.MAV_STATE_CRITICAL


def test_lost_heartbeat_degrades_after_the_heartbeat_timeout_not_three_missed_heartbeats(pilot):
    approach(pilot, 1.0, 2.9, heartbeats=True)  # the last heartbeat at 3.0 s
    approach(pilot, 3.9, 8.9, heartbeats=False)  # positions keep coming, heartbeats do not, to 12.7 s
    assert pilot.service.degraded is None  # nine missed 1 Hz heartbeats: not yet 10 s (PX4's COM_DL_LOSS_T)
    approach(pilot, 12.8, 0.5, heartbeats=False)
    assert pilot.service.degraded.startswith("autopilot heartbeat lost for 10.")


def test_an_autopilot_silent_for_the_link_timeout_degrades_whatever_its_last_heartbeat():
    config = GuardianConfig().with_configuration("B")
    config = config.model_copy(update={"daemon": config.daemon.model_copy(update={  # only the silence counts:
        "safety": config.daemon.safety.model_copy(update={"stale_telemetry_s": 30.0}),  # not stale positions,
        "streams": config.daemon.streams.model_copy(update={"request": False})})})  # no stream requests answered
    pilot = booted(config, seed=1)
    approach(pilot, 1.0, 2.9, heartbeats=True)
    pilot.send(pilot.heartbeat())  # at 3.8 s: heartbeats are fresh ...
    pilot.poll(6.7)
    assert pilot.service.degraded is None
    pilot.poll(6.9)  # ... but nothing at all has come for over 3 s: the link (or the autopilot) is gone
    assert pilot.service.degraded.startswith("autopilot silent for 3.")
    approach(pilot, 7.0, 0.3, heartbeats=True)
    assert pilot.service.degraded is None  # telemetry back: guardian resumes


def test_guardian_identifies_as_a_companion_computer(pilot):
    (beat,) = [m for m in pilot.poll(5.0) if m.get_type() == "HEARTBEAT"]
    assert (beat.type, beat.autopilot) == (mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID)
    assert (beat.get_srcSystem(), beat.get_srcComponent()) == (1, 191)


def test_garbage_bytes_are_counted_not_fatal(pilot):
    # A v2 magic, a length and flags this library knows: the start of a packet, until its checksum fails.
    pilot.service.receive(b"\xfd\x09\x00garbage that is not mavlink" * 3, 1.0)
    counters = pilot.service.counters
    assert counters["garbage_bytes"] > 0 and counters["bad_data"] + counters["unknown_message_id"] >= 1
    assert counters["received"] > 0  # what came before still counts
    assert kinds(pilot.send(heartbeat(mode=10))) == []  # still parsing afterwards


def test_collision_reports_each_threat_once_a_second_with_its_closest_approach(pilot):
    sent = approach(pilot, 1.0, 6.0, start_m=10.0)  # 1.7 m up, closing at 0.5 m/s; no response yet
    reports = [m for m in sent if m.get_type() == "COLLISION"]
    assert 5 <= len(reports) <= 7
    assert {(m.src, m.id) for m in reports} == {(mavlink.MAV_COLLISION_SRC_MAVLINK_GPS_GLOBAL_INT, 2)}
    (now,) = pilot.service.collision_reports()
    north = pilot.service.core.threat_positions["mavlink:2"][0]
    assert north == pytest.approx(10.0 - 0.5 * 5.9, abs=0.02)  # where the last decision saw it
    assert now.time_to_minimum_delta == pytest.approx(north / 0.5, abs=0.05)  # it will pass right overhead
    assert now.horizontal_minimum_delta == pytest.approx(0.0, abs=0.05)
    assert now.altitude_minimum_delta == pytest.approx(1.7, abs=0.05)
    assert now.threat_level == mavlink.MAV_COLLISION_THREAT_LEVEL_LOW
    flee = approach(pilot, 7.0, 16.0, start_m=7.0, until_command=True)
    pilot.poll(pilot.now + 1.0)
    levels = [m.threat_level for m in flee + pilot.read() if m.get_type() == "COLLISION"]
    assert pilot.service.core.behaviour is Behaviour.FLEE
    assert levels and levels[-1] == mavlink.MAV_COLLISION_THREAT_LEVEL_HIGH


def test_a_changed_mission_is_downloaded_again(pilot):
    plan = mavlink.MAV_MISSION_TYPE_MISSION
    pilot.send(mavlink.MAVLink_mission_current_message(1, 2, 0, 0))
    assert kinds(pilot.send(mavlink.MAVLink_mission_current_message(1, 2, 0, 0))) == []  # unchanged: nothing
    assert kinds(pilot.send(mavlink.MAVLink_mission_current_message(1, 3, 0, 0))) == ["MISSION_REQUEST_LIST"]
    pilot.send(mavlink.MAVLink_mission_count_message(1, 191, 1, plan))
    pilot.send(pilot.item(0, (7.0, -1.0), mavlink.MAV_CMD_NAV_WAYPOINT, plan))
    assert pilot.service.core.goal == pytest.approx((7.0, -1.0), abs=0.02)


def test_configured_goal_overrides_the_mission():
    from guardian.config import LatLon

    place = geodetic_from_ned(-9.0, 2.0, 0.0, HOME)
    config = GuardianConfig.model_validate({"daemon": {"goal": {"lat": place.lat_deg, "lon": place.lon_deg}}})
    scripted = booted(config, seed=1)
    assert scripted.service.core.goal == pytest.approx((-9.0, 2.0), abs=0.02)
    assert LatLon(lat=place.lat_deg, lon=place.lon_deg) == config.daemon.goal


def test_a_disarmed_rover_is_not_commanded_until_it_is_armed(pilot):
    pilot.armed = False
    sent = approach(pilot, 1.0, 17.2, start_m=15.0, speed=0.8)
    assert pilot.service.core.behaviour is Behaviour.FLEE  # from 18.1 s
    assert commands(sent) == []
    assert [t for t in (m.text for m in sent if m.get_type() == "STATUSTEXT") if "disarmed" in t] == [
        "guardian: rover disarmed: not commanding flee"]
    pilot.armed = True  # believed once the heartbeats have shown it for daemon.beliefs.mode_confirm_s
    armed = approach(pilot, 18.2, 3.0, start_m=15.0 - 0.8 * 17.2, speed=0.8, until_command=True)  # the same drone
    assert commands(armed) == [(mavlink.MAV_CMD_DO_SET_MODE, 15.0)]  # the flee, sent once it can drive
    assert 19.6 <= pilot.now <= 19.8  # 1.5 s after the first armed heartbeat (18.2 s), a second between


def test_an_autopilot_reboot_is_said_and_its_mission_loaded_again(pilot):
    from .mavlink_helpers import global_position

    approach(pilot, 10.0, 1.0)  # the autopilot has been up for 10 s
    sent = []
    for k in range(5):  # ... and is up again: its new clock over a second, none of the old one between
        pilot.poll(11.0 + 0.25 * k)
        sent += pilot.send(global_position(500 + 250 * k, 0.0, 0.0))
    assert "MISSION_REQUEST_LIST" in kinds(sent)
    assert "guardian: autopilot rebooted; reloading mission" in [m.text for m in sent if m.get_type() == "STATUSTEXT"]
    assert pilot.service.decoder.reboots == 1
    # The last old stamp (10.9 s) came at link time 10.8 s, the reboot is believed at 12.0 s: 1.2 s on.
    assert pilot.service.core.own.t == pytest.approx(10.9 + 1.2)
