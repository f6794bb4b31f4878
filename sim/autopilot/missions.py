"""The AUTO mission runner: the preloaded delivery mission, its items run in order, MISSION_SET_CURRENT.

A mixin of :class:`sim.autopilot.RoverAutopilot`: it reads and sets the engine's state (mode, speed, the run).
"""

from __future__ import annotations

import math

from guardian.mavlink.units import geodetic_from_ned
from sim.ardupilot_rover import RoverMode
from sim.link import Out, mavlink
from sim.mission import MISSION, RALLY, Item, waypoint
from sim.autopilot.base import SPEED_MIN, GOAL_SNAP_M, _NAV_COMMANDS


class MissionRunner:
    """The AUTO mission: preloaded, run item by item, its current item set and reported."""

    def _preload_missions(self) -> None:
        """The delivery goal as the AUTO mission (ArduPilot layout: home at seq 0) and the hideaway as a rally point."""
        home, goal = self.home, geodetic_from_ned(self.scenario.goal[0], self.scenario.goal[1], 0.0, self.home)
        refuge = geodetic_from_ned(self.scenario.refuge[0], self.scenario.refuge[1], 0.0, self.home)
        self.missions.set_items(MISSION, [
            waypoint(0, home.lat_deg, home.lon_deg, home.alt_m, frame=mavlink.MAV_FRAME_GLOBAL),
            waypoint(1, goal.lat_deg, goal.lon_deg, 0.0),
        ])
        self.missions.set_items(RALLY, [
            waypoint(0, refuge.lat_deg, refuge.lon_deg, 0.0, mission_type=RALLY, command=mavlink.MAV_CMD_NAV_RALLY_POINT),
        ])

    @staticmethod
    def first_item(items: list[Item]) -> int:
        """Where AUTO starts: ArduPilot keeps home in slot 0 (a waypoint in MAV_FRAME_GLOBAL, absolute
        altitude); MAVSDK puts its first real waypoint there (relative altitude). Skip only the former."""
        if items and items[0].command == mavlink.MAV_CMD_NAV_WAYPOINT and items[0].frame in (
                mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            return 1
        return 0

    def mission_present(self) -> bool:
        return len(self.missions.items(MISSION)) > self.first_item(self.missions.items(MISSION))

    def _start_mission(self) -> list[Out]:
        items = self.missions.items(MISSION)
        run = self._run
        if run.revision != self.missions.revision[MISSION] or run.state in (
                mavlink.MISSION_STATE_NOT_STARTED, mavlink.MISSION_STATE_COMPLETE) or run.seq >= len(items):
            run.seq = self.first_item(items)
        run.revision = self.missions.revision[MISSION]
        return self._run_from(run.seq)

    def _run_from(self, seq: int) -> list[Out]:
        """Execute DO items from ``seq`` up to the next NAV item, which becomes the target."""
        items, run, out = self.missions.items(MISSION), self._run, []
        while seq < len(items):
            item = items[seq]
            if item.command in _NAV_COMMANDS:
                run.seq, run.target, run.state = seq, self._nav_point(item), mavlink.MISSION_STATE_ACTIVE
                return out
            if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                run.seq, run.target, run.state = seq, (0.0, 0.0), mavlink.MISSION_STATE_ACTIVE
                return out
            if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and item.param2 >= SPEED_MIN:
                self.speed = item.param2
            elif item.command == mavlink.MAV_CMD_DO_GRIPPER and int(item.param2) == mavlink.GRIPPER_ACTION_RELEASE:
                self._release_pending = True
            seq += 1
        run.seq, run.target, run.state = max(0, len(items) - 1), None, mavlink.MISSION_STATE_COMPLETE
        out.append(self._statustext(mavlink.MAV_SEVERITY_INFO, "Mission Complete"))
        return out

    def _nav_point(self, item: Item) -> tuple[float, float]:
        """A waypoint in local metres. degE7 carries a position to within a centimetre; a waypoint that
        quantises the delivery goal is taken as the goal itself, so that a mission to the goal ends the
        encounter exactly where the campaign's rover ends it (the world judges the goal to 0.2 m)."""
        point = self.local(*item.lat_lon_deg)
        goal = self.scenario.goal
        return goal if math.dist(point, goal) < GOAL_SNAP_M else point

    def _navigate(self) -> list[Out]:
        run = self._run
        if self.mode != RoverMode.AUTO or run.target is None:
            return []
        if run.revision != self.missions.revision[MISSION]:  # a new mission while running: start it over
            run.state = mavlink.MISSION_STATE_NOT_STARTED
            return self._start_mission()
        rover = self.rover
        radius = max(self.waypoint_radius(), self.config.rover.arrive_radius_m)
        if math.hypot(rover.n - run.target[0], rover.e - run.target[1]) > radius:
            return []
        out = [Out(mavlink.MAVLink_mission_item_reached_message(run.seq), (self.sysid, self.compid))]
        out.extend(self._run_from(run.seq + 1))
        return out

    def _set_mission_current(self, seq: float) -> int:
        items = self.missions.items(MISSION)
        if not math.isfinite(seq) or not 0 <= int(seq) < len(items):
            return mavlink.MAV_RESULT_FAILED
        self._run.seq = int(seq)
        self._run.revision = self.missions.revision[MISSION]
        if self.mode == RoverMode.AUTO:
            self._run_from(self._run.seq)
        else:
            self._run.state = mavlink.MISSION_STATE_PAUSED
        return mavlink.MAV_RESULT_ACCEPTED

    def _on_mission_set_current(self, msg, channel) -> list[Out]:
        self._set_mission_current(float(msg.seq))
        return []

    def _on_mission(self, msg, channel) -> list[Out]:
        kind = msg.get_type()
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.mission_type == MISSION and msg.current in (2, 3):
            return self._guided_mission_item(msg, channel)
        return self.missions.handle(msg, self.now, channel)
