"""The simulated drones as MAVLink systems of their own, and the rover's obstacle sensor that sees them."""

import numpy as np
import pytest
from mavsim_support import Gcs, autopilot, from_system, of_type, scenario

from sim.config import WorldConfig
from sim.link import mavlink

M = mavlink


@pytest.fixture
def gcs():
    return Gcs(autopilot())


# ---------------------------------------------------------------- the drone and the rover's sensor


def test_drone_is_its_own_quadrotor_system():
    gcs = Gcs(autopilot(scenario=scenario(drone=(8.0, -6.0))))
    seen = gcs.advance(1.0)
    hb = from_system(seen, 2, "HEARTBEAT")[0]
    assert hb.type == M.MAV_TYPE_QUADROTOR
    pos = from_system(seen, 2, "GLOBAL_POSITION_INT")[-1]
    assert gcs.ap.local(pos.lat * 1e-7, pos.lon * 1e-7) == pytest.approx((8.0, -6.0), abs=0.02)
    assert pos.relative_alt == 1700
    assert from_system(seen, 2, "OPEN_DRONE_ID_LOCATION") == [] and of_type(seen, "OBSTACLE_DISTANCE_3D") == []


def test_remote_id_and_obstacle_when_switched_on():
    gcs = Gcs(autopilot(scenario=scenario(drone=(8.0, -6.0)), remote_id=True, obstacle=True))
    seen = gcs.advance(1.0)
    basic = from_system(seen, 2, "OPEN_DRONE_ID_BASIC_ID")[0]
    assert basic.ua_type == M.MAV_ODID_UA_TYPE_HELICOPTER_OR_MULTIROTOR and bytes(basic.uas_id).startswith(b"GUARDIAN")
    loc = from_system(seen, 2, "OPEN_DRONE_ID_LOCATION")[0]
    assert gcs.ap.local(loc.latitude * 1e-7, loc.longitude * 1e-7) == pytest.approx((8.0, -6.0), abs=0.02)
    obstacles = of_type(seen, "OBSTACLE_DISTANCE_3D")
    assert len(obstacles) >= 10 and all(o.get_srcComponent() == 196 and o.obstacle_id == 65535 for o in obstacles)
    o = obstacles[-1]
    assert (o.frame, o.x, o.y, o.z) == (M.MAV_FRAME_BODY_FRD, pytest.approx(8.0), pytest.approx(-6.0), pytest.approx(-1.7))


def test_obstacle_readings_carry_the_worlds_sensing_noise():
    world = WorldConfig(time_limit_s=10_000, sensing={"position_sigma_m": 0.5})
    gcs = Gcs(autopilot(world, scenario=scenario(drone=(8.0, -6.0)), obstacle=True))
    xs = [o.x for o in of_type(gcs.advance(20.0), "OBSTACLE_DISTANCE_3D")]
    assert 0.3 < np.std(xs) < 0.7 and abs(np.mean(xs) - 8.0) < 0.3
