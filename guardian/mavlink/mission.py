"""Mission download (the MAVLink mission protocol, client side), sans-I/O.

MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) ->
MISSION_ITEM_INT(seq) ... -> MISSION_ACK. A request unanswered for
``timeout_s`` is resent, ``attempts`` times at most; then the download fails
and says why. One downloader per mission type (plan, rally).

Only answers inside the transaction are taken: the service passes only the
autopilot's own messages, and with ``own`` set (guardian's system and
component) each must be addressed to guardian, as ArduPilot addresses them
to the requester (``GCS_MAVLINK::handle_mission_request_list``, and the item
sends of ``MissionItemProtocol``). A MISSION_COUNT is taken only while one is
awaited, an item only for the sequence number asked for. The autopilot
answers each request once, so two different answers to one request mean
someone else is answering too (a forger racing the autopilot, or crossed
traffic): the download starts again (``conflicts``; after ``attempts`` it fails)
and says so. That holds for ``settle_s`` after a download completed as well, so
a forged last item that won the race is found out by the real one arriving
after it (``disturbed``): the service then takes back what it placed from it
and downloads again. A download is ``settled`` (its items may be used) when it
completes; once someone has contradicted the autopilot (``wary``), only after
``settle_s`` uncontradicted, so a forger answering every request first denies
guardian a mission but never gives it one.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MISSION_TYPES = {"mission": mavlink.MAV_MISSION_TYPE_MISSION, "rally": mavlink.MAV_MISSION_TYPE_RALLY}
#: The fields of MISSION_ITEM_INT that say what and where an item is (two answers differ if any does).
ITEM_FIELDS = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z")


def _item_key(message) -> tuple:
    return tuple(getattr(message, name) for name in ITEM_FIELDS)


@dataclass
class MissionDownloader:
    mission_type: int
    target_system: int = 1
    target_component: int = 1
    timeout_s: float = 1.0
    attempts: int = 3
    settle_s: float = 0.5  # after completing, contradicted within this long: taken back, downloaded again
    own: tuple[int, int] | None = None  # (system, component) answers must be addressed to; None: any
    rejected: Counter[str] = field(default_factory=Counter)
    items: list = field(default_factory=list)
    count: int | None = None
    done: bool = False
    failed: str | None = None
    disturbed: str | None = None  # a conflicting answer after the download completed: download again
    settled: bool = False  # its items may be used: done (and, once wary, uncontradicted for settle_s)
    wary: bool = False  # someone else has answered for the autopilot: settle only after settle_s
    conflicts: int = 0
    _request: object | None = None
    _sent_at: float = 0.0
    _tries: int = 0
    _done_at: float | None = None

    def start(self, now: float) -> list:
        self.items, self.count, self.done, self.failed, self.disturbed = [], None, False, None, None
        self.settled = False
        self._done_at = None
        return self._ask(mavlink.MAVLink_mission_request_list_message(self.target_system, self.target_component,
                                                                      self.mission_type), now)

    @property
    def active(self) -> bool:
        return self._request is not None

    def _listening(self, now: float) -> bool:
        return self.active or (self._done_at is not None and now - self._done_at < self.settle_s)

    def on_message(self, message, now: float) -> list:
        if not self._listening(now) or getattr(message, "mission_type", 0) != self.mission_type:
            return []
        if self.own is not None and (message.target_system, message.target_component) != self.own:
            self.rejected["mission_message_for_another_system"] += 1
            return []
        kind = message.get_type()
        if kind == "MISSION_COUNT":
            if self.count is None and self.active:
                self.count = message.count
                return self._next(now)
            if message.count != self.count:
                return self._conflict("mission_count_conflict", now)
            return []  # the same answer again (a resent request crossed it)
        if kind == "MISSION_ITEM_INT" and self.count is not None:
            if message.seq < len(self.items):
                if _item_key(message) != _item_key(self.items[message.seq]):
                    return self._conflict("mission_item_conflict", now)
                return []  # a duplicate: the pending request stands and will be resent
            if message.seq == len(self.items) and self.active:
                self.items.append(message)
                return self._next(now)
            self.rejected["mission_item_out_of_order"] += 1
            return []
        if kind == "MISSION_ACK" and message.type != mavlink.MAV_MISSION_ACCEPTED and self.active:
            self._request = None
            self.failed = f"autopilot refused the download (MISSION_ACK type {message.type})"
        return []

    def _conflict(self, reason: str, now: float) -> list:
        self.rejected[reason] += 1
        self.conflicts += 1
        self.wary = True
        if self.conflicts >= self.attempts:
            self._request, self._done_at = None, None
            self.failed = f"conflicting answers {self.conflicts} times (someone else answers for the autopilot)"
            return []
        if self.done:
            self.disturbed = f"a conflicting answer after the download ({reason})"
            self._done_at = None
            return []
        return self.start(now)

    def _next(self, now: float) -> list:
        if len(self.items) < self.count:
            return self._ask(mavlink.MAVLink_mission_request_int_message(
                self.target_system, self.target_component, len(self.items), self.mission_type), now)
        self._request = None
        self.done = True
        self._done_at = now
        self.settled = not self.wary
        return [mavlink.MAVLink_mission_ack_message(self.target_system, self.target_component,
                                                    mavlink.MAV_MISSION_ACCEPTED, self.mission_type)]

    def _ask(self, request, now: float) -> list:
        self._request, self._sent_at, self._tries = request, now, 1
        return [request]

    def poll(self, now: float) -> list:
        if self._done_at is not None and now - self._done_at >= self.settle_s:
            self._done_at, self.settled = None, True  # no one contradicted it
        if not self.active or now - self._sent_at < self.timeout_s:
            return []
        if self._tries >= self.attempts:
            self.failed = f"no answer to {self._request.get_type()} after {self._tries} tries"
            self._request = None
            return []
        self._tries += 1
        self._sent_at = now
        return [self._request]
