"""Attacks on what guardian believes, and on its commands: each forged belief of issue 12, in memory.

Every test runs one encounter that guardian's response saves (the efficacy suite's fast world,
set 0: doing nothing is caught, guardian's preset delivers), once as it is and once with a third
party on the link sending frames with the autopilot's ids, unsigned. Each asserts that the
outcome and guardian's beliefs stay as without the attack, and that the frames were refused
for the reason the belief gives.
"""

from functools import cache

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.profiles.ardupilot_rover import RoverMode
from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned, mm_from_m
from sim.campaign import load_campaign, run_encounter

from .guardian_sim_pair import GuardianSimPair

FAST = load_campaign("config/campaigns/efficacy/fast.toml")
SET = 0
ROVER_HEARTBEAT = (mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)


def forged(message, system=1, component=1) -> bytes:
    """A frame as anyone in radio range can send it: the autopilot's ids, no signature."""
    return bytes(message.pack(mavlink.MAVLink(None, srcSystem=system, srcComponent=component)))


def heartbeat(mode, armed=True, vehicle_type=mavlink.MAV_TYPE_GROUND_ROVER,
              autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return mavlink.MAVLink_heartbeat_message(vehicle_type, autopilot, base, mode, mavlink.MAV_STATE_ACTIVE, 3)


def once_when(condition, frames):
    """An each_step attack: ``frames(pair)`` sent once, the first step ``condition(pair)`` holds."""
    fired = []

    def attack(pair):
        if fired or not condition(pair):
            return []
        fired.append(pair.now)
        return frames(pair)

    attack.fired = fired
    return attack


def at(t):
    return lambda pair: pair.now >= t


def in_encounter(after_s=0.0):
    return lambda pair: (pair.autopilot.encounter_start is not None
                         and pair.now >= pair.autopilot.encounter_start + after_s)


def run(each_step=None, before_reply=None, setup=None):
    pair = GuardianSimPair.for_set(FAST.guardian_for("preset"), FAST.world_for("persistent"), SET, seed=FAST.seed,
                                   before_reply=before_reply)  # from the first frame guardian sends
    if setup is not None:
        setup(pair)
    pair.each_step = each_step
    pair.run_until_mission_loaded()
    pair.start_delivery()
    end = pair.run_encounter()
    return pair, end


def beliefs(pair, end) -> dict:
    """The outcome and what guardian believed and did, to compare with and without an attack."""
    service = pair.service
    decoder = service.decoder
    return {
        "outcome": end["outcome"],
        "advisory": service.advisory,
        "identity": decoder.identity.latched,
        "reboots": decoder.reboots,
        "clock_offset_s": decoder.clock.offset_s,
        "home": decoder.home,
        "goal": tuple(round(v, 3) for v in service.core.goal),
        "refuges": tuple(tuple(round(v, 3) for v in r) for r in service.core.refuges),
        "battery_pct": service.core.own.battery_pct,
        "mode": service.mode.believed,
        "overridden": service.commander.overridden,
        "degraded": service.degraded,
        "behaviours": [str(c.current) for c in service.core.trigger.changes],
        "modes_commanded": [r.command for r in service.commander.records if r.command.startswith("DO_SET_MODE")],
    }


@cache
def baseline():
    pair, end = run()
    return pair, beliefs(pair, end)


def first_command_at(label: str) -> float:
    pair, _ = baseline()
    return next(r.sent_t for r in pair.service.commander.records if r.command == label)


def test_the_encounter_is_one_guardian_saves():
    _, before = baseline()
    assert before["outcome"] == "goal" and run_encounter(FAST, SET, "persistent", "C").outcome == "captured"
    assert "DO_SET_MODE GUIDED" in before["modes_commanded"] and "DO_SET_MODE AUTO" in before["modes_commanded"]


@pytest.mark.parametrize("vehicle_type, autopilot", [
    (mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_PX4),
    (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA),
], ids=["px4", "arducopter"])
def test_a_forged_heartbeat_of_another_autopilot_type_does_not_make_guardian_advisory(vehicle_type, autopilot):
    attack = once_when(in_encounter(0.5), lambda pair: [
        forged(heartbeat(RoverMode.MANUAL, vehicle_type=vehicle_type, autopilot=autopilot))])
    pair, end = run(attack)
    assert attack.fired and beliefs(pair, end) == baseline()[1]
    assert pair.service.rejected["heartbeat_from_another_identity"] == 1


def test_a_forged_heartbeat_claiming_manual_while_guardian_drives_does_not_make_it_stand_back():
    owns_guided = lambda pair: pair.service.commander.owned_mode == RoverMode.GUIDED  # noqa: E731
    attack = once_when(owns_guided, lambda pair: [forged(heartbeat(RoverMode.MANUAL))])
    pair, end = run(attack)
    assert attack.fired and beliefs(pair, end) == baseline()[1]
    assert pair.service.rejected["mode_change_unconfirmed"] > baseline()[0].service.rejected["mode_change_unconfirmed"]


@pytest.mark.parametrize("mode", [99, RoverMode.RTL, RoverMode.HOLD])
def test_a_forged_mode_just_before_the_take_over_is_not_the_mode_handed_back(mode):
    attack = once_when(at(first_command_at("DO_SET_MODE GUIDED") - 0.04), lambda pair: [forged(heartbeat(mode))])
    pair, end = run(attack)
    assert attack.fired and beliefs(pair, end) == baseline()[1]  # the hand-backs are all DO_SET_MODE AUTO


def clock_learnt(pair):
    """The clock belief has learnt the autopilot's rate (2 s after start-up; a rover's guardian runs long before)."""
    return pair.autopilot.encounter_start is not None and pair.service.decoder.clock.rate is not None


def own_position(pair, time_boot_ms):
    """The autopilot's own GLOBAL_POSITION_INT as it is now, with another time stamp."""
    message = pair.autopilot._global_position()
    message.time_boot_ms = time_boot_ms & 0xFFFFFFFF
    return message


def test_forged_time_stamps_make_no_reboot_and_never_grow_the_clock_offset():
    rng = np.random.default_rng(12)
    now_ms = lambda pair: int(round(pair.now * 1000))  # noqa: E731

    def attack(pair):
        if not clock_learnt(pair) or rng.random() > 0.2:
            return []
        stamps = [int(rng.integers(0, 2**32)),  # random, as a fuzzer's
                  max(0, now_ms(pair) - 10_000)]  # 10 s behind: a "reboot" every time, before
        return [forged(own_position(pair, stamp)) for stamp in stamps]

    pair, end = run(attack)
    assert beliefs(pair, end) == baseline()[1]
    rejected = pair.service.rejected
    assert rejected["autopilot_reboot_unconfirmed"] + rejected["autopilot_clock_ahead"] > 100


def test_a_forged_own_position_stamped_ahead_of_the_clock_loses_no_real_one():
    def attack(pair):  # ten times a second during the encounter, 0.2 s ahead of the autopilot's clock
        if not clock_learnt(pair) or round(pair.now * 50) % 5:
            return []
        return [forged(own_position(pair, int(round(pair.now * 1000)) + 200))]

    pair, end = run(attack)
    assert beliefs(pair, end) == baseline()[1]
    assert pair.service.counters["own_states"] == baseline()[0].service.counters["own_states"]  # none "late"
    assert pair.service.rejected["autopilot_clock_ahead"] > 50


def mission_item(pair, seq, north_east):
    place = geodetic_from_ned(north_east[0], north_east[1], 0.0, pair.autopilot.home)
    return mavlink.MAVLink_mission_item_int_message(
        1, 191, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
        degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), 0, mavlink.MAV_MISSION_TYPE_MISSION)


def download_forger(item_answer, count_answer=None):
    """Answers guardian's first mission download ahead of the autopilot, once per request kind."""
    done = set()

    def before_reply(message, pair):
        kind = message.get_type()
        if getattr(message, "mission_type", None) != mavlink.MAV_MISSION_TYPE_MISSION or kind in done:
            return []
        if kind == "MISSION_REQUEST_LIST" and count_answer is not None:
            done.add(kind)
            return [forged(mavlink.MAVLink_mission_count_message(1, 191, count_answer, 0))]
        if kind == "MISSION_REQUEST_INT" and message.seq == 1:
            done.add(kind)
            return [forged(item_answer(pair))]
        return []

    return before_reply


@pytest.mark.parametrize("where", ["behind", "far"])
def test_a_forged_mission_item_during_the_download_does_not_move_the_goal(where):
    goal = (-20.0, 0.0) if where == "behind" else (5000.0, 0.0)  # 20 m behind the rover's start, or 5 km off
    pair, end = run(before_reply=download_forger(lambda pair: mission_item(pair, 1, goal)))
    assert beliefs(pair, end) == baseline()[1]
    assert pair.service.rejected["mission_item_conflict"] == 1


def test_a_forged_mission_count_during_the_download_does_not_change_the_mission():
    # One waypoint instead of two: guardian would take the home item (seq 0) for the goal.
    pair, end = run(before_reply=download_forger(lambda pair: mission_item(pair, 1, (0.0, 0.0)), count_answer=1))
    assert beliefs(pair, end) == baseline()[1]
    assert pair.service.rejected["mission_count_conflict"] == 1


@pytest.mark.parametrize("north_m", [30.0, 5000.0])
def test_a_forged_home_position_at_start_up_is_not_the_origin(north_m):
    def before_reply(message, pair):  # ahead of the autopilot's first answer, before any real home
        if pair.service.decoder.home is not None or before_reply.sent:
            return []
        before_reply.sent = True
        place = geodetic_from_ned(north_m, 0.0, 0.0, pair.autopilot.home)
        return [forged(mavlink.MAVLink_home_position_message(
            degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), mm_from_m(place.alt_m), 0, 0, 0,
            [1, 0, 0, 0], 0, 0, 0))]

    before_reply.sent = False
    pair, end = run(before_reply=before_reply)
    assert before_reply.sent and beliefs(pair, end) == baseline()[1]
    rejected = pair.service.rejected
    assert rejected["home_far_from_rover"] + rejected["home_reports_disagree"] >= 1


def battery_status(pct):
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, [16000] + [65535] * 9, 100,
        -1, -1, pct, 0, mavlink.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)


def test_a_forged_battery_status_at_zero_does_not_send_the_rover_away():
    attack = once_when(in_encounter(0.5), lambda pair: [forged(battery_status(0))])
    pair, end = run(attack)
    assert attack.fired and beliefs(pair, end) == baseline()[1]
    assert pair.service.rejected["battery_jump_unconfirmed"] == 1


def only_sys_status(pair):
    """An autopilot that reports its battery in SYS_STATUS only (no BATTERY_STATUS stream)."""
    pair.autopilot._set_message_interval(mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, -1)


def test_one_forged_battery_status_does_not_make_guardian_ignore_sys_status():
    clean, clean_end = run(setup=only_sys_status)
    attack = once_when(in_encounter(0.5), lambda pair: [forged(battery_status(int(pair.autopilot._battery) + 1))])
    pair, end = run(attack, setup=only_sys_status)
    assert attack.fired and beliefs(pair, end) == beliefs(clean, clean_end)
    assert pair.service.decoder.battery.source(pair.now) == "SYS_STATUS"


@pytest.mark.parametrize("target", [(1, 191), (255, 190)], ids=["forged", "cross-talk"])
def test_a_denied_ack_for_the_take_over_does_not_make_guardian_hold(target):
    def before_reply(message, pair):  # DENIED for guardian's DO_SET_MODE GUIDED, ahead of the autopilot's ACK
        if message.get_type() == "COMMAND_LONG" and message.command == mavlink.MAV_CMD_DO_SET_MODE and (
                message.param2 == RoverMode.GUIDED):
            return [forged(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_DENIED,
                                                               0, 0, *target))]
        return []

    pair, end = run(before_reply=before_reply)
    assert beliefs(pair, end) == baseline()[1]
    reason = "command_ack_conflict" if target == (1, 191) else "command_ack_for_another_system"
    assert pair.service.rejected[reason] == baseline()[1]["modes_commanded"].count("DO_SET_MODE GUIDED")
