"""MAVSDK drives the simulator's PX4 personality as a user drives a PX4 rover: Offboard, Return, parameters.

Over loopback TCP to ``guardian sim --firmware px4``: MAVSDK reads the flight mode as PX4's (HOLD, OFFBOARD,
RETURN_TO_LAUNCH, MISSION), reads and sets PX4's parameters (an INT32 one goes bytewise, as MAVSDK expects of
PX4), streams a global position setpoint and starts Offboard (the rover drives there), stops it (Hold: the rover
stops), returns to launch (the rover drives home), then delivers a mission to the goal, which ends the run.
"""

from __future__ import annotations

import math
import time

import pytest
from test_mavsim_mavsdk import GOAL, HOME, Track, deliver, mavsdk_on_sim, stops_in_hold, until

from guardian.mavlink.units import geodetic_from_ned

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import Autopilot  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission  # noqa: E402
from mavsdk.plugins.offboard import Offboard, PositionGlobalYaw  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402


def test_mavsdk_drives_the_px4_rover_in_offboard_and_returns_it_to_launch(tmp_path):
    with mavsdk_on_sim(tmp_path, "--firmware", "px4") as run:
        system = run.system
        assert system.autopilot_type() == Autopilot.PX4
        telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
        track = Track(telemetry)
        until(lambda: track.get() is not None, 10, "a position")
        assert until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 5, "Hold at boot")

        # PX4's parameters as MAVSDK reads a PX4: REAL32 as floats, INT32 bytewise.
        param = Param(system)
        assert param.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)
        assert param.get_param_int("COM_OBL_RC_ACT") == 0 and param.get_param_int("MAV_SYS_ID") == 1
        param.set_param_int("COM_OBL_RC_ACT", 5)  # Hold on offboard loss
        assert param.get_param_int("COM_OBL_RC_ACT") == 5

        action.arm()
        until(telemetry.armed, 5, "armed")

        # Offboard: a setpoint first (MAVSDK refuses to start without one), then start; the rover drives there.
        spot = geodetic_from_ned(6.0, 0.0, 0.0, HOME)
        offboard.set_position_global(PositionGlobalYaw(spot.lat_deg, spot.lon_deg, 0.0, 0.0,
                                                       PositionGlobalYaw.AltitudeType.REL_HOME))
        offboard.start()
        until(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5, "OFFBOARD")
        assert offboard.is_active()
        until(lambda: track.get()[0] > 1.5, 15, "the rover to drive north in Offboard")
        # stop(): MAVSDK leaves Offboard for Hold and stops its stream; the rover stops where it is.
        offboard.stop()
        stopped = stops_in_hold(telemetry, track, "offboard.stop()")
        time.sleep(1.0)  # past COM_OF_LOSS_T with no stream: no failsafe, the mode is already Hold
        assert telemetry.flight_mode() == FlightMode.HOLD

        # Return: the rover drives home.
        action.return_to_launch()
        until(lambda: telemetry.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 5, "RETURN_TO_LAUNCH")
        until(lambda: math.dist(track.get(), (0.0, 0.0)) < math.dist(stopped, (0.0, 0.0)) - 1.0, 15,
              "the rover to drive home")

        deliver(Mission(system), telemetry, track, (geodetic_from_ned(*GOAL, 0.0, HOME),))
    assert run.outcome["outcome"] == "goal" and run.outcome["counters"]["bad_frames"] == 0
