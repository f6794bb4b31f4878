"""Where things are: home (the local frame's origin), the delivery goal and the refuges.

Home. Every position guardian handles is north-east-down metres about the
first HOME_POSITION it believes, and that origin stays put for the daemon's
life (ArduPilot Rover moves its home while disarmed, ``Rover::update_home``,
and on DO_SET_HOME; a moving origin would shift the goal and refuges, placed
once, against everything placed later). A forged HOME_POSITION at start-up
used to become that origin, and with it every own position landed far away,
refused by the core. ArduPilot sets home where the vehicle is (at arming, or
at its first fix), so a home is believed only when it lies within
``max_from_home_m`` of the rover's own reported position; a report that comes
before any own position waits for one. Later reports never move the origin:
how far the autopilot's home is from it is reported (``moved_m``), and a report
beyond ``max_from_home_m`` of the origin is refused.

Goal and refuges. Mission and rally items come only from the autopilot,
inside a download guardian started, and are used only once the download has
settled uncontradicted (guardian/mavlink/mission.py); a place
further than ``max_from_home_m`` from home is refused with a reason, and each
change of goal or refuges is reported.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.beliefs.machine import Belief, Transition
from guardian.config import DaemonConfig, LatLon
from guardian.events import MissionGoal, Refuges, Vec2
from guardian.mavlink.mission import MISSION_TYPES, MissionDownloader
from guardian.mavlink.units import Geodetic, geodetic_from_ned, local_from_degE7, ned_from_geodetic

WAYPOINT_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_WAYPOINT})
RALLY_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_RALLY_POINT})

MOVE_REPORT_M = 0.5  # the autopilot's home moved by less than this since the last report: not worth a record
AGREE_M = 1.0  # two home reports this close agree (the autopilot answers guardian's requests with the same)
# A download that got no answer is tried again after this long: on a lossy link (30 % each way) every
# try of one request is lost now and then, and a guardian that gave up would stay without a goal and
# refuges for good. Failures from conflicting answers (a forger racing the autopilot) are not retried.
DOWNLOAD_RETRY_S = 5.0


def horizontal_m(a: Geodetic, b: Geodetic) -> float:
    north, east, _ = ned_from_geodetic(a, b)
    return math.hypot(north, east)


class HomeBelief(Belief):
    NAME = "home"
    INITIAL = "NONE"
    EVENTS = ("home", "fix")
    TABLE = (
        Transition("NONE", "home", "far_from_fix", "NONE", refuse="home_far_from_rover"),
        Transition("NONE", "home", None, "PENDING", "hold_report"),
        Transition("NONE", "fix", None, "NONE", "remember_fix"),
        Transition("PENDING", "home", "far_from_fix", "PENDING", refuse="home_far_from_rover"),
        Transition("PENDING", "home", "confirms_held", "SET", "adopt_report"),
        Transition("PENDING", "home", "agrees_with_held", "PENDING", "count_report"),  # no fix yet to judge by
        Transition("PENDING", "home", None, "PENDING", "hold_report", refuse="home_reports_disagree"),
        Transition("PENDING", "fix", "held_confirmed_near", "SET", "adopt_held"),
        Transition("PENDING", "fix", "near_held", "PENDING", "remember_fix"),
        Transition("PENDING", "fix", None, "NONE", "drop_held", refuse="home_far_from_rover"),
        Transition("SET", "home", "far_from_origin", "SET", refuse="home_far_from_origin"),
        Transition("SET", "home", None, "SET", "note_report"),
        Transition("SET", "fix", None, "SET"),
    )

    def __init__(self, max_from_home_m: float, rejected: Counter[str] | None = None):
        super().__init__(rejected)
        self.max_from_home_m = max_from_home_m
        self.origin: Geodetic | None = None
        self.fix: Geodetic | None = None  # the rover's latest own position while home is unknown
        self.held: Geodetic | None = None  # a home report waiting for a second one, and for a fix
        self.held_reports = 0
        self.moved_m = 0.0  # how far the autopilot's latest home is from the origin
        self._reported_m = 0.0

    # guards
    def far_from_fix(self, place: Geodetic, now: float) -> bool:
        return self.fix is not None and horizontal_m(place, self.fix) > self.max_from_home_m

    def agrees_with_held(self, place: Geodetic, now: float) -> bool:
        return horizontal_m(place, self.held) <= AGREE_M

    def confirms_held(self, place: Geodetic, now: float) -> bool:
        return self.fix is not None and self.agrees_with_held(place, now)

    def near_held(self, place: Geodetic, now: float) -> bool:
        return horizontal_m(self.held, place) <= self.max_from_home_m

    def held_confirmed_near(self, place: Geodetic, now: float) -> bool:
        return self.held_reports >= 2 and self.near_held(place, now)

    def far_from_origin(self, place: Geodetic, now: float) -> bool:
        return horizontal_m(place, self.origin) > self.max_from_home_m

    # actions
    def hold_report(self, place: Geodetic, now: float) -> None:
        self.held, self.held_reports = place, 1

    def count_report(self, place: Geodetic, now: float) -> None:
        self.held_reports += 1

    def adopt_report(self, place: Geodetic, now: float) -> None:
        self.origin = place
        self.report("set", lat=place.lat_deg, lon=place.lon_deg, alt_m=place.alt_m, link_t=now)

    def remember_fix(self, place: Geodetic, now: float) -> None:
        self.fix = place

    def adopt_held(self, place: Geodetic, now: float) -> None:
        self.fix = place
        self.adopt_report(self.held, now)

    def drop_held(self, place: Geodetic, now: float) -> None:
        self.fix, self.held = place, None

    def note_report(self, place: Geodetic, now: float) -> None:
        self.moved_m = horizontal_m(place, self.origin)
        if abs(self.moved_m - self._reported_m) >= MOVE_REPORT_M:
            self._reported_m = self.moved_m
            self.report("moved", from_origin_m=round(self.moved_m, 2), link_t=now)


def within_reach(place: Vec2, max_from_home_m: float) -> bool:
    """Whether a place (north, east about home) is close enough to home to be a goal or a refuge."""
    return math.hypot(place[0], place[1]) <= max_from_home_m


class Places:
    """The mission and rally downloads, and the goal and refuges placed from them about the believed home.

    ``home`` is the home belief (the decoder's); ``handle(event)`` passes a
    MissionGoal or Refuges to the core. Messages to send are returned; notices
    (for STATUSTEXT) and records (for the decision log) wait in their lists for
    the service.
    """

    def __init__(self, daemon: DaemonConfig, home: HomeBelief, autopilot_t: Callable[[], float | None],
                 handle: Callable[[object], None], current: Callable[[], tuple],
                 restore: Callable[[str, object], None], rejected: Counter[str]):
        link = daemon.link
        self.config = daemon
        self.home = home
        self.autopilot_t = autopilot_t
        self.handle = handle
        self.current = current  # () -> (goal, refuges) as the core has them
        self.restore = restore  # (name, value): put the core's goal ("mission") or refuges ("rally") back
        self.before: dict[str, tuple] = {}  # name -> (placed, what was there before), for taking back
        self.rejected = rejected
        self.downloads = {name: MissionDownloader(kind, link.system_id, link.autopilot_component,
                                                  own=(link.system_id, link.component_id), rejected=rejected)
                          for name, kind in MISSION_TYPES.items()}
        self.rally_after_mission = False
        self.retry_at: dict[str, float] = {}  # name -> when a download that got no answer starts again
        self.loaded: dict[str, list] = {}  # downloaded items not yet placed (no home yet)
        self.notices: list[tuple[str, str]] = []  # (text, severity)
        self.records: list[dict] = []

    def start(self, now: float) -> list:
        # One download at a time: the mission first, then the rally points.
        self.rally_after_mission = True
        return self.downloads["mission"].start(now)

    def on_message(self, message, now: float) -> list:
        return self._each(lambda download: download.on_message(message, now), now)

    def poll(self, now: float) -> list:
        return self._each(lambda download: download.poll(now), now) + self._retry(now)

    def _retry(self, now: float) -> list:
        """Start again a download that got no answer, once its wait is over and no other one runs."""
        if any(download.active for download in self.downloads.values()):
            return []
        for name, at in sorted(self.retry_at.items(), key=lambda item: item[1]):
            if now >= at:
                del self.retry_at[name]
                return self.downloads[name].start(now)
        return []

    def _each(self, feed: Callable[[MissionDownloader], list], now: float) -> list:
        out = []
        for name, download in self.downloads.items():
            was_active, was_settled = download.active, download.settled
            out += feed(download)
            out += self._progress(name, was_active, now)
            if download.settled and not was_settled:
                self.loaded[name] = download.items
                self.apply(now)
        return out

    def _progress(self, name: str, was_active: bool, now: float) -> list:
        download = self.downloads[name]
        if download.disturbed:
            self.notices.append((f"{name} download contradicted; taken back, downloading it again", "warning"))
            self._take_back(name, now)
            return download.start(now)
        if not was_active or download.active:
            return []
        if download.failed:
            if download.conflicts >= download.attempts:  # someone else answers: asking again helps no one
                self.notices.append((f"{name} download failed: {download.failed}", "warning"))
                return []
            self.notices.append((f"{name} download failed: {download.failed}; trying again in "
                                 f"{DOWNLOAD_RETRY_S:.0f} s", "warning"))
            self.retry_at[name] = now + DOWNLOAD_RETRY_S
            if name == "mission" and self.rally_after_mission:  # the rally points need not wait for it
                self.rally_after_mission = False
                return self.downloads["rally"].start(now)
            return []
        if name == "mission" and self.rally_after_mission:
            self.rally_after_mission = False
            return self.downloads["rally"].start(now)
        return []

    def _take_back(self, name: str, now: float) -> None:
        """Undo what a contradicted download placed: the goal or refuges go back to what they were before it."""
        before = self.before.pop(name, None)
        if before is None:
            return
        self.restore(name, before[1])
        self.records.append({"kind": "mission" if name == "mission" else "refuges", "link_t": now,
                             "taken_back": True})

    def apply(self, now: float) -> None:
        """Goal and refuges from the downloaded items; they need home to be placed, so wait for it."""
        if self.home.origin is None:
            return
        if "mission" in self.loaded:
            self._goal(self.loaded.pop("mission"), now)
        if "rally" in self.loaded:
            self._refuges(self.loaded.pop("rally"), now)

    def _goal(self, items: list, now: float) -> None:
        override = self.config.goal
        waypoints = [self.from_item(i) for i in items if i.command in WAYPOINT_COMMANDS]
        goal = self.from_latlon(override) if override is not None else next(
            (w for w in reversed(waypoints) if w is not None), None)
        if goal is None:
            self.notices.append(("no delivery goal: the mission has no waypoint", "warning"))
            return
        if not self._near_home(goal, "goal"):
            return
        previous = self.current()[0]
        self.before["mission"] = (goal, previous)
        if previous is not None and previous != goal:
            self.notices.append((f"delivery goal moved to {goal[0]:.1f} m N, {goal[1]:.1f} m E of home", "warning"))
        t = self.autopilot_t() or 0.0
        self.handle(MissionGoal(t, goal))
        self.records.append({"kind": "mission", "link_t": now, "goal": list(goal)})

    def _refuges(self, items: list, now: float) -> None:
        override = self.config.refuges
        if override is not None:
            places = [self.from_latlon(p) for p in override]
        else:
            places = [self.from_item(i) for i in items if i.command in RALLY_COMMANDS]
        refuges = tuple(p for p in places if p is not None and self._near_home(p, "refuge"))
        previous = self.current()[1]
        self.before["rally"] = (refuges, previous)
        if previous and previous != refuges:
            self.notices.append((f"refuges changed: {len(refuges)} rally point(s)", "warning"))
        t = self.autopilot_t() or 0.0
        self.handle(Refuges(t, refuges))
        self.records.append({"kind": "refuges", "link_t": now, "refuges": [list(r) for r in refuges]})

    def _near_home(self, place: Vec2, what: str) -> bool:
        """A goal or refuge further from home than daemon.beliefs.max_from_home_m is refused and said."""
        limit = self.config.beliefs.max_from_home_m
        if within_reach(place, limit):
            return True
        self.rejected[f"{what}_far_from_home"] += 1
        self.notices.append((f"{what} {math.hypot(*place):.0f} m from home refused (over {limit:g} m)", "warning"))
        return False

    def from_item(self, item) -> Vec2 | None:
        origin = self.home.origin
        local = None if origin is None else local_from_degE7(item.x, item.y, None, origin)
        return None if local is None else local[:2]

    def from_latlon(self, place: LatLon) -> Vec2 | None:
        origin = self.home.origin
        if origin is None:
            return None
        north, east, _ = ned_from_geodetic(Geodetic(place.lat, place.lon, origin.alt_m), origin)
        return (north, east)

    def to_global(self, target: Vec2) -> Geodetic | None:
        origin = self.home.origin
        return None if origin is None else geodetic_from_ned(target[0], target[1], 0.0, origin)

    def take_notices(self) -> list[tuple[str, str]]:
        out, self.notices = self.notices, []
        return out

    def take_records(self) -> list[dict]:
        out, self.records = self.records, []
        return out


__all__ = ["HomeBelief", "Places", "horizontal_m", "within_reach"]
