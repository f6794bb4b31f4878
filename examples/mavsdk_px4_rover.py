#!/usr/bin/env python3
"""Drive guardian's simulated PX4 rover with MAVSDK, as a user drives a real PX4.

An independent referee for ``guardian sim --firmware px4``: a plain MAVSDK client
(the ``mavsdk`` Python package, 4.x, its asyncio API) that knows nothing of guardian
and checks the simulated rover answers as a PX4 rover would:

 1. ``connect``        first autopilot on 127.0.0.1; PX4, and a ground rover
 2. ``telemetry``      position, battery, flight mode (HOLD at boot), disarmed, health
 3. ``arm``            ``action.arm()``, telemetry shows armed
 4. ``goto``           ``action.goto_location()`` ~10 m north; the rover drives there
 5. ``hold``           ``action.hold()``: flight mode HOLD, the rover stands still
 6. ``mission_upload`` a 2-item mission uploaded, downloaded back, compared
 7. ``mission_start``  ``mission.start_mission()``: flight mode MISSION, progress to the end
 8. ``return``         ``action.return_to_launch()``: RETURN_TO_LAUNCH, drives home and stops
 9. ``offboard_start`` ``offboard.set_position_global()`` + ``start()``: OFFBOARD, moves
10. ``offboard_stop``  ``offboard.stop()``: leaves OFFBOARD
11. ``disarm``         ``action.disarm()``, telemetry shows disarmed

Each step prints one line ``PASS <step>: ...`` or ``FAIL <step>: ...`` (``SKIP`` when
a step it needs failed), then one JSON summary line. The exit status is 0 only if
every step passed. Every wait has a timeout (``--timeout-scale`` stretches them all).

Run it against a simulator you started yourself, in two terminals::

    guardian sim --firmware px4 --listen udpin:127.0.0.1:14540
    python examples/mavsdk_px4_rover.py --port 14540

(``--transport tcp`` with ``guardian sim --firmware px4 --listen tcpin:127.0.0.1:5760``
and ``--port 5760`` works the same way.) Or let the script start and stop the
simulator itself, on a free loopback port::

    python examples/mavsdk_px4_rover.py --spawn

``--spawn`` runs ``guardian sim --firmware px4 --listen udpin:127.0.0.1:0``, reads the
port the simulator reports on stderr (``guardian sim: listening udpin:127.0.0.1:PORT``)
and always stops it at the end (SIGTERM to its process group, SIGKILL if it has not
exited in 10 s).
Run from a source checkout, put the checkout on ``PYTHONPATH``.

The script only ever connects to 127.0.0.1. It commands a vehicle: do not point it
at a real rover.
"""

import argparse
import asyncio
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionGlobalYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from mavsdk.logging import LogLevel, log_subscribe

HOST = "127.0.0.1"
EARTH_RADIUS_M = 6378137.0


class StepFailed(Exception):
    """A check inside a step did not hold."""


class Skipped(Exception):
    """A step could not run because one it needs failed."""


# ---------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------


def offset(lat_deg, lon_deg, north_m, east_m):
    """The point north_m / east_m metres from (lat, lon), flat-earth (fine at 100 m)."""
    dlat = math.degrees(north_m / EARTH_RADIUS_M)
    dlon = math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat_deg))))
    return lat_deg + dlat, lon_deg + dlon


def distance_m(lat1, lon1, lat2, lon2):
    """Haversine distance in metres."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


# ---------------------------------------------------------------------------
# The simulator, when --spawn
# ---------------------------------------------------------------------------


class SpawnedSim:
    """``guardian sim --firmware px4`` on a free 127.0.0.1 port, stopped on close()."""

    LISTEN = re.compile(r"guardian sim: listening (udpin|tcpin):127\.0\.0\.1:(\d+)")

    def __init__(self, transport, speed, extra_args, startup_timeout_s):
        self.transport = transport
        guardian = shutil.which("guardian")
        if guardian:
            cmd = [guardian]
        else:  # a checkout without the console script installed
            cmd = [sys.executable, "-c", "import sys; from guardian.cli import main; sys.exit(main())"]
        cmd += ["sim", "--firmware", "px4", "--listen", f"{transport}in:{HOST}:0", "--speed", str(speed)]
        cmd += extra_args
        self.cmd = cmd
        # stderr to a file: nothing to drain, and it can be shown if the sim dies.
        self.log = tempfile.NamedTemporaryFile(prefix="guardian-sim-", suffix=".log", delete=False)
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=self.log, stderr=self.log, start_new_session=True
        )
        self.port = self._wait_for_port(startup_timeout_s)

    def _read_log(self):
        with open(self.log.name, "r", errors="replace") as f:
            return f.read()

    def _wait_for_port(self, timeout_s):
        deadline = time.monotonic() + timeout_s
        port = None
        while time.monotonic() < deadline:
            text = self._read_log()
            m = self.LISTEN.search(text)
            if m:
                port = int(m.group(2))
            if port and "guardian sim: ready" in text:
                return port
            if self.proc.poll() is not None:
                raise RuntimeError(f"guardian sim exited ({self.proc.returncode}): {text.strip()[-2000:]}")
            time.sleep(0.1)
        raise RuntimeError(f"guardian sim did not report its port within {timeout_s:.0f} s")

    def _signal(self, sig):
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def close(self, timeout_s=10.0):
        """Terminate, wait, kill if needed; return the simulator's last stderr line."""
        # The simulator runs in its own session: signal that group, so a wrapper
        # (a pyenv shim, say) and the simulator behind it both go.
        if self.proc.poll() is None:
            self._signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL)
                self.proc.wait(timeout=timeout_s)
        self.log.close()
        text = self._read_log()
        try:
            os.unlink(self.log.name)
        except OSError:
            pass
        lines = [line for line in text.splitlines() if line.strip()]
        return lines[-1] if lines else ""


# ---------------------------------------------------------------------------
# Telemetry kept up to date in the background
# ---------------------------------------------------------------------------


class Watch:
    """Latest telemetry, fed by MAVSDK subscriptions running as tasks."""

    def __init__(self, telemetry, mission):
        self.telemetry = telemetry
        self.mission = mission
        self.position = None
        self.flight_mode = None
        self.armed = None
        self.battery = None
        self.home = None
        self.progress = None
        self.health = None
        self.gps = None
        self.landed = None
        self.max_speed = 0.0  # peak ground speed since reset_speed(), from VelocityNed
        self.modes_seen = []  # every flight mode, in order of change
        self.tasks = []

    def start(self):
        feeds = [
            (self.telemetry.subscribe_position, "position"),
            (self.telemetry.subscribe_flight_mode, "flight_mode"),
            (self.telemetry.subscribe_armed, "armed"),
            (self.telemetry.subscribe_battery, "battery"),
            (self.telemetry.subscribe_home, "home"),
            (self.mission.subscribe_mission_progress, "progress"),
            (self.telemetry.subscribe_health, "health"),
            (self.telemetry.subscribe_gps_info, "gps"),
            (self.telemetry.subscribe_landed_state, "landed"),
            (self.telemetry.subscribe_velocity_ned, "velocity"),
        ]
        for subscribe, attr in feeds:
            self.tasks.append(asyncio.create_task(self._feed(subscribe, attr)))

    async def _feed(self, subscribe, attr):
        async for value in subscribe():
            if attr == "flight_mode" and (not self.modes_seen or self.modes_seen[-1] != value):
                self.modes_seen.append(value)
            if attr == "velocity":
                self.max_speed = max(self.max_speed, math.hypot(value.north_m_s, value.east_m_s))
            setattr(self, attr, value)

    async def stop(self):
        for task in self.tasks:
            task.cancel()
        await asyncio.gather(*self.tasks, return_exceptions=True)

    async def until(self, what, predicate, timeout_s, period_s=0.1):
        """Wait until predicate() is true; StepFailed naming `what` after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                if predicate():
                    return
            except (TypeError, AttributeError):  # telemetry not there yet
                pass
            if time.monotonic() >= deadline:
                raise StepFailed(f"timed out after {timeout_s:.0f} s waiting for {what}")
            await asyncio.sleep(period_s)

    def reset_speed(self):
        self.max_speed = 0.0

    def dist_to(self, lat, lon):
        return distance_m(self.position.latitude_deg, self.position.longitude_deg, lat, lon)

    def mode_name(self):
        return self.flight_mode.name if self.flight_mode is not None else "none"


# ---------------------------------------------------------------------------
# The run
# ---------------------------------------------------------------------------


class Referee:
    def __init__(self, args, url):
        self.args = args
        self.url = url
        self.k = args.timeout_scale
        self.results = []
        self.failed_steps = set()

    def t(self, seconds):
        return seconds * self.k

    async def call(self, what, coro, timeout_s=20.0):
        """A MAVSDK request, bounded; its MAVSDK error becomes a StepFailed."""
        try:
            return await asyncio.wait_for(coro, self.t(timeout_s))
        except asyncio.TimeoutError:
            raise StepFailed(f"{what}: no answer within {self.t(timeout_s):.0f} s") from None
        except StepFailed:
            raise
        except Exception as e:  # ActionError, MissionError, OffboardError, ...
            raise StepFailed(f"{what}: {type(e).__name__}: {e}") from None

    async def step(self, name, body, needs=()):
        start = time.monotonic()
        missing = [n for n in needs if n in self.failed_steps]
        try:
            if missing:
                raise Skipped(f"needs {', '.join(missing)}")
            detail = await body()
            status = "PASS"
        except Skipped as e:
            status, detail = "SKIP", str(e)
        except StepFailed as e:
            status, detail = "FAIL", str(e)
        except Exception as e:  # a bug in this script or an unexpected MAVSDK error
            status, detail = "FAIL", f"{type(e).__name__}: {e}"
        seconds = time.monotonic() - start
        if status != "PASS":
            self.failed_steps.add(name)
        self.results.append({"step": name, "status": status, "detail": detail, "seconds": round(seconds, 1)})
        print(f"{status} {name}: {detail} ({seconds:.1f} s)", flush=True)
        return status == "PASS"

    async def run(self):
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as mavsdk:
            self.mavsdk = mavsdk
            self.watch = None
            try:
                await self.steps()
            finally:
                if self.watch is not None:
                    await self.watch.stop()
                    await self.safe_disarm()

    async def safe_disarm(self):
        """Leave offboard and the vehicle disarmed whatever happened (best effort, bounded)."""
        try:
            if await asyncio.wait_for(self.offboard.is_active(), self.t(5)):
                await asyncio.wait_for(self.offboard.stop(), self.t(10))
        except Exception:
            pass
        if self.watch.armed:
            try:
                await asyncio.wait_for(self.action.disarm(), self.t(10))
            except Exception:
                pass

    async def steps(self):
        await self.step("connect", self.connect)
        await self.step("telemetry", self.check_telemetry, needs=["connect"])
        await self.step("arm", self.arm, needs=["connect"])
        await self.step("goto", self.goto, needs=["arm"])
        await self.step("hold", self.hold, needs=["arm"])
        await self.step("mission_upload", self.mission_upload, needs=["connect"])
        await self.step("mission_start", self.mission_start, needs=["mission_upload"])
        await self.step("return", self.return_to_launch, needs=["arm", "telemetry"])
        await self.step("offboard_start", self.offboard_start, needs=["arm"])
        await self.step("offboard_stop", self.offboard_stop, needs=["offboard_start"])
        await self.step("disarm", self.disarm, needs=["connect"])

    # -- 1 ------------------------------------------------------------------

    async def connect(self):
        await self.call("add_any_connection", self.mavsdk.add_any_connection(self.url), 10)
        first = await self.mavsdk.first_autopilot(timeout_s=self.t(30))
        if first is None:
            raise StepFailed(f"no autopilot heard on {self.url} within {self.t(30):.0f} s")
        first_id = await first.get_system_id()
        system = first
        if first_id != self.args.system_id:
            # The simulator's drones are autopilots too (systems 2, 3, ...): pick the rover.
            system = None
            deadline = time.monotonic() + self.t(10)
            while system is None and time.monotonic() < deadline:
                for s in await self.mavsdk.get_systems():
                    if await s.get_system_id() == self.args.system_id and await s.has_autopilot():
                        system = s
                await asyncio.sleep(0.2)
            if system is None:
                raise StepFailed(f"first autopilot is system {first_id}; system {self.args.system_id} not found")
        self.system = system
        autopilot = await system.autopilot_type()
        vehicle = await system.vehicle_type()
        if autopilot != Autopilot.PX4:
            raise StepFailed(f"autopilot type {Autopilot(autopilot).name}, expected PX4")
        if vehicle != Vehicle.ROVER:
            raise StepFailed(f"vehicle type {Vehicle(vehicle).name}, expected ROVER")
        self.action = ActionAsync(system)
        self.mission = MissionAsync(system)
        self.offboard = OffboardAsync(system)
        self.telemetry = TelemetryAsync(system)
        self.param = ParamAsync(system)
        self.watch = Watch(self.telemetry, self.mission)
        self.watch.start()
        return (
            f"first autopilot system {first_id}, using system {self.args.system_id}: "
            f"autopilot {Autopilot(autopilot).name}, vehicle {Vehicle(vehicle).name}"
        )

    # -- 2 ------------------------------------------------------------------

    async def check_telemetry(self):
        w = self.watch
        await w.until("position", lambda: not math.isnan(w.position.latitude_deg), self.t(15))
        await w.until("battery", lambda: w.battery is not None, self.t(15))
        await w.until("flight mode", lambda: w.flight_mode is not None, self.t(15))
        await w.until("armed state", lambda: w.armed is not None, self.t(15))
        # As MAVSDK's own examples do before arming: a global position, a home, armable.
        await w.until(
            "health: global position, home, armable",
            lambda: w.health.is_global_position_ok and w.health.is_home_position_ok and w.health.is_armable,
            self.t(15),
        )
        await w.until("GPS info", lambda: w.gps is not None, self.t(10))
        await w.until("landed state", lambda: w.landed is not None, self.t(10))
        p, b = w.position, w.battery
        if not (-90 <= p.latitude_deg <= 90 and -180 <= p.longitude_deg <= 180):
            raise StepFailed(f"position out of range: {p.latitude_deg}, {p.longitude_deg}")
        if not (b.voltage_v > 0 or 0 <= b.remaining_percent <= 100):
            raise StepFailed(f"battery has neither voltage nor remaining: {b.voltage_v} V, {b.remaining_percent} %")
        if w.flight_mode != FlightMode.HOLD:
            raise StepFailed(f"flight mode at boot {w.mode_name()}, expected HOLD")
        if w.armed:
            raise StepFailed("armed at boot")
        # Home, for the return step: the telemetry home if it comes, else where we started.
        try:
            await w.until("home", lambda: w.home is not None and not math.isnan(w.home.latitude_deg), self.t(5))
            self.home = (w.home.latitude_deg, w.home.longitude_deg)
            home_note = f"home {self.home[0]:.6f}, {self.home[1]:.6f}"
        except StepFailed:
            self.home = (p.latitude_deg, p.longitude_deg)
            home_note = "no HOME_POSITION (home taken as the start)"
        # The rover's speed limit, which PX4's rover modules drive auto modes at when no speed is given
        # (informational: a value <= 0, PX4's default, stops the position controller).
        try:
            limit = await asyncio.wait_for(self.param.get_param_float("RO_SPEED_LIM"), self.t(10))
            limit_note = f"RO_SPEED_LIM {limit:.2f} m/s"
        except Exception as e:
            limit_note = f"RO_SPEED_LIM unreadable ({type(e).__name__})"
        return (
            f"position {p.latitude_deg:.6f}, {p.longitude_deg:.6f}, {p.absolute_altitude_m:.1f} m AMSL; "
            f"battery {b.voltage_v:.2f} V {b.remaining_percent:.0f} %; mode {w.mode_name()}; disarmed; "
            f"GPS {w.gps.fix_type.name} {w.gps.num_satellites} sats; {w.landed.name}; health ok; {home_note}; {limit_note}"
        )

    # -- 3 ------------------------------------------------------------------

    async def arm(self):
        await self.call("arm", self.action.arm())
        await self.watch.until("armed", lambda: self.watch.armed is True, self.t(10))
        return f"armed, mode {self.watch.mode_name()}"

    # -- 4, 5 ---------------------------------------------------------------

    async def goto(self):
        w = self.watch
        p = w.position
        lat, lon = offset(p.latitude_deg, p.longitude_deg, self.args.distance_m, 0.0)
        d0 = w.dist_to(lat, lon)
        w.reset_speed()
        await self.call("goto_location", self.action.goto_location(lat, lon, p.absolute_altitude_m, float("nan")))
        # Moving toward it: closer by a third of the way, then there (within 2 m).
        await w.until("the rover to close in on the goto point", lambda: w.dist_to(lat, lon) < d0 * 2 / 3, self.t(30))
        moving_mode = w.mode_name()
        await w.until("the rover to reach the goto point", lambda: w.dist_to(lat, lon) < 2.0, self.t(60))
        # PX4 drives a reposition in Hold and stops there by itself (within NAV_ACC_RAD).
        moved = await self.still("the rover to stop at the goto point", self.t(30))
        return (
            f"{d0:.1f} m -> {w.dist_to(lat, lon):.1f} m from the target, stopped (moved {moved:.2f} m in 2 s); "
            f"mode while driving {moving_mode}; peak {w.max_speed:.2f} m/s"
        )

    async def still(self, what, timeout_s, window_s=2.0, tolerance_m=0.2):
        """Wait until the rover moves less than tolerance_m in window_s; return that move."""
        w = self.watch
        deadline = time.monotonic() + timeout_s
        while True:
            p0 = (w.position.latitude_deg, w.position.longitude_deg)
            await asyncio.sleep(window_s)
            moved = w.dist_to(*p0)
            if moved < tolerance_m:
                return moved
            if time.monotonic() >= deadline:
                raise StepFailed(
                    f"timed out after {timeout_s:.0f} s waiting for {what} (moved {moved:.2f} m in {window_s:.0f} s)"
                )

    async def hold(self):
        w = self.watch
        await self.call("hold", self.action.hold())
        await w.until("flight mode HOLD", lambda: w.flight_mode == FlightMode.HOLD, self.t(10))
        # Standing still. (On PX4 a goto is driven in Hold already, so hold() after a goto
        # is no mode change and does not stop a rover still under way: the goto step
        # waits for it to stop first.)
        p0 = (w.position.latitude_deg, w.position.longitude_deg)
        await asyncio.sleep(3.0)
        moved = w.dist_to(*p0)
        if moved > 0.3:
            raise StepFailed(f"in HOLD but moved {moved:.2f} m in 3 s")
        return f"mode HOLD, moved {moved:.2f} m in 3 s"

    # -- 6, 7 ---------------------------------------------------------------

    def mission_points(self):
        p = self.watch.position
        east = self.args.distance_m
        return [
            offset(p.latitude_deg, p.longitude_deg, 0.0, east),
            offset(p.latitude_deg, p.longitude_deg, 0.0, 2 * east),
        ]

    @staticmethod
    def item(lat, lon):
        return MissionItem(
            latitude_deg=lat,
            longitude_deg=lon,
            relative_altitude_m=0.0,
            speed_m_s=float("nan"),
            is_fly_through=False,
            gimbal_pitch_deg=float("nan"),
            gimbal_yaw_deg=float("nan"),
            camera_action=MissionItem.CameraAction.NONE,
            loiter_time_s=float("nan"),
            camera_photo_interval_s=1.0,
            acceptance_radius_m=2.0,
            yaw_deg=float("nan"),
            camera_photo_distance_m=float("nan"),
            vehicle_action=MissionItem.VehicleAction.NONE,
        )

    async def mission_upload(self):
        await self.watch.until("position", lambda: not math.isnan(self.watch.position.latitude_deg), self.t(10))
        self.points = self.mission_points()
        plan = MissionPlan([self.item(lat, lon) for lat, lon in self.points])
        await self.call("upload_mission", self.mission.upload_mission(plan), 30)
        back = await self.call("download_mission", self.mission.download_mission(), 30)
        items = back.mission_items
        if len(items) != len(self.points):
            raise StepFailed(f"downloaded {len(items)} items, uploaded {len(self.points)}")
        for i, (got, (lat, lon)) in enumerate(zip(items, self.points)):
            err = distance_m(got.latitude_deg, got.longitude_deg, lat, lon)
            if err > 0.05:
                raise StepFailed(f"item {i} came back {err:.3f} m from where it was uploaded")
            if abs(got.relative_altitude_m) > 0.1:
                raise StepFailed(f"item {i} came back at {got.relative_altitude_m} m, uploaded 0")
            if got.is_fly_through:
                raise StepFailed(f"item {i} came back fly-through, uploaded stop-at")
            if not math.isnan(got.acceptance_radius_m) and abs(got.acceptance_radius_m - 2.0) > 0.01:
                raise StepFailed(f"item {i} came back with acceptance radius {got.acceptance_radius_m}, uploaded 2")
        return f"{len(items)} items uploaded and downloaded back identical"

    async def mission_start(self):
        w = self.watch
        total = len(self.points)
        w.reset_speed()
        await self.call("start_mission", self.mission.start_mission())
        await w.until("flight mode MISSION", lambda: w.flight_mode == FlightMode.MISSION, self.t(10))
        await w.until(
            "mission progress total", lambda: w.progress is not None and w.progress.total == total, self.t(10)
        )
        lat, lon = self.points[-1]
        d0 = w.dist_to(lat, lon)
        await w.until(
            f"mission progress {total}/{total}", lambda: w.progress.current >= total, self.t(30 + 10 * d0)
        )
        finished = await self.call("is_mission_finished", self.mission.is_mission_finished())
        if not finished:
            raise StepFailed(f"progress {w.progress.current}/{w.progress.total} but is_mission_finished() is False")
        d1 = w.dist_to(lat, lon)
        if d1 > 3.0:
            raise StepFailed(f"mission finished {d1:.1f} m from its last item")
        # A PX4 rover drops back to Hold when its mission ends.
        try:
            await w.until("HOLD after the mission", lambda: w.flight_mode == FlightMode.HOLD, self.t(10))
            after = "HOLD"
        except StepFailed:
            after = w.mode_name()
        return (
            f"mode MISSION, progress {w.progress.current}/{w.progress.total}, {d1:.1f} m from the last item; "
            f"peak {w.max_speed:.2f} m/s; mode after {after}"
        )

    # -- 8 ------------------------------------------------------------------

    async def return_to_launch(self):
        w = self.watch
        hlat, hlon = self.home
        d0 = w.dist_to(hlat, hlon)
        if d0 < 5.0:
            raise StepFailed(f"only {d0:.1f} m from home: nothing to return from")
        w.reset_speed()
        await self.call("return_to_launch", self.action.return_to_launch())
        await w.until(
            "flight mode RETURN_TO_LAUNCH", lambda: w.flight_mode == FlightMode.RETURN_TO_LAUNCH, self.t(10)
        )
        await w.until("the rover to head home", lambda: w.dist_to(hlat, hlon) < d0 - 3.0, self.t(30))
        await w.until("the rover to reach home", lambda: w.dist_to(hlat, hlon) < 3.0, self.t(30 + 10 * d0))
        # A rover's Return ends at home (RtlDirect goes straight to its land item), stopped.
        await self.still("the rover to stop at home", self.t(30))
        return (
            f"mode RETURN_TO_LAUNCH, {d0:.1f} m -> {w.dist_to(hlat, hlon):.1f} m from home; "
            f"peak {w.max_speed:.2f} m/s; mode after {w.mode_name()}"
        )

    # -- 9, 10 --------------------------------------------------------------

    async def offboard_start(self):
        w = self.watch
        p = w.position
        lat, lon = offset(p.latitude_deg, p.longitude_deg, 0.0, -self.args.distance_m)
        d0 = w.dist_to(lat, lon)
        setpoint = PositionGlobalYaw(lat, lon, 0.0, 0.0, PositionGlobalYaw.AltitudeType.REL_HOME)
        await self.call("set_position_global", self.offboard.set_position_global(setpoint))
        w.reset_speed()
        await self.call("offboard.start", self.offboard.start())
        await w.until("flight mode OFFBOARD", lambda: w.flight_mode == FlightMode.OFFBOARD, self.t(10))
        await w.until("the rover to close in on the setpoint", lambda: w.dist_to(lat, lon) < d0 * 2 / 3, self.t(30))
        await w.until("the rover to reach the setpoint", lambda: w.dist_to(lat, lon) < 2.0, self.t(60))
        active = await self.call("offboard.is_active", self.offboard.is_active())
        if not active:
            raise StepFailed("offboard.is_active() is False in OFFBOARD")
        return (
            f"mode OFFBOARD, {d0:.1f} m -> {w.dist_to(lat, lon):.1f} m from the setpoint; peak {w.max_speed:.2f} m/s"
        )

    async def offboard_stop(self):
        w = self.watch
        await self.call("offboard.stop", self.offboard.stop())
        await w.until("a mode other than OFFBOARD", lambda: w.flight_mode != FlightMode.OFFBOARD, self.t(10))
        active = await self.call("offboard.is_active", self.offboard.is_active())
        if active:
            raise StepFailed(f"mode {w.mode_name()} but offboard.is_active() is True")
        return f"left OFFBOARD for {w.mode_name()}"

    # -- 11 -----------------------------------------------------------------

    async def disarm(self):
        await self.call("disarm", self.action.disarm())
        await self.watch.until("disarmed", lambda: self.watch.armed is False, self.t(10))
        return f"disarmed, mode {self.watch.mode_name()}"


def mavsdk_log(verbose):
    """MAVSDK's own log: warnings and errors to stderr (everything with --verbose)."""

    def handler(level, message, file, line):
        if verbose or level >= LogLevel.WARN:
            print(f"mavsdk {level.name}: {message}", file=sys.stderr, flush=True)
        return True  # replaces MAVSDK's default printing

    log_subscribe(handler)


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--spawn", action="store_true", help="start guardian sim --firmware px4 on a free port, stop it at the end"
    )
    ap.add_argument("--port", type=int, default=14540, help="the simulator's port on 127.0.0.1 (without --spawn) [14540]")
    ap.add_argument(
        "--transport", choices=["udp", "tcp"], default="udp", help="the simulator listens udpin: or tcpin: [udp]"
    )
    ap.add_argument("--system-id", type=int, default=1, help="the rover's MAVLink system id [1]")
    ap.add_argument("--distance-m", type=float, default=10.0, help="how far each leg goes [10]")
    ap.add_argument("--timeout-scale", type=float, default=1.0, help="multiply every timeout (slow machines) [1]")
    ap.add_argument("--sim-speed", type=float, default=1.0, help="with --spawn: guardian sim --speed [1]")
    ap.add_argument(
        "--sim-arg", action="append", default=[], help="with --spawn: one more guardian sim argument (repeatable)"
    )
    ap.add_argument("--verbose", action="store_true", help="MAVSDK's debug and info log too")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    mavsdk_log(args.verbose)
    sim = None
    sim_note = None
    referee = None
    error = None
    try:
        if args.spawn:
            sim = SpawnedSim(args.transport, args.sim_speed, args.sim_arg, startup_timeout_s=60 * args.timeout_scale)
            port = sim.port
        else:
            port = args.port
        url = f"{args.transport}out://{HOST}:{port}"
        print(f"connecting to {url}" + (f" (spawned: {' '.join(sim.cmd)})" if sim else ""), flush=True)
        referee = Referee(args, url)
        asyncio.run(referee.run())
    except KeyboardInterrupt:
        error = "interrupted"
    except Exception as e:
        error = f"{type(e).__name__}: {e}"
        print(f"FAIL setup: {error}", flush=True)
    finally:
        if sim is not None:
            sim_note = sim.close()
    results = referee.results if referee else []
    counts = {s: sum(r["status"] == s for r in results) for s in ("PASS", "FAIL", "SKIP")}
    ok = error is None and counts["FAIL"] == 0 and counts["SKIP"] == 0 and counts["PASS"] > 0
    summary = {
        "result": "PASS" if ok else "FAIL",
        "passed": counts["PASS"],
        "failed": counts["FAIL"],
        "skipped": counts["SKIP"],
        "steps": {r["step"]: r["status"] for r in results},
        "error": error,
        "sim": sim_note,
    }
    print(json.dumps(summary), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
