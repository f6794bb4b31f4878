"""The rover engine: the world's phases, stepping, dispatch of what arrives; the rooms beside it are mixins."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from guardian.mavlink.units import Geodetic, ned_from_geodetic
from sim import drone as drone_msgs
from sim.ardupilot_rover import RoverMode
from sim.link import SIGNING_REFUSALS, LinkError, Out, mavlink
from sim.mission import MissionProtocol
from sim.scenarios import Scenario
from sim.vehicles import DroneState, RoverControl, RoverState, step_rover, wrap
from sim.world import Observation, World, WorldState
from sim.autopilot.base import SIGNING_REPORT_S, SimOptions, _Guided, _MissionRun, Counters
from sim.autopilot.commands import CommandHandling
from sim.autopilot.missions import MissionRunner
from sim.autopilot.params import ParameterServer
from sim.autopilot.streams import StreamScheduler


class RoverAutopilot(MissionRunner, CommandHandling, ParameterServer, StreamScheduler):
    """System 1 (the rover's autopilot) and systems 2, 3, ... (the drones) over one world."""

    sysid, compid = 1, 1

    def __init__(self, world: World, scenario: Scenario, rng: np.random.Generator, options: SimOptions = SimOptions()):
        self.world = world
        self.config = world.config
        self.scenario = scenario
        self.rng = rng
        # Sensor readings outside the encounter draw from their own stream, so they never
        # shift the world's random sequence (an autostarted encounter replays the campaign's).
        self._sensor_rng = rng.spawn(1)[0]
        self.options = options
        self.home = options.home
        self.dt = self.config.dt_s
        self.now = 0.0
        self._steps = 0
        self.counters = Counters()

        self.phase = "pre"  # pre | encounter | post
        self.encounter_start: float | None = None
        self.outcome: dict | None = None
        self._state: WorldState | None = None
        self._observation: Observation | None = None
        self._free = RoverState(scenario.rover[0], scenario.rover[1], scenario.rover_heading_rad)
        self._free_parcel: tuple[float, float] | None = None
        self._landed_drones: tuple[DroneState, ...] = ()
        self._prev_heading = scenario.rover_heading_rad
        self._yaw_rate = 0.0
        self._battery = 100.0

        rover = self.config.rover
        self.params: dict[str, float] = {
            "CRUISE_SPEED": rover.cruise_speed_mps,
            "WP_SPEED": rover.cruise_speed_mps,
            "WP_RADIUS": rover.arrive_radius_m,
            "RTL_SPEED": 0.0,
            "GUID_TIMEOUT": 3.0,
            "SYSID_THISMAV": float(self.sysid),
        }
        self._param_limits = {"CRUISE_SPEED": (0.0, 100.0), "WP_SPEED": (0.0, 100.0), "WP_RADIUS": (0.0, 1000.0),
                              "RTL_SPEED": (0.0, 100.0), "GUID_TIMEOUT": (0.1, 5.0)}
        self._read_only = {"SYSID_THISMAV"}

        self.armed = False
        self.mode = RoverMode.HOLD
        self.speed = self.default_speed()
        self._guided = _Guided()
        self._run = _MissionRun()
        self._release_pending = False
        self._last_signing_report = -math.inf
        self.missions = MissionProtocol(self.sysid, self.compid)
        self._preload_missions()
        self._streams = self._make_streams()
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_MODE": self._on_set_mode,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_position_target_global,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target_local,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
        }
        for name in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                     "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK"):
            self._handlers[name] = self._on_mission
        if options.autostart:
            self.armed = True
            self._set_mode(RoverMode.AUTO)

    # ================================================================ public

    def advance_to(self, now: float) -> list[Out]:
        """Run the world and the streams up to simulated time ``now`` (seconds since boot)."""
        out: list[Out] = []
        streams = self._streams.values()
        while True:
            t_step = (self._steps + 1) * self.dt
            t_stream = min((s.next_due for s in streams if s.interval > 0), default=math.inf)
            t = min(t_step, t_stream)
            if t > now + 1e-9:
                break
            self.now = max(self.now, t)
            if t_step <= t + 1e-12:
                self._steps += 1
                self._step(out)
            for stream in streams:
                if stream.interval > 0 and stream.next_due <= self.now + 1e-9:
                    built = stream.build()
                    out.extend(Out(msg, stream.src) for msg in (built if isinstance(built, list) else [built])
                               if msg is not None)
                    stream.next_due += stream.interval
                    if stream.next_due <= self.now:  # fell behind (rate raised): do not burst
                        stream.next_due = self.now + stream.interval
        self.now = max(self.now, now)
        out.extend(self.missions.poll(self.now))
        return out

    def next_event(self) -> float:
        """The simulated time at which ``advance_to`` next has something to do (a world step or a stream)."""
        t_stream = min((s.next_due for s in self._streams.values() if s.interval > 0), default=math.inf)
        return min((self._steps + 1) * self.dt, t_stream)

    def handle(self, item, now: float, channel: int | None = None) -> list[Out]:
        """One decoded message (or link error) received on ``channel`` at simulated time ``now``."""
        out = self.advance_to(now)
        if isinstance(item, LinkError):
            out.extend(self._on_link_error(item))
            return out
        self.counters.rx_messages += 1
        target = getattr(item, "target_system", None)
        if target is not None and target not in (0, self.sysid):
            self.counters.not_for_us += 1
            return out
        handler = self._handlers.get(item.get_type())
        if handler is None:
            self.counters.ignored += 1
            return out
        out.extend(handler(item, channel))
        return out

    def greeting(self) -> list[Out]:
        """What a new channel gets first: the rover's HEARTBEAT, so clients find the autopilot before the drone."""
        return [Out(self._heartbeat(), (self.sysid, self.compid))]

    @property
    def rover(self) -> RoverState:
        return self._state.rover if self._state is not None and self.phase == "encounter" else self._free

    @property
    def drones(self) -> tuple[DroneState, ...]:
        """Every drone, drone 0 first: the world's in the encounter, waiting before it, landed after it."""
        if self.phase == "encounter" and self._state is not None:
            return self._state.drones
        if self.phase == "post" and self._landed_drones:
            return self._landed_drones
        return drone_msgs.waiting_drones(self.world.drone_configs, self.scenario)

    @property
    def drone(self) -> DroneState:
        return self.drones[0]

    @property
    def parcel_released(self) -> bool:
        return not self.rover.has_parcel

    @property
    def world_state(self) -> WorldState | None:
        return self._state

    def default_speed(self, rtl: bool = False) -> float:
        """Mode::get_speed_default: RTL_SPEED for RTL when set, else WP_SPEED, else CRUISE_SPEED."""
        if rtl and self.params["RTL_SPEED"] > 0:
            return self.params["RTL_SPEED"]
        return self.params["WP_SPEED"] if self.params["WP_SPEED"] > 0 else self.params["CRUISE_SPEED"]

    def waypoint_radius(self) -> float:
        """How near a waypoint counts as reached: WP_RADIUS (a personality names its own parameter)."""
        return self.params["WP_RADIUS"]

    def local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n, e, _ = ned_from_geodetic(Geodetic(lat_deg, lon_deg, self.home.alt_m), self.home)
        return n, e

    # ================================================================ world

    def _step(self, out: list[Out]) -> None:
        if self.phase == "pre" and self.armed and self.mode == RoverMode.AUTO:
            self._start_encounter()
        control = self._control()
        self._release_pending = False
        if self.phase == "encounter":
            step = self.world.step(self._state, control, self.rng, self.dt)
            self._state, self._observation = step.state, step.observation
            self._battery = step.observation.battery_pct
            if step.terminated or step.truncated:
                out.extend(self._end_encounter())
        else:
            rover = self._free
            if control.release_parcel and rover.has_parcel:
                rover = replace(rover, has_parcel=False)
                self._free_parcel = (rover.n, rover.e)
            target, speed = self._free_goal(control)
            self._free = step_rover(rover, target, speed, self.config.rover, self.dt)
        heading = self.rover.heading
        self._yaw_rate = wrap(heading - self._prev_heading) / self.dt
        self._prev_heading = heading
        out.extend(self._navigate())

    def _start_encounter(self) -> None:
        rover = self._free
        scenario = replace(self.scenario, rover=(rover.n, rover.e), rover_heading_rad=rover.heading)
        state, observation = self.world.initial(scenario, self.rng)
        if not rover.has_parcel:
            state = replace(state, rover=replace(state.rover, has_parcel=False), parcel=self._free_parcel)
        self._state, self._observation = state, observation
        self.scenario = scenario
        self.phase = "encounter"
        self.encounter_start = self.now - self.dt  # the world's t = 0 is the start of this step

    def _end_encounter(self) -> list[Out]:
        state = self._state
        rover = state.rover
        self.phase = "post"
        self._free = replace(rover, speed=0.0)
        self._free_parcel = state.parcel
        self._landed_drones = tuple(DroneState(d.n, d.e, 0.0, d.heading, "landed") for d in state.drones)
        # The nearest drone's, as the campaign reports it.
        final = min(math.sqrt((rover.n - d.n) ** 2 + (rover.e - d.e) ** 2 + d.altitude**2) for d in state.drones)
        self.outcome = {
            "outcome": state.outcome,
            "t_s": round(state.t, 6),
            "started_at_s": round(self.encounter_start or 0.0, 6),
            "final_distance_m": round(final, 6),
            "min_distance_m": round(state.min_distance_m, 6),
            "parcel_released": not rover.has_parcel,
            "parcel_taken": state.parcel_taken,
            "mode": self.config.mode,
            "rover": [round(rover.n, 6), round(rover.e, 6)],
            "goal": list(self.scenario.goal),
        }
        self._set_mode(RoverMode.HOLD)
        return [self._statustext(mavlink.MAV_SEVERITY_NOTICE, f"Encounter over: {state.outcome} at {state.t:.1f} s")]

    def _control(self) -> RoverControl:
        release = self._release_pending
        if not self.armed:
            return RoverControl("hold", release_parcel=release)
        if self.mode == RoverMode.AUTO and self._run.target is not None:
            return RoverControl("auto", self._run.target, self.speed, release)
        if self.mode == RoverMode.GUIDED:
            guided = self._guided
            if guided.submode == "wp" and guided.target is not None:
                return RoverControl("guided", guided.target, self.speed, release)
            if guided.submode == "heading":
                if self.now - guided.updated > self.params.get("GUID_TIMEOUT", 3.0):
                    guided.submode = "stop"
                elif guided.speed > 0:
                    rover = self.rover
                    far = (rover.n + 1e4 * math.cos(guided.heading), rover.e + 1e4 * math.sin(guided.heading))
                    return RoverControl("guided", far, guided.speed, release)
        if self.mode == RoverMode.RTL:
            return RoverControl("guided", (0.0, 0.0), self.speed, release)
        return RoverControl("hold", release_parcel=release)

    def _free_goal(self, control: RoverControl) -> tuple[tuple[float, float] | None, float]:
        rover = self.config.rover
        if control.mode == "hold" or control.target is None:
            return None, 0.0
        speed = rover.cruise_speed_mps if control.speed_mps is None else control.speed_mps
        return control.target, min(speed, rover.max_speed_mps)

    # ================================================================ robustness

    def _on_link_error(self, error: LinkError) -> list[Out]:
        counters = self.counters
        if error.kind == "garbage":
            counters.garbage += 1
        elif error.kind == "bad_frame":
            counters.bad_frames += 1
        elif error.kind == "unknown_msg_id":
            counters.unknown_msg_ids += 1
        elif error.kind in SIGNING_REFUSALS:  # unsigned, or badly signed, replayed, stale...: refused
            if error.kind == "unsigned":
                counters.unsigned_rejected += 1
            else:
                counters.bad_signature += 1
            if self.now - self._last_signing_report >= SIGNING_REPORT_S:
                self._last_signing_report = self.now
                return [self._statustext(
                    mavlink.MAV_SEVERITY_WARNING,
                    f"Signing: rejected {counters.unsigned_rejected} unsigned, {counters.bad_signature} bad")]
        return []
