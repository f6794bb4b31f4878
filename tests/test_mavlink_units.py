"""guardian.mavlink: one test per unit conversion, and ArduPilot Rover's conventions."""

import math

import pytest

from guardian.mavlink import units
from guardian.mavlink.profiles import ardupilot_rover as ardupilot
from guardian.mavlink.profiles.ardupilot_rover import RoverMode, guided_target_kind
from guardian.mavlink.units import Geodetic

HOME = Geodetic(-35.363261, 149.165230, 584.0)


def test_degE7_round_trip_and_rounding():
    assert units.degE7_from_deg(-35.363261) == -353632610
    assert units.degE7_from_deg(149.16523004) == 1491652300  # rounds to the nearest 1e-7 degree
    assert units.deg_from_degE7(1491652300) == pytest.approx(149.16523, abs=1e-12)


def test_centidegrees():
    assert units.cdeg_from_rad(math.pi / 2) == 9000
    assert units.rad_from_cdeg(-18000) == pytest.approx(-math.pi)
    assert units.heading_cdeg_from_rad(-math.pi / 2) == 27000  # headings wrap into [0, 36000)
    assert units.heading_cdeg_from_rad(2 * math.pi) == 0


def test_millimetres_and_centimetres():
    assert units.mm_from_m(584.25) == 584250
    assert units.mm_from_m(1.2344) == 1234
    assert units.mm_from_m(-0.5) == -500
    assert units.m_from_mm(1500) == 1.5
    assert units.cm_from_m(0.57) == 57
    assert units.m_from_cm(-250) == -2.5


def test_local_from_geodetic_matches_ardupilot_scaling():
    # ArduPilot: LOCATION_SCALING_FACTOR = 0.011131884502145034 m per degE7 of latitude.
    north, east, down = units.ned_from_geodetic(Geodetic(HOME.lat_deg + 1e-5, HOME.lon_deg, 590.0), HOME)
    assert north == pytest.approx(100 * 0.011131884502145034, rel=1e-9)
    assert east == 0.0
    assert down == pytest.approx(-6.0)
    _, east, _ = units.ned_from_geodetic(Geodetic(HOME.lat_deg, HOME.lon_deg + 1e-5, 584.0), HOME)
    assert east == pytest.approx(100 * 0.011131884502145034 * math.cos(math.radians(HOME.lat_deg)), rel=1e-9)


def test_geodetic_from_local_inverts_local_from_geodetic():
    for north, east, down in [(0, 0, 0), (12.5, -7.25, -1.7), (-800.0, 950.0, 3.0)]:
        here = units.geodetic_from_ned(north, east, down, HOME)
        back = units.ned_from_geodetic(here, HOME)
        assert back == pytest.approx((north, east, down), abs=1e-9)


def test_flat_earth_error_is_small_at_encounter_scale():
    # 1 km east along the home parallel: compare with the haversine great-circle distance.
    here = units.geodetic_from_ned(0.0, 1000.0, 0.0, HOME)
    phi, dlon = math.radians(HOME.lat_deg), math.radians(here.lon_deg - HOME.lon_deg)
    great = 2 * units.EARTH_RADIUS_M * math.asin(math.cos(phi) * abs(math.sin(dlon / 2)))
    assert great == pytest.approx(1000.0, abs=0.01)


def test_longitude_wraps_at_the_antimeridian():
    home = Geodetic(0.0, 179.99999, 0.0)
    here = units.geodetic_from_ned(0.0, 10.0, 0.0, home)
    assert -180.0 <= here.lon_deg < -179.9
    assert units.ned_from_geodetic(here, home)[1] == pytest.approx(10.0, abs=1e-6)


def test_valid_lat_lon():
    assert units.valid_lat_lon(-35.0, 149.0)
    assert not units.valid_lat_lon(float("nan"), 149.0)
    assert not units.valid_lat_lon(91.0, 0.0)
    assert not units.valid_lat_lon(0.0, 180.5)


def test_rover_mode_numbers_are_ardupilots():
    assert (RoverMode.MANUAL, RoverMode.HOLD, RoverMode.AUTO, RoverMode.RTL, RoverMode.GUIDED) == (0, 4, 10, 11, 15)


def test_position_only_mask_is_0x0DF8():
    assert ardupilot.POSITION_ONLY == 0x0DF8
    assert guided_target_kind(0x0DF8) == "position"


def test_guided_type_mask_rules():
    # An ignored x or y drops the position (Rover tests the group with a bitwise AND) ...
    assert guided_target_kind(ardupilot.POSITION_ONLY | ardupilot.X_IGNORE) == "none"
    assert guided_target_kind(ardupilot.POSITION_ONLY | ardupilot.Y_IGNORE) == "none"
    # ... but z is not in Rover's group: a rover drives to the position whatever z says.
    assert guided_target_kind(ardupilot.POSITION_ONLY | ardupilot.Z_IGNORE) == "position"
    assert ardupilot.VELOCITY_ONLY == 0x0DC7
    assert guided_target_kind(ardupilot.VELOCITY_ONLY) == "velocity"
    assert guided_target_kind(ardupilot.POS_IGNORE | ardupilot.ACC_IGNORE | ardupilot.YAW_RATE_IGNORE) == "velocity+yaw"
    assert guided_target_kind(ardupilot.POS_IGNORE | ardupilot.ACC_IGNORE | ardupilot.YAW_IGNORE) == "velocity+yaw_rate"
    assert guided_target_kind(ardupilot.POS_IGNORE | ardupilot.VEL_IGNORE | ardupilot.ACC_IGNORE
                              | ardupilot.YAW_RATE_IGNORE) == "yaw"
    assert guided_target_kind(ardupilot.POS_IGNORE | ardupilot.VEL_IGNORE | ardupilot.ACC_IGNORE
                              | ardupilot.YAW_IGNORE) == "yaw_rate"
    # Velocity with acceleration not ignored is not obeyed at all.
    assert guided_target_kind(ardupilot.POS_IGNORE | ardupilot.YAW_IGNORE | ardupilot.YAW_RATE_IGNORE) == "none"
    # Everything ignored: nothing to do.
    assert guided_target_kind(0xFFFF) == "none"
    # A usable position wins whatever else is set.
    assert guided_target_kind(0) == "position"
