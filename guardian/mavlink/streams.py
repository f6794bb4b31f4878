"""Asking the autopilot for the telemetry guardian needs, when it does not arrive by itself; sans-I/O.

An autopilot streams on a port only what it is configured to (ArduPilot: the
SRn_* parameters, often 0 on a companion computer's port; PX4: the port's
MAVLINK mode), and then guardian, seeing no own state, would go degraded and
hold the rover. So guardian watches the rate of each message it needs from the
autopilot. A message arriving at less than half its wanted rate over a window
is asked for with MAV_CMD_SET_MESSAGE_INTERVAL (common.xml; interval in
microseconds). An autopilot that answers UNSUPPORTED (older firmware) gets
REQUEST_DATA_STREAM for the message's stream group instead, if the command
profile knows the groups (``stream_groups``). A message already arriving fast
enough is left alone: its rate belongs to whoever set it. A ground station may
later reset the rates, so the watch goes on, and a message that falls short
again is asked for again, ``attempts`` times at most in a row before guardian
says it gives up on it (and what to check: the profile's ``rates_hint``). One request is in flight at a time; each waits
``ack_timeout_s`` for its COMMAND_ACK.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.mavlink.commands import ACK_NAMES

SHORT_FRACTION = 0.5  # arriving at less than this share of the wanted rate: ask for it
MIN_WINDOW_S = 1.0


@dataclass
class Watched:
    """One message guardian needs: its wanted rate, and what has been seen and asked of it."""

    msg_id: int
    hz: float
    window_s: float
    window_start: float | None = None
    count_at_start: int = 0  # the autopilot's running count of this message when the window opened
    measured_hz: float | None = None
    requests: int = 0  # in a row, since it last arrived fast enough
    asked: int = 0  # requests in all
    answer: str | None = None  # the last request's COMMAND_ACK result, or TIMEOUT
    gave_up: bool = False
    refused: str | None = None  # DENIED / FAILED: the autopilot will not send it this way

    @property
    def name(self) -> str:
        return mavlink.mavlink_map[self.msg_id].msgname


@dataclass
class StreamRequester:
    wanted_hz: dict[int, float]
    target_system: int = 1
    target_component: int = 1
    ack_timeout_s: float = 1.0
    attempts: int = 3
    #: MAV_DATA_STREAM group per message id for firmware without SET_MESSAGE_INTERVAL (the command profile's).
    stream_groups: Mapping[int, int] = field(default_factory=dict)
    rates_hint: str = "check the autopilot's stream rates"  # said on giving up (the command profile's)
    watched: dict[int, Watched] = field(init=False)
    notices: list[str] = field(default_factory=list)
    records: list[dict] = field(default_factory=list)
    _queue: list[int] = field(default_factory=list)
    _inflight: tuple[int, float] | None = None  # (msg_id, sent at)

    def __post_init__(self) -> None:
        # Long enough to see two messages at the wanted rate, so a 1 Hz message is not judged on one gap.
        self.watched = {msg_id: Watched(msg_id, hz, max(MIN_WINDOW_S, 2.0 / hz)) for msg_id, hz in self.wanted_hz.items()}

    def restart(self) -> None:
        """The autopilot rebooted: the intervals it was asked for are gone, so anything short may be asked again."""
        for watched in self.watched.values():
            watched.requests, watched.gave_up, watched.window_start = 0, False, None
        self._queue.clear()
        self._inflight = None

    def poll(self, now: float, arrived: Mapping[int, int]) -> list:
        """Close the windows that are due, queue what falls short, and send or resend the next request.

        ``arrived`` counts, by message id, everything the autopilot has sent so far (the decoder keeps it).
        """
        for watched in self.watched.values():
            if watched.window_start is None:
                watched.window_start, watched.count_at_start = now, arrived.get(watched.msg_id, 0)
            elif now - watched.window_start >= watched.window_s:
                self._judge(watched, now, arrived.get(watched.msg_id, 0))
        out = []
        if self._inflight is not None and now - self._inflight[1] >= self.ack_timeout_s:
            msg_id = self._inflight[0]
            self._inflight = None
            self.watched[msg_id].answer = "TIMEOUT"
            self.records.append({"kind": "stream_request", "message": self.watched[msg_id].name, "ack": "TIMEOUT"})
        if self._inflight is None and self._queue:
            out.append(self._request(self._queue.pop(0), now))
        return out

    def _judge(self, watched: Watched, now: float, count: int) -> None:
        watched.measured_hz = (count - watched.count_at_start) / (now - watched.window_start)
        watched.window_start, watched.count_at_start = now, count
        if watched.measured_hz >= SHORT_FRACTION * watched.hz:
            if watched.requests:
                self.records.append({"kind": "stream_ok", "message": watched.name,
                                     "measured_hz": round(watched.measured_hz, 2)})
            watched.requests, watched.gave_up = 0, False
            return
        if watched.refused or watched.gave_up or watched.msg_id in self._queue:
            return
        if self._inflight is not None and self._inflight[0] == watched.msg_id:
            return
        if watched.requests >= self.attempts:
            watched.gave_up = True
            self.notices.append(f"{watched.name} still at {watched.measured_hz:.1f} Hz after "
                                f"{watched.requests} requests; {self.rates_hint}")
            return
        if watched.requests == 0:
            self.notices.append(f"{watched.name} at {watched.measured_hz:.1f} Hz: asking for {watched.hz:g} Hz")
        self._queue.append(watched.msg_id)

    def _request(self, msg_id: int, now: float):
        watched = self.watched[msg_id]
        watched.requests += 1
        watched.asked += 1
        self._inflight = (msg_id, now)
        self.records.append({"kind": "stream_request", "message": watched.name, "hz": watched.hz,
                             "measured_hz": None if watched.measured_hz is None else round(watched.measured_hz, 2)})
        return mavlink.MAVLink_command_long_message(
            self.target_system, self.target_component, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            float(msg_id), 1e6 / watched.hz, 0, 0, 0, 0, 0)

    def on_ack(self, ack) -> list:
        """COMMAND_ACK for SET_MESSAGE_INTERVAL; returns what to send instead if the autopilot lacks it."""
        if ack.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL or self._inflight is None:
            return []
        if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return []
        watched = self.watched[self._inflight[0]]
        self._inflight = None
        result = watched.answer = ACK_NAMES.get(ack.result, str(ack.result))
        self.records.append({"kind": "stream_request", "message": watched.name, "ack": result})
        if ack.result == mavlink.MAV_RESULT_UNSUPPORTED and watched.msg_id in self.stream_groups:
            # Firmware before SET_MESSAGE_INTERVAL: the old per-group request (no ACK comes for it).
            return [mavlink.MAVLink_request_data_stream_message(
                self.target_system, self.target_component, self.stream_groups[watched.msg_id],
                max(1, round(watched.hz)), 1)]
        if ack.result in (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED):
            watched.refused = result
            self.notices.append(f"autopilot refused to stream {watched.name}: {result}")
        return []

    def take_notices(self) -> list[str]:
        out, self.notices = self.notices, []
        return out

    def take_records(self) -> list[dict]:
        out, self.records = self.records, []
        return out


__all__ = ["StreamRequester", "Watched"]
