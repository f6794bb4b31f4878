"""The belief machines one by one: their tables are total, and no single frame moves a belief."""

from collections import Counter

import pytest

from guardian.beliefs import BELIEFS, tables
from guardian.beliefs.battery import BatteryBelief
from guardian.beliefs.identity import Identity, IdentityBelief
from guardian.beliefs.machine import Belief, TableError, Transition
from guardian.beliefs.mode import ModeBelief, ModeReading
from guardian.beliefs.places import HomeBelief
from guardian.mavlink.units import Geodetic, geodetic_from_ned

ROVER, PX4 = Identity(3, 10), Identity(12, 10)
HOME = Geodetic(51.4545, -2.5879, 20.0)


def test_every_table_is_printed_with_its_states_and_reasons():
    text = tables()
    for belief in BELIEFS:
        assert f"{belief.NAME} (starts {belief.INITIAL};" in text
    assert "(refused: mode_change_unconfirmed)" in text and "[candidate_confirmed]" in text


def test_a_table_that_leaves_a_state_without_a_last_unguarded_row_is_refused():
    with pytest.raises(TableError, match="no unguarded last row for ping in state B"):
        class Incomplete(Belief):  # noqa: F841
            INITIAL, EVENTS = "A", ("ping",)
            TABLE = (Transition("A", "ping", None, "B"), Transition("B", "ping", "never", "A"))

            def never(self):
                return False


def test_identity_is_latched_and_changes_only_on_a_sustained_stream_with_the_old_one_gone():
    rejected = Counter()
    identity = IdentityBelief(change_s=10.0, rejected=rejected)
    assert identity.observe(ROVER, 0.0)
    assert not identity.observe(PX4, 0.5)  # one forged heartbeat: refused
    assert identity.observe(ROVER, 1.0) and identity.state == "LATCHED"
    for k in range(12):  # PX4 for 11 s, the rover silent: believed at last
        identity.observe(PX4, 2.0 + k)
    assert identity.latched == PX4 and identity.take_reports()[0]["what"] == "changed"
    assert rejected["heartbeat_from_another_identity"] == 1 + 10


def test_a_person_s_mode_change_needs_heartbeats_over_the_confirmation_time():
    mode = ModeBelief(confirm_s=1.5)
    mode.heartbeat(ModeReading(10, True), 0.0)
    mode.heartbeat(ModeReading(0, True), 0.5)  # forged MANUAL
    assert mode.unsettled and mode.believed == ModeReading(10, True)
    mode.heartbeat(ModeReading(10, True), 1.0)  # the autopilot, still in AUTO
    assert not mode.unsettled and mode.believed.mode == 10
    mode.heartbeat(ModeReading(0, True), 2.0)  # a person, for real
    mode.heartbeat(ModeReading(0, True), 3.0)
    mode.tick(3.4)
    assert mode.believed.mode == 10
    mode.tick(3.5)
    assert mode.believed.mode == 0 and mode.take_reports()[0]["new"] == [0, True]


def test_the_mode_guardian_asked_for_is_believed_from_its_first_heartbeat():
    mode = ModeBelief(confirm_s=1.5)
    mode.heartbeat(ModeReading(10, True), 0.0)
    mode.expected = 15
    mode.heartbeat(ModeReading(15, True), 0.4)
    assert mode.believed.mode == 15 and mode.rejected == Counter()


def test_a_home_far_from_the_rover_is_refused_and_one_before_any_fix_waits_for_it():
    rejected = Counter()
    home = HomeBelief(max_from_home_m=1000.0, rejected=rejected)
    far = geodetic_from_ned(5000.0, 0.0, 0.0, HOME)
    home.fire("home", Geodetic(far.lat_deg, far.lon_deg, HOME.alt_m), 0.0)  # before any fix: held
    assert home.state == "PENDING" and home.origin is None
    home.fire("fix", HOME, 0.1)  # the rover is 5 km from that "home"
    assert home.state == "NONE" and rejected["home_far_from_rover"] == 1
    home.fire("home", HOME, 0.2)
    assert home.origin is None  # one report: a forger's, perhaps
    home.fire("home", HOME, 1.2)
    assert home.origin == HOME


def test_one_battery_reading_far_from_the_level_is_refused_a_sustained_one_believed():
    battery = BatteryBelief(confirm_s=5.0)
    for k in range(4):
        battery.observe("SYS_STATUS", 80.0, k * 0.5)
    battery.observe("SYS_STATUS", 0.0, 2.0)  # forged
    assert battery.pct == 80.0 and battery.rejected["battery_jump_unconfirmed"] == 1
    for k in range(12):  # a battery swapped for an empty one: 0 % for 6 s
        battery.observe("SYS_STATUS", 0.0, 2.5 + 0.5 * k)
    assert battery.pct == 0.0 and battery.take_reports()[0]["what"] == "jumped"


def test_battery_status_becomes_the_source_only_once_it_streams():
    battery = BatteryBelief(confirm_s=5.0)
    battery.observe("SYS_STATUS", 80.0, 0.0)
    battery.observe("BATTERY_STATUS", 79.0, 0.1)  # one, forged or not: used, as it is plausible ...
    for k in range(1, 5):
        battery.observe("SYS_STATUS", 80.0 - k * 0.1, k * 0.5)  # ... but SYS_STATUS is not ignored for it
    assert battery.source(2.0) == "SYS_STATUS" and battery.pct == pytest.approx(79.6)
    for k in range(4):
        battery.observe("BATTERY_STATUS", 79.0, 2.0 + k * 0.6)
    assert battery.source(3.8) == "BATTERY_STATUS"
    battery.observe("SYS_STATUS", 50.0, 3.9)  # the other source: not used
    assert battery.pct == 79.0


def test_a_forged_reading_that_makes_battery_status_stream_does_not_take_over_the_level():
    """Live, at start-up (tests/integration/test_forged_live.py): the third BATTERY_STATUS, the one that made it
    the streaming source while SYS_STATUS did not stream yet, was forged at 0 % and adopted as the switch-over's
    level; the genuine 100 % was then a jump, refused for confirm_s."""
    battery = BatteryBelief(confirm_s=5.0)
    for source, t in [("SYS_STATUS", 0.0), ("BATTERY_STATUS", 0.0), ("SYS_STATUS", 0.5), ("SYS_STATUS", 1.0),
                      ("BATTERY_STATUS", 1.0), ("SYS_STATUS", 1.49)]:  # SYS_STATUS: 1.49 s, not streaming yet
        battery.observe(source, 100.0, t)
    battery.observe("BATTERY_STATUS", 0.0, 1.7)  # forged: BATTERY_STATUS streams from this reading on
    assert battery.source(1.7) == "BATTERY_STATUS"
    assert battery.pct == 100.0 and battery.rejected["battery_jump_unconfirmed"] == 1
    battery.observe("BATTERY_STATUS", 100.0, 2.0)  # the autopilot's: the switch-over, at its level
    assert battery.pct == 100.0 and battery.pct_source == "BATTERY_STATUS" and battery.take_reports() == []


def test_a_streaming_battery_status_still_overrules_a_level_read_from_a_message_that_does_not_stream():
    battery = BatteryBelief(confirm_s=5.0)
    battery.observe("SYS_STATUS", 0.0, 0.0)  # the first reading of all, forged: nothing to judge it by
    for k in range(4):
        battery.observe("BATTERY_STATUS", 100.0, 0.1 + 0.6 * k)
    assert battery.source(1.9) == "BATTERY_STATUS" and battery.pct == 100.0


def test_the_beliefs_settings_refuse_an_unknown_key_and_a_nonsense_value_by_name():
    from guardian.config import ConfigError, GuardianConfig, validate

    config = validate(GuardianConfig, {"daemon": {"beliefs": {"max_from_home_m": 250.0}}}, "test.toml")
    assert config.daemon.beliefs.max_from_home_m == 250.0 and GuardianConfig().daemon.beliefs.max_from_home_m == 1000.0
    with pytest.raises(ConfigError) as unknown:
        validate(GuardianConfig, {"daemon": {"beliefs": {"max_from_home": 250.0}}}, "test.toml")
    assert unknown.value.key == "daemon.beliefs.max_from_home"
    with pytest.raises(ConfigError) as negative:
        validate(GuardianConfig, {"daemon": {"beliefs": {"mode_confirm_s": -1}}}, "test.toml")
    assert negative.value.key == "daemon.beliefs.mode_confirm_s"
