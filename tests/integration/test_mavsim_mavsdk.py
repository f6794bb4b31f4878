"""MAVSDK, a real independent MAVLink client, flies (drives) the simulated rover over loopback TCP.

It must see an ArduPilot rover, read position, battery, flight mode and home,
arm, hold (the rover stops), goto_location (the rover drives there), upload a
mission and start it (the rover reaches the delivery goal, which ends the
encounter: the sim, run with --once, prints the outcome and exits).
"""

from __future__ import annotations

import json
import math
import threading
import time
from contextlib import contextmanager
from types import SimpleNamespace

import pytest
from mavsim_procs import running_sim, write_scenario

from guardian.mavlink.units import Geodetic, geodetic_from_ned, ned_from_geodetic

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402

HOME = Geodetic(-35.363261, 149.165230, 584.0)  # the sim's default home (ArduPilot SITL's)
GOAL = (4.0, 3.0)
SPEED = "4"  # x real time


def until(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Track:
    """The latest position MAVSDK reports, in local metres about home."""

    def __init__(self, telemetry: Telemetry):
        self.lock = threading.Lock()
        self.ne: tuple[float, float] | None = None
        self.updates = 0
        telemetry.subscribe_position(self._on_position)

    def _on_position(self, position, _user_data) -> None:
        if math.isnan(position.latitude_deg):
            return
        n, e, _ = ned_from_geodetic(Geodetic(position.latitude_deg, position.longitude_deg, HOME.alt_m), HOME)
        with self.lock:
            self.ne, self.updates = (n, e), self.updates + 1

    def get(self) -> tuple[float, float] | None:
        with self.lock:
            return self.ne

    def near(self, point, radius: float) -> bool:
        here = self.get()
        return here is not None and math.dist(here, point) < radius

    def still(self, seconds: float) -> bool:
        before = self.get()
        time.sleep(seconds)
        after = self.get()
        return before is not None and after is not None and math.dist(before, after) < 0.01


def stops_in_hold(telemetry, track: Track, after: str) -> tuple[float, float]:
    """The autopilot shows HOLD and the rover stands still; where it stopped."""
    until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 5, f"HOLD after {after}")
    time.sleep(0.3)  # the last metres of braking, as the kinematic model has none
    assert track.still(1.0), f"the rover kept moving in HOLD after {after}"
    return track.get()


@contextmanager
def mavsdk_on_sim(tmp_path, *sim_args: str):
    """``guardian sim`` on loopback (``--once``, a far drone) and MAVSDK connected to its first autopilot.

    Yields ``run`` with ``run.system``; when the body is done MAVSDK is destroyed, the sim's last stdout line (its
    outcome, printed when the encounter ends) is read into ``run.outcome``, and the sim is stopped either way.
    """
    scenario = write_scenario(tmp_path / "far-drone.toml", drone=(150.0, 150.0), goal=GOAL)
    with running_sim("--listen", "tcpin:127.0.0.1:0", "--scenario", str(scenario), "--speed", SPEED, "--once",
                     *sim_args) as sim:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        run = SimpleNamespace(system=None, outcome=None)
        try:
            sdk.add_any_connection(f"tcpout://127.0.0.1:{sim.port('tcpin')}")
            run.system = sdk.first_autopilot(10.0)
            assert run.system is not None, "MAVSDK found no autopilot"
            yield run
        finally:
            sdk.destroy()
        run.outcome = json.loads(sim.wait_stdout(timeout=15).strip().splitlines()[-1])


def deliver(mission, telemetry, track: Track, places) -> None:
    """Upload a mission through ``places`` (Geodetic), check it downloads the same, start it, see it reach GOAL."""
    items = [MissionItem(latitude_deg=p.lat_deg, longitude_deg=p.lon_deg, relative_altitude_m=0.0,
                         speed_m_s=1.0, is_fly_through=True, acceptance_radius_m=0.2) for p in places]
    mission.upload_mission(MissionPlan(items))
    downloaded = mission.download_mission().mission_items
    assert [(round(i.latitude_deg, 7), round(i.longitude_deg, 7)) for i in downloaded] == [
        (round(p.lat_deg, 7), round(p.lon_deg, 7)) for p in places]
    mission.start_mission()
    until(lambda: telemetry.flight_mode() == FlightMode.MISSION, 5, "MISSION mode")
    until(lambda: track.near(GOAL, 0.3), 30, "the rover to reach the goal")


def test_mavsdk_drives_the_simulated_rover(tmp_path):
    with mavsdk_on_sim(tmp_path) as run:
        system = run.system
        assert system.get_system_id() == 1
        assert system.autopilot_type() == Autopilot.ARDUPILOT and system.vehicle_type() == Vehicle.ROVER

        telemetry, action = Telemetry(system), Action(system)
        track = Track(telemetry)
        until(lambda: track.get() is not None, 10, "a position")
        assert math.dist(track.get(), (0.0, 0.0)) < 0.05  # parked at home
        home = until(lambda: (h := telemetry.home()) and not math.isnan(h.latitude_deg) and h, 10, "home")
        assert (home.latitude_deg, home.longitude_deg) == (pytest.approx(HOME.lat_deg), pytest.approx(HOME.lon_deg))
        battery = until(lambda: (b := telemetry.battery()) and b.remaining_percent > 0 and b, 10, "battery")
        assert battery.remaining_percent == pytest.approx(100, abs=1)
        assert until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 5, "HOLD at boot")

        action.arm()
        until(telemetry.armed, 5, "armed")

        # goto_location: the rover drives off towards a point 6 m north ...
        far = geodetic_from_ned(6.0, 0.0, 0.0, HOME)
        action.goto_location(far.lat_deg, far.lon_deg, HOME.alt_m, 0.0)
        until(lambda: track.get()[0] > 0.5, 15, "the rover to move north")
        # ... hold: it stops where it is.
        action.hold()
        stopped = stops_in_hold(telemetry, track, "hold()")
        assert stopped[0] < 5.0

        # goto_location again: it drives all the way there and stops.
        spot = geodetic_from_ned(2.0, -2.0, 0.0, HOME)
        action.goto_location(spot.lat_deg, spot.lon_deg, HOME.alt_m, 0.0)
        until(lambda: track.near((2.0, -2.0), 0.25), 20, "the rover to reach the goto point")
        assert track.still(0.5)

        # A mission to the delivery goal, uploaded and started: the rover reaches the goal.
        mission = Mission(system)
        via = geodetic_from_ned(2.0, 2.0, 0.0, HOME)
        goal = geodetic_from_ned(*GOAL, 0.0, HOME)
        deliver(mission, telemetry, track, (via, goal))
    outcome = run.outcome
    assert outcome["outcome"] == "goal"
    assert math.dist(outcome["rover"], GOAL) <= 0.2
    assert outcome["counters"]["bad_frames"] == 0 and outcome["counters"]["unsigned_rejected"] == 0


def test_mavsdk_drives_the_simulated_px4_rover(tmp_path):
    """The same drive against guardian sim --firmware px4, read as MAVSDK reads a PX4 rover.

    On PX4 a goto is a DO_REPOSITION driven *in Hold*, so hold() after a goto is no mode change and the rover
    drives on (PX4's behaviour, QGroundControl issue #5707); the test asserts that rather than a stop.
    """
    with mavsdk_on_sim(tmp_path, "--firmware", "px4") as run:
        system = run.system
        assert system.autopilot_type() == Autopilot.PX4 and system.vehicle_type() == Vehicle.ROVER

        telemetry, action = Telemetry(system), Action(system)
        track = Track(telemetry)
        until(lambda: track.get() is not None, 10, "a position")
        assert until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 5, "Hold at boot")
        action.arm()
        until(telemetry.armed, 5, "armed")

        spot = geodetic_from_ned(3.0, -2.0, 0.0, HOME)
        action.goto_location(spot.lat_deg, spot.lon_deg, HOME.alt_m, 0.0)
        until(lambda: track.get()[0] > 0.3, 15, "the rover to move")
        action.hold()
        assert telemetry.flight_mode() == FlightMode.HOLD
        until(lambda: track.near((3.0, -2.0), 0.3), 20, "the rover to reach the goto point, in Hold")

        deliver(Mission(system), telemetry, track, (geodetic_from_ned(*GOAL, 0.0, HOME),))  # no home item on PX4
    assert run.outcome["outcome"] == "goal"
