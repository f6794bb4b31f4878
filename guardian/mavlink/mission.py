"""Mission download (the MAVLink mission protocol, client side), sans-I/O.

MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) ->
MISSION_ITEM_INT(seq) ... -> MISSION_ACK. A request unanswered for
``timeout_s`` is resent, ``attempts`` times at most; then the download fails
and says why. One downloader per mission type (plan, rally).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MISSION_TYPES = {"mission": mavlink.MAV_MISSION_TYPE_MISSION, "rally": mavlink.MAV_MISSION_TYPE_RALLY}


@dataclass
class MissionDownloader:
    mission_type: int
    target_system: int = 1
    target_component: int = 1
    timeout_s: float = 1.0
    attempts: int = 3
    items: list = field(default_factory=list)
    count: int | None = None
    done: bool = False
    failed: str | None = None
    _request: object | None = None
    _sent_at: float = 0.0
    _tries: int = 0

    def start(self, now: float) -> list:
        self.items, self.count, self.done, self.failed = [], None, False, None
        return self._ask(mavlink.MAVLink_mission_request_list_message(self.target_system, self.target_component,
                                                                      self.mission_type), now)

    @property
    def active(self) -> bool:
        return self._request is not None

    def on_message(self, message, now: float) -> list:
        if not self.active or getattr(message, "mission_type", 0) != self.mission_type:
            return []
        kind = message.get_type()
        if kind == "MISSION_COUNT":
            self.count = message.count
            return self._next(now)
        if kind == "MISSION_ITEM_INT" and self.count is not None and message.seq == len(self.items):
            self.items.append(message)
            return self._next(now)
        if kind == "MISSION_ACK" and message.type != mavlink.MAV_MISSION_ACCEPTED:
            self._request = None
            self.failed = f"autopilot refused the download (MISSION_ACK type {message.type})"
        return []  # an item out of order or a duplicate: the pending request stands and will be resent

    def _next(self, now: float) -> list:
        if len(self.items) < self.count:
            return self._ask(mavlink.MAVLink_mission_request_int_message(
                self.target_system, self.target_component, len(self.items), self.mission_type), now)
        self._request = None
        self.done = True
        return [mavlink.MAVLink_mission_ack_message(self.target_system, self.target_component,
                                                    mavlink.MAV_MISSION_ACCEPTED, self.mission_type)]

    def _ask(self, request, now: float) -> list:
        self._request, self._sent_at, self._tries = request, now, 1
        return [request]

    def poll(self, now: float) -> list:
        if not self.active or now - self._sent_at < self.timeout_s:
            return []
        if self._tries >= self.attempts:
            self.failed = f"no answer to {self._request.get_type()} after {self._tries} tries"
            self._request = None
            return []
        self._tries += 1
        self._sent_at = now
        return [self._request]
