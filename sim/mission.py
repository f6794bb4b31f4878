"""The MAVLink mission protocol (missions, fences, rally points), sans-I/O, ArduPilot-flavoured.

Upload: MISSION_COUNT -> the vehicle requests each item with MISSION_REQUEST_INT
-> MISSION_ITEM_INT ... -> MISSION_ACK. Download: MISSION_REQUEST_LIST ->
MISSION_COUNT -> MISSION_REQUEST_INT / MISSION_ITEM_INT per item. Clear:
MISSION_CLEAR_ALL -> MISSION_ACK. Behaviour follows ArduPilot's
``MissionItemProtocol.cpp``: an item out of sequence is answered with
MAV_MISSION_INVALID_SEQUENCE and the upload goes on; a second uploader is
DENIED; an unanswered request is resent after 1 s; 8 s without an item
cancels the upload (MAV_MISSION_OPERATION_CANCELLED). One difference, on
purpose: uploads are atomic. ArduPilot writes items as they arrive, so an
aborted upload leaves a half-written mission; here the previous list stays
until the last item is in.

Items are stored and echoed back exactly as uploaded (MAVSDK puts its first
waypoint at seq 0, ArduPilot's own tools put home there; see docs/design.md, "Missions and home").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from guardian.mavlink.units import deg_from_degE7, degE7_from_deg, valid_lat_lon
from sim.link import Out, mavlink

MISSION, FENCE, RALLY, ALL = 0, 1, 2, 255
MISSION_TYPES = (MISSION, FENCE, RALLY)
MAX_ITEMS = {MISSION: 700, FENCE: 100, RALLY: 10}  # ArduPilot's usual storage limits
UPLOAD_TIMEOUT_S = 8.0  # MissionItemProtocol upload_timeout_ms
RESEND_S = 1.0  # MissionItemProtocol: re-request an item not received within 1 s

GLOBAL_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
#: Commands whose x/y are a latitude/longitude that must be valid (ArduPilot mavlink_int_to_mission_cmd).
LOCATION_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_RALLY_POINT, mavlink.MAV_CMD_DO_SET_HOME,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
})


@dataclass(frozen=True, slots=True)
class Item:
    """One stored item, in MISSION_ITEM_INT terms (x, y in degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = MISSION

    @property
    def lat_lon_deg(self) -> tuple[float, float]:
        return deg_from_degE7(self.x), deg_from_degE7(self.y)

    @classmethod
    def from_int_msg(cls, m) -> Item:
        return cls(m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z,
                   m.current, m.autocontinue, m.mission_type)

    @classmethod
    def from_float_msg(cls, m) -> Item:
        scale = 1e7 if m.frame in GLOBAL_FRAMES else 1e4  # MISSION_ITEM_INT: degE7, or metres * 1e4
        x = _scaled(m.x, scale)
        y = _scaled(m.y, scale)
        return cls(m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4, x, y, m.z,
                   m.current, m.autocontinue, m.mission_type)

    def int_msg(self, target: tuple[int, int]):
        return mavlink.MAVLink_mission_item_int_message(
            target[0], target[1], self.seq, self.frame, self.command, self.current, self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z, self.mission_type)

    def float_msg(self, target: tuple[int, int]):
        scale = 1e-7 if self.frame in GLOBAL_FRAMES else 1e-4
        return mavlink.MAVLink_mission_item_message(
            target[0], target[1], self.seq, self.frame, self.command, self.current, self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x * scale, self.y * scale, self.z,
            self.mission_type)


def waypoint(seq: int, lat_deg: float, lon_deg: float, alt_m: float = 0.0,
             frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mission_type: int = MISSION,
             command: int = mavlink.MAV_CMD_NAV_WAYPOINT) -> Item:
    return Item(seq, frame, command, x=degE7_from_deg(lat_deg), y=degE7_from_deg(lon_deg), z=alt_m,
                mission_type=mission_type)


def check_item(item: Item) -> int:
    """MAV_MISSION_ACCEPTED, or the MAV_MISSION_RESULT ArduPilot would refuse the item with."""
    values = (item.param1, item.param2, item.param3, item.param4, item.z)
    if item.command in LOCATION_COMMANDS:
        if item.frame not in GLOBAL_FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        lat, lon = item.lat_lon_deg
        if not (math.isfinite(lat) and abs(lat) <= 90.0):
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not valid_lat_lon(lat, lon):
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7
    if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and not math.isfinite(item.param2):
        return mavlink.MAV_MISSION_INVALID_PARAM2
    if any(math.isinf(v) for v in values):
        return mavlink.MAV_MISSION_INVALID
    return mavlink.MAV_MISSION_ACCEPTED


def _scaled(value: float, scale: float) -> int:
    if not math.isfinite(value):
        return 2**31 - 1  # out of range on purpose: check_item refuses it
    return max(-(2**31), min(2**31 - 1, int(round(value * scale))))


@dataclass
class _Upload:
    mission_type: int
    count: int
    peer: tuple[int, int]
    channel: int | None
    items: list[Item]
    last_receive: float
    last_request: float

    @property
    def next_seq(self) -> int:
        return len(self.items)


class MissionProtocol:
    """The vehicle side of the mission protocol for every mission type."""

    def __init__(self, sysid: int = 1, compid: int = 1):
        self.src = (sysid, compid)
        self.lists: dict[int, list[Item]] = {t: [] for t in MISSION_TYPES}
        self.revision: dict[int, int] = {t: 0 for t in MISSION_TYPES}
        self._uploads: dict[int, _Upload] = {}

    def items(self, mission_type: int = MISSION) -> list[Item]:
        return self.lists[mission_type]

    def set_items(self, mission_type: int, items: list[Item]) -> None:
        self.lists[mission_type] = [replace(item, seq=i, mission_type=mission_type) for i, item in enumerate(items)]
        self.revision[mission_type] += 1

    # ------------------------------------------------------------ messages

    def handle(self, msg, now: float, channel: int | None = None) -> list[Out]:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        mission_type = getattr(msg, "mission_type", MISSION)
        if kind == "MISSION_ACK":
            return []  # a ground station's end-of-download acknowledgement
        if mission_type == ALL and kind == "MISSION_CLEAR_ALL":
            if self._uploads:
                return [self._ack(peer, channel, mavlink.MAV_MISSION_ERROR, ALL)]
            for t in MISSION_TYPES:
                self.set_items(t, [])
            return [self._ack(peer, channel, mavlink.MAV_MISSION_ACCEPTED, ALL)]
        if mission_type not in MISSION_TYPES:
            return [self._ack(peer, channel, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if kind == "MISSION_COUNT":
            return self._count(msg.count, mission_type, peer, now, channel)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            item = Item.from_int_msg(msg) if kind == "MISSION_ITEM_INT" else Item.from_float_msg(msg)
            return self._item(item, mission_type, peer, now, channel)
        if kind == "MISSION_REQUEST_LIST":
            if mission_type in self._uploads:
                return [self._ack(peer, channel, mavlink.MAV_MISSION_DENIED, mission_type)]
            count = mavlink.MAVLink_mission_count_message(peer[0], peer[1], len(self.lists[mission_type]), mission_type)
            return [Out(count, self.src, channel)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if mission_type in self._uploads:
                return [self._ack(peer, channel, mavlink.MAV_MISSION_DENIED, mission_type)]
            items = self.lists[mission_type]
            if not 0 <= msg.seq < len(items):
                return [self._ack(peer, channel, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
            item = items[msg.seq]
            reply = item.int_msg(peer) if kind == "MISSION_REQUEST_INT" else item.float_msg(peer)
            return [Out(reply, self.src, channel)]
        if kind == "MISSION_CLEAR_ALL":
            if mission_type in self._uploads:
                return [self._ack(peer, channel, mavlink.MAV_MISSION_ERROR, mission_type)]
            self.set_items(mission_type, [])
            return [self._ack(peer, channel, mavlink.MAV_MISSION_ACCEPTED, mission_type)]
        return []

    def poll(self, now: float) -> list[Out]:
        """Resend an unanswered request after 1 s; give up an upload after 8 s of silence."""
        out: list[Out] = []
        for mission_type, upload in list(self._uploads.items()):
            if now - upload.last_receive > UPLOAD_TIMEOUT_S:
                del self._uploads[mission_type]
                out.append(self._ack(upload.peer, upload.channel, mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type))
            elif now - upload.last_request > RESEND_S:
                out.append(self._request(upload, now))
        return out

    # ------------------------------------------------------------ upload

    def _count(self, count: int, mission_type: int, peer, now: float, channel) -> list[Out]:
        current = self._uploads.get(mission_type)
        if current is not None and current.peer != peer:
            return [self._ack(peer, channel, mavlink.MAV_MISSION_DENIED, mission_type)]
        if count > MAX_ITEMS[mission_type]:
            return [self._ack(peer, channel, mavlink.MAV_MISSION_NO_SPACE, mission_type)]
        if count == 0:
            self._uploads.pop(mission_type, None)
            self.set_items(mission_type, [])
            return [self._ack(peer, channel, mavlink.MAV_MISSION_ACCEPTED, mission_type)]
        upload = _Upload(mission_type, count, peer, channel, [], now, now)
        self._uploads[mission_type] = upload
        return [self._request(upload, now)]

    def _item(self, item: Item, mission_type: int, peer, now: float, channel) -> list[Out]:
        upload = self._uploads.get(mission_type)
        if upload is None:
            return [self._ack(peer, channel, mavlink.MAV_MISSION_ERROR, mission_type)]
        if item.seq != upload.next_seq:
            return [self._ack(peer, channel, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if peer != upload.peer:
            return [self._ack(peer, channel, mavlink.MAV_MISSION_DENIED, mission_type)]
        result = check_item(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            del self._uploads[mission_type]
            return [self._ack(peer, channel, result, mission_type)]
        upload.items.append(replace(item, mission_type=mission_type))
        upload.last_receive = now
        if upload.next_seq < upload.count:
            return [self._request(upload, now)]
        del self._uploads[mission_type]
        self.lists[mission_type] = upload.items
        self.revision[mission_type] += 1
        return [self._ack(peer, channel, mavlink.MAV_MISSION_ACCEPTED, mission_type)]

    def _request(self, upload: _Upload, now: float) -> Out:
        upload.last_request = now
        request = mavlink.MAVLink_mission_request_int_message(
            upload.peer[0], upload.peer[1], upload.next_seq, upload.mission_type)
        return Out(request, self.src, upload.channel)

    def _ack(self, peer, channel, result: int, mission_type: int) -> Out:
        return Out(mavlink.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type), self.src, channel)
