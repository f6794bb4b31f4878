"""MAVLink telemetry to core events: frames, units, clocks, identities, and refusals with reasons."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import OwnState, ThreatDetection, ThreatPosition
from guardian.mavlink.units import degE7_from_deg, geodetic_from_ned, mm_from_m
from guardian.mavlink.codec import AutopilotStatus, MissionState, TelemetryDecoder

from .mavlink_helpers import HOME, global_position, heartbeat, home_position, received

ARDUPILOT_ROVER = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_GROUND_ROVER)


def decode(decoder, message, now=None):
    """The decoder's answer to ``message`` at link time ``now``: by default, an own position's own stamp (no latency)."""
    if now is None:
        own = message.get_type() == "GLOBAL_POSITION_INT" and message.get_srcSystem() == 1 == message.get_srcComponent()
        now = message.time_boot_ms / 1000 if own else getattr(decoder, "last_now", 0.0)
    decoder.last_now = now
    return decoder.decode(message, now)


def decoder_with_home(**kwargs):
    decoder = TelemetryDecoder(**kwargs)
    decode(decoder, received(global_position(0, 0.0, 0.0)))  # home is believed near the rover's own position
    decode(decoder, received(home_position()))
    decode(decoder, received(home_position()))  # ... and on two reports that agree
    decoder.rejected.clear()
    return decoder


def test_own_position_becomes_local_ned_on_the_autopilot_clock():
    decoder = decoder_with_home()
    (event,) = decode(decoder, received(global_position(12_340, 3.0, -4.0, vn=0.5)))
    assert isinstance(event, OwnState)
    assert event.t == pytest.approx(12.34)
    assert event.position == pytest.approx((3.0, -4.0, 0.0), abs=0.02)
    assert event.velocity == pytest.approx((0.5, 0.0, 0.0))
    assert event.heading_rad == pytest.approx(math.pi / 2)


def test_no_position_before_home_is_known():
    decoder = TelemetryDecoder()
    assert decode(decoder, received(global_position(1000, 1.0, 1.0))) == []
    assert decoder.rejected == {"own_position_before_home": 1}


def test_battery_from_battery_status_rides_on_own_state():
    decoder = decoder_with_home()
    battery = mavlink.MAVLink_battery_status_message(0, 0, 0, 0, [65535] * 10, -1, -1, -1, 73)
    decode(decoder, received(battery))
    (event,) = decode(decoder, received(global_position(2000, 0.0, 0.0)))
    assert event.battery_pct == 73.0
    decode(decoder, received(mavlink.MAVLink_battery_status_message(0, 0, 0, 0, [65535] * 10, -1, -1, -1, 120)))
    assert decoder.rejected["battery_out_of_range"] == 1 and decoder.battery_pct == 73.0


def test_heartbeat_reports_mode_and_arming():
    decoder = TelemetryDecoder()
    assert decode(decoder, received(heartbeat(mode=15, armed=True))) == [AutopilotStatus(15, True, *ARDUPILOT_ROVER)]
    assert decode(decoder, received(heartbeat(mode=4, armed=False))) == [AutopilotStatus(4, False, *ARDUPILOT_ROVER)]


def test_mission_current_reports_the_total():
    decoder = TelemetryDecoder()
    (state,) = decode(decoder, received(mavlink.MAVLink_mission_current_message(1, 3, 0, 0)))
    assert state == MissionState(1, 3)


def test_another_system_position_is_a_threat_stamped_with_autopilot_time():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    (threat,) = decode(decoder, received(global_position(999_999, 6.0, 8.0, down=-1.7), system=2))
    assert isinstance(threat, ThreatPosition)
    assert threat.threat_id == "mavlink:2" and threat.t == pytest.approx(5.0)
    assert threat.position == pytest.approx((6.0, 8.0, -1.7), abs=0.02)


def test_own_components_and_ground_stations_are_not_threats():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    assert decode(decoder, received(global_position(5_000, 1.0, 1.0), system=1, component=191)) == []
    assert decode(decoder, received(global_position(5_000, 1.0, 1.0), system=255, component=190)) == []


def test_unknown_system_is_refused_when_threats_are_listed():
    decoder = decoder_with_home(threat_systems=frozenset({2}))
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    assert decode(decoder, received(global_position(5_000, 1.0, 1.0), system=7)) == []
    assert decoder.rejected["position_from_unknown_system"] == 1
    assert len(decode(decoder, received(global_position(5_000, 1.0, 1.0), system=2))) == 1


def test_threat_before_any_autopilot_time_is_refused():
    decoder = TelemetryDecoder()
    assert decode(decoder, received(global_position(5_000, 1.0, 1.0), system=2)) == []
    assert decoder.rejected["threat_position_before_autopilot_clock"] == 1


def test_invalid_coordinates_are_refused_with_a_reason():
    decoder = decoder_with_home()
    bad = mavlink.MAVLink_global_position_int_message(1000, 95 * 10**7, 0, 0, 0, 0, 0, 0, 0)  # latitude 95
    assert decode(decoder, received(bad)) == []
    zero = mavlink.MAVLink_global_position_int_message(1000, 0, 0, 0, 0, 0, 0, 0, 0)  # no fix
    assert decode(decoder, received(zero)) == []
    assert decoder.rejected["own_position_invalid_lat_lon"] == 2


def test_a_late_own_position_is_dropped_and_core_time_never_goes_back():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(9_000, 0.0, 0.0)))
    assert decode(decoder, received(global_position(8_000, 5.0, 0.0))) == []  # late: its position is stale
    assert decoder.rejected["autopilot_clock_went_backwards"] == 1
    (fresh,) = decode(decoder, received(global_position(9_100, 0.1, 0.0)))
    assert fresh.t == pytest.approx(9.1)


def test_ground_station_heartbeat_from_the_autopilot_ids_is_not_a_mode():
    decoder = TelemetryDecoder()
    assert decode(decoder, received(heartbeat(vehicle_type=mavlink.MAV_TYPE_GCS))) == []


def test_adsb_remote_id_and_obstacle_reports_become_threat_events():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    place = geodetic_from_ned(10.0, -5.0, 0.0, HOME)
    flags = (mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_ALTITUDE | mavlink.ADSB_FLAGS_VALID_HEADING
             | mavlink.ADSB_FLAGS_VALID_VELOCITY)
    adsb = mavlink.MAVLink_adsb_vehicle_message(
        0xABC123, degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), 0, mm_from_m(HOME.alt_m + 30.0),
        9000, 500, 0, b"DRONE1", 14, 1, flags, 0)
    (event,) = decode(decoder, received(adsb, system=1, component=156))  # a receiver on our own vehicle
    assert isinstance(event, ThreatPosition) and event.source == "adsb" and event.threat_id.startswith("adsb:")
    assert event.position == pytest.approx((10.0, -5.0, -30.0), abs=0.05)
    assert event.velocity == pytest.approx((0.0, 5.0, 0.0), abs=1e-6)  # heading 90 deg at 5 m/s
    odid = mavlink.MAVLink_open_drone_id_location_message(
        0, 0, [7] * 20, 2, 36100, 25500, 6300, degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg),
        -1000.0, -1000.0, 0, -1000.0, 10, 0, 0, 0, 0.0, 0)  # direction, speed and altitude unknown
    (event,) = decode(decoder, received(odid, system=2))
    assert event.source == "remote_id" and event.velocity is None
    assert event.position[:2] == pytest.approx((10.0, -5.0), abs=0.05)
    obstacle = mavlink.MAVLink_obstacle_distance_3d_message(
        5_000, 0, mavlink.MAV_FRAME_BODY_FRD, 65535, 3.0, 4.0, -1.0, 0.5, 30.0)
    (detection,) = decode(decoder, received(obstacle, system=1, component=158))
    assert isinstance(detection, ThreatDetection) and detection.offset == (3.0, 4.0, -1.0)


def threat_reports(icao=0xABC123, uas_id=b"UAS-7"):
    place = geodetic_from_ned(10.0, -5.0, 0.0, HOME)
    lat, lon = degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg)
    flags = mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_ALTITUDE
    adsb = mavlink.MAVLink_adsb_vehicle_message(icao, lat, lon, 0, mm_from_m(HOME.alt_m + 30.0), 0, 0, 0, b"D",
                                                14, 1, flags, 0)
    odid = mavlink.MAVLink_open_drone_id_location_message(
        0, 0, list(uas_id.ljust(20, b"\0")), 2, 36100, 25500, 6300, lat, lon, -1000.0, -1000.0, 0, -1000.0, 10, 0, 0,
        0, 0.0, 0)
    obstacle = mavlink.MAVLink_obstacle_distance_3d_message(
        5_000, 0, mavlink.MAV_FRAME_BODY_FRD, 65535, 3.0, 4.0, -1.0, 0.5, 30.0)
    return adsb, odid, obstacle


@pytest.mark.parametrize("forwarder", [(1, 156), (2, 1)], ids=["own_vehicle", "listed_system"])
def test_threat_systems_apply_to_every_report_a_system_forwards(forwarder):
    decoder = decoder_with_home(threat_systems=frozenset({2}))
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    for report in threat_reports():  # from a listed system, or the vehicle's own receivers and sensors: taken
        assert len(decode(decoder, received(report, system=forwarder[0], component=forwarder[1]))) == 1
    for report in threat_reports():  # from any other system: refused, and counted by reason
        assert decode(decoder, received(report, system=9)) == []
    assert decoder.rejected == {"threat_report_from_unlisted_system": 3}


def test_icao_and_remote_id_allowlists_refuse_every_other_identity():
    decoder = decoder_with_home(threat_icao_addresses=frozenset({0xABC123}), threat_remote_ids=frozenset({"UAS-7"}))
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    listed_adsb, listed_odid, _ = threat_reports()
    other_adsb, other_odid, _ = threat_reports(icao=0x00BEEF, uas_id=b"UAS-8")
    assert decode(decoder, received(listed_adsb))[0].threat_id == "adsb:abc123"
    assert decode(decoder, received(listed_odid, system=2))[0].threat_id == "remote_id:UAS-7"
    assert decode(decoder, received(other_adsb)) == [] and decode(decoder, received(other_odid, system=2)) == []
    assert decoder.rejected == {"adsb_identity_not_listed": 1, "remote_id_identity_not_listed": 1}


def test_threat_reports_that_cannot_be_placed_are_counted():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(5_000, 0.0, 0.0)))
    no_coords = mavlink.MAVLink_adsb_vehicle_message(1, 0, 0, 0, 0, 0, 0, 0, b"X", 0, 1, 0, 0)
    assert decode(decoder, received(no_coords)) == []
    out_of_range = mavlink.MAVLink_obstacle_distance_3d_message(5_000, 0, mavlink.MAV_FRAME_BODY_FRD, 1, 90.0, 0, 0,
                                                                0.5, 30.0)
    assert decode(decoder, received(out_of_range)) == []
    assert decoder.rejected == {"adsb_vehicle_unusable": 1, "obstacle_distance_3d_unusable": 1}


def test_an_autopilot_reboot_needs_several_stamps_and_core_time_carries_on():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(600_000, 0.0, 0.0)), now=600.0)  # 10 minutes up
    # Silent for 4 s, then up again for 2 s: the new clock's first stamps are refused ...
    for k in range(4):
        assert decode(decoder, received(global_position(2_000 + 250 * k, 1.0, 0.0)), now=604.0 + 0.25 * k) == []
    assert decoder.reboots == 0 and decoder.rejected["autopilot_reboot_unconfirmed"] == 1
    assert decoder.rejected["autopilot_clock_unconfirmed"] == 3
    # ... the fifth, a second after the first, confirms it: the core's time goes on by the link time elapsed.
    (rebooted,) = decode(decoder, received(global_position(3_000, 1.0, 0.0)), now=605.0)
    (after,) = decode(decoder, received(global_position(3_500, 1.5, 0.0)), now=605.5)
    assert decoder.reboots == 1 and "rebooted" in [r["what"] for r in decoder.take_reports()]
    assert rebooted.t == pytest.approx(605.0) and after.t == pytest.approx(605.5)
    assert after.position[0] == pytest.approx(1.5, abs=0.01)


def test_a_single_stamp_off_the_clock_neither_reboots_nor_moves_the_clock():
    decoder = decoder_with_home()
    for k in range(10):
        decode(decoder, received(global_position(100_000 + 100 * k, 0.0, 0.0)))
    assert decode(decoder, received(global_position(3_000, 5.0, 0.0)), now=100.95) == []  # a "reboot"
    assert decode(decoder, received(global_position(101_150, 5.0, 0.0)), now=100.95) == []  # 0.2 s ahead
    assert decoder.autopilot_t == pytest.approx(100.9)
    (real,) = decode(decoder, received(global_position(101_000, 0.1, 0.0)))  # the autopilot's next: not late
    assert real.t == pytest.approx(101.0) and decoder.reboots == 0
    assert decoder.rejected["autopilot_reboot_unconfirmed"] == 1
    assert decoder.rejected["autopilot_clock_unconfirmed"] == 1


def test_the_origin_stays_at_the_first_home_when_the_autopilot_moves_its_home():
    from guardian.mavlink.units import Geodetic

    decoder = decoder_with_home()
    origin = decoder.home
    moved = geodetic_from_ned(3.0, 4.0, 0.0, HOME)  # as Rover does while disarmed, or on DO_SET_HOME
    decode(decoder, received(home_position(Geodetic(moved.lat_deg, moved.lon_deg, HOME.alt_m))))
    assert decoder.home == origin
    assert decoder.home_moved_m == pytest.approx(5.0, abs=0.01)
    (own,) = decode(decoder, received(global_position(1_000, 2.0, -1.0)))
    assert own.position[:2] == pytest.approx((2.0, -1.0), abs=0.01)  # still about the first home


def test_only_the_autopilots_messages_count_towards_its_stream_rates():
    decoder = decoder_with_home()
    decode(decoder, received(global_position(1_000, 0.0, 0.0)))
    decode(decoder, received(global_position(1_000, 5.0, 0.0), system=2))  # the drone's: a threat, not a stream
    decode(decoder, received(global_position(1_000, 0.0, 0.0), system=1, component=191))  # another component
    assert decoder.autopilot_messages[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == 2  # with decoder_with_home's
