"""Unit, frame, sentinel and identity rules of the threat sources (MAVLink common.xml / ardupilotmega.xml)."""

import math

import pytest

from guardian.events import ThreatDetection
from guardian.mavlink import units
from guardian.mavlink.units import Geodetic
from guardian.tracking import measurements as m

HOME = Geodetic(51.0, -2.0, 100.0)


def test_positions_go_through_the_codecs_flat_earth_and_refuse_non_positions():
    # 1e-5 degree north of home and 10 m above it, as guardian/mavlink/units.py places it
    event = m.from_global_position_int(0.0, 7, 510000100, -20000000, 110000, 0, 0, 0, HOME)
    assert event.position == pytest.approx(units.ned_from_geodetic(Geodetic(51.00001, -2.0, 110.0), HOME))
    assert event.position == pytest.approx((1.1132, 0.0, -10.0), abs=1e-4)
    assert m.from_global_position_int(0.0, 7, 0, 0, 110000, 0, 0, 0, HOME) is None  # 0, 0: unknown
    assert m.from_global_position_int(0.0, 7, 950000000, 0, 110000, 0, 0, 0, HOME) is None  # latitude 95


def test_global_position_int_names_the_system():
    event = m.from_global_position_int(3.0, 7, 510000000, -20000000, 125000, 150, -200, 30, HOME)
    assert event.threat_id == "mavlink:7" and event.source == "mavlink" and event.t == 3.0
    assert event.position == pytest.approx((0.0, 0.0, -25.0))
    assert event.velocity == pytest.approx((1.5, -2.0, 0.3))


def test_adsb_vehicle_flags_decide_what_is_known():
    args = dict(t=1.0, icao_address=0xABC123, lat=510000000, lon=-20000000, altitude=130000, heading=9000,
                hor_velocity=1000, ver_velocity=200, home=HOME)
    assert m.from_adsb_vehicle(**args, flags=0) is None  # no valid coordinates
    full = m.from_adsb_vehicle(**args, flags=1 | 2 | 4 | 8 | 128)
    assert full.threat_id == "adsb:abc123" and full.position == pytest.approx((0.0, 0.0, -30.0))
    assert full.velocity == pytest.approx((0.0, 10.0, -2.0)) and full.vertical_sigma_m is None
    bare = m.from_adsb_vehicle(**args, flags=1)
    assert bare.position[2] == 0.0 and bare.vertical_sigma_m == m.UNKNOWN_SIGMA_M and bare.velocity is None


def test_open_drone_id_sentinels():
    args = dict(t=2.0, id_or_mac=b"UAS-42\0\0", latitude=510000000, longitude=-20000000, altitude_geodetic=112.0,
                direction=18000, speed_horizontal=500, speed_vertical=-100, horizontal_accuracy=12,
                vertical_accuracy=5, home=HOME)
    event = m.from_open_drone_id_location(**args)
    assert event.threat_id == "remote_id:UAS-42" and event.position == pytest.approx((0.0, 0.0, -12.0))
    assert event.velocity == pytest.approx((-5.0, 0.0, 1.0))
    assert event.sigma_m == 0.5 and event.vertical_sigma_m == 1.5  # < 1 m and < 3 m, read as 2-sigma bounds
    assert m.from_open_drone_id_location(**{**args, "latitude": 0, "longitude": 0}) is None
    unknown_alt = m.from_open_drone_id_location(**{**args, "altitude_geodetic": -1000.0})
    assert unknown_alt.position[2] == 0.0 and unknown_alt.vertical_sigma_m == m.UNKNOWN_SIGMA_M
    assert m.from_open_drone_id_location(**{**args, "direction": 36100}).velocity is None
    assert m.from_open_drone_id_location(**{**args, "speed_horizontal": 25500}).velocity is None
    assert m.from_open_drone_id_location(**{**args, "speed_vertical": 6300}).velocity == pytest.approx((-5.0, 0.0, 0.0))
    no_accuracy = m.from_open_drone_id_location(**{**args, "horizontal_accuracy": 0, "vertical_accuracy": 0})
    assert no_accuracy.sigma_m is None and no_accuracy.vertical_sigma_m is None  # the source's default applies


def test_remote_id_identity_text_or_mac():
    assert m.remote_id_identity(b"ABC\0\0") == "remote_id:ABC"
    assert m.remote_id_identity([0x02, 0x1A, 0xFF, 0x00, 0x10, 0x20] + [0] * 14) == "remote_id:021aff001020"


def test_obstacle_distance_3d_frames_ranges_and_ids():
    body = m.from_obstacle_distance_3d(1.0, 12, 3.0, 0.0, -1.0, 0.2, 20.0, 0xFFFF)
    assert body == ThreatDetection(1.0, (3.0, 0.0, -1.0), "body_frd", "obstacle", None)
    assert m.from_obstacle_distance_3d(1.0, 7, 3.0, 0.0, 0.0, 0.2, 20.0, 9).sensor_id == 9
    assert m.from_obstacle_distance_3d(1.0, 3, 3.0, 0.0, 0.0, 0.2, 20.0) is None  # a frame we cannot place
    assert m.from_obstacle_distance_3d(1.0, 12, 30.0, 0.0, 0.0, 0.2, 20.0) is None  # beyond max_distance
    assert m.from_obstacle_distance_3d(1.0, 12, math.nan, 0.0, 0.0, 0.2, 20.0) is None


def test_detection_position_in_each_frame():
    own, heading = (1.0, 2.0, 0.0), math.pi / 2  # facing east
    assert m.detection_position(ThreatDetection(0, (3.0, 1.0, -1.0), "body_frd"), own, heading) == pytest.approx(
        (0.0, 5.0, -1.0))  # 3 m ahead (east), 1 m right (south)
    assert m.detection_position(ThreatDetection(0, (3.0, 1.0, -1.0), "local_offset_ned"), own, heading) == (
        4.0, 3.0, -1.0)
    assert m.detection_position(ThreatDetection(0, (3.0, 1.0, -1.0), "local_ned"), own, heading) == (3.0, 1.0, -1.0)
