"""Intents to ArduPilot Rover commands, sans-I/O: ordered, acknowledged, retried, and polite.

- flee / protean / refuge (GoTo): DO_SET_MODE GUIDED, then
  SET_POSITION_TARGET_GLOBAL_INT with the position-only type mask, then
  DO_CHANGE_SPEED (entering GUIDED resets the speed, and Rover takes a speed
  only once GUIDED has a destination); later GoTos send only what changed.
- thanatosis (Hold): DO_SET_MODE HOLD. autotomy (ReleaseParcel): DO_GRIPPER release.
- the task (ResumeTask): DO_SET_MODE back to the mode taken over from, but only
  while the guardian still owns the mode; if a person changed it meanwhile the
  guardian leaves it alone and says so.
Every COMMAND_LONG waits for its COMMAND_ACK: resent every ``ack_timeout_s``
with the confirmation field counting up (the MAVLink command protocol), and
after ``ack_attempts`` sends it is reported as TIMEOUT. A refused or unanswered
mode change drops the steps that depended on it and falls back as configured.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import GoTo, Hold, Intent, ReleaseParcel, ResumeTask, Vec2
from guardian.mavlink.ardupilot import POSITION_ONLY, RoverMode
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.units import Geodetic, degE7_from_deg

ACK_NAMES = {
    mavlink.MAV_RESULT_ACCEPTED: "ACCEPTED",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
    mavlink.MAV_RESULT_DENIED: "DENIED",
    mavlink.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED",
    mavlink.MAV_RESULT_FAILED: "FAILED",
    mavlink.MAV_RESULT_IN_PROGRESS: "IN_PROGRESS",
}
GRIPPER_RELEASE = 0  # GRIPPER_ACTIONS.GRIPPER_ACTION_RELEASE
#: What ArduPilot's Rover firmware reports itself as: a rover, or a boat (FRAME_CLASS 2); same modes.
ROVER_TYPES = frozenset({mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SURFACE_BOAT})
GROUND_SPEED = 1  # DO_CHANGE_SPEED param1: speed type


@dataclass
class CommandRecord:
    """One command as the logs and the demo summary show it."""

    command: str
    sent_t: float
    core_t: float | None
    attempts: int = 0
    ack: str | None = None  # ACCEPTED, DENIED, ..., TIMEOUT; None while waiting or for messages with no ACK
    ack_t: float | None = None


@dataclass
class Step:
    """One thing to send: a COMMAND_LONG that waits for its ACK, or a message that has none."""

    label: str
    build: Callable[[int], object]  # confirmation -> message
    command_id: int | None = None  # MAV_CMD; None: fire and forget
    mode: int | None = None  # for DO_SET_MODE: the mode it asks for
    group: int = 0  # steps queued by one intent; a failed mode change drops the rest of its group
    record: CommandRecord | None = None
    sent_at: float | None = None


@dataclass(frozen=True)
class CommandingConfig:
    target_system: int = 1
    target_component: int = 1
    ack_timeout_s: float = 0.5
    ack_attempts: int = 4
    on_failure: Literal["hold", "report"] = "hold"


@dataclass
class RoverCommander:
    config: CommandingConfig
    to_global: Callable[[Vec2], Geodetic | None]
    autopilot_mode: int | None = None
    saved_mode: int | None = None  # the mode taken over from
    owned_mode: int | None = None  # the mode the guardian set and still owns
    overridden: bool = False  # someone else changed the mode while the guardian owned it
    speed_set: float | None = None
    target_set: Vec2 | None = None
    queue: deque[Step] = field(default_factory=deque)
    inflight: Step | None = None
    outgoing: list = field(default_factory=list)
    records: list[CommandRecord] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)
    resolved: list[CommandRecord] = field(default_factory=list)  # ACKed or timed out since last taken
    _group: int = 0

    # ----------------------------------------------------------- intents

    def apply(self, intents: list[Intent], core_t: float, now: float) -> None:
        for intent in intents:
            self._group += 1
            if isinstance(intent, ReleaseParcel):
                self._queue(self._gripper_release(), core_t, now)
            elif self.overridden and not isinstance(intent, ResumeTask):
                continue  # a person has the rover; stay out of the way until the threat clears
            elif isinstance(intent, GoTo):
                self._goto(intent, core_t, now)
            elif isinstance(intent, Hold):
                self._take_over()
                self._queue(self._set_mode(RoverMode.HOLD), core_t, now)
            elif isinstance(intent, ResumeTask):
                self._hand_back(core_t, now)
        self._pump(now)

    def hold_now(self, core_t: float | None, now: float, reason: str) -> None:
        """Degraded service: stop the rover whatever else was queued."""
        self.queue.clear()
        self.notices.append(f"holding the rover: {reason}")
        self._group += 1
        self._take_over()
        self._queue(self._set_mode(RoverMode.HOLD), core_t, now)
        self._pump(now)

    def _goto(self, intent: GoTo, core_t: float, now: float) -> None:
        if self._mode_after_queue() != RoverMode.GUIDED:
            self._take_over()
            self._queue(self._set_mode(RoverMode.GUIDED), core_t, now)
            self.speed_set = self.target_set = None  # ArduPilot resets the speed on entering GUIDED
        # Target first: Rover's GUIDED has no speed control until it has a destination (its Stop
        # submode refuses DO_CHANGE_SPEED), so the speed follows the target.
        if intent.target != self.target_set:
            step = self._position_target(intent.target)
            if step is None:
                self.notices.append("no home position yet: cannot send a GUIDED target")
                return
            self._queue(step, core_t, now)
            self.target_set = intent.target
        if intent.speed_mps != self.speed_set:
            self._queue(self._change_speed(intent.speed_mps), core_t, now)
            self.speed_set = intent.speed_mps

    def _take_over(self) -> None:
        if self.saved_mode is None and self.autopilot_mode is not None:
            self.saved_mode = self.autopilot_mode

    def _hand_back(self, core_t: float, now: float) -> None:
        if self.saved_mode is None:
            return
        if self.overridden:
            self.notices.append("threat cleared; mode was changed by someone else, leaving it as it is")
        else:
            self._queue(self._set_mode(self.saved_mode), core_t, now)
        self.saved_mode = None
        self.overridden = False
        self.speed_set = self.target_set = None

    def _pending(self) -> list[Step]:
        """The step waiting for its ACK, then the queued ones, in sending order."""
        return ([self.inflight] if self.inflight is not None else []) + list(self.queue)

    def _mode_after_queue(self) -> int | None:
        for step in reversed(self._pending()):
            if step.mode is not None:
                return step.mode
        return self.owned_mode

    # ------------------------------------------------------ from the link

    def on_status(self, status: AutopilotStatus, now: float) -> None:
        self.autopilot_mode = status.mode
        changing = any(step.mode is not None for step in self._pending())
        if self.owned_mode is not None and status.mode != self.owned_mode and not changing:
            self.overridden = True
            self.owned_mode = None
            self.queue.clear()
            self.notices.append(f"mode changed to {mode_name(status.mode)} by someone else; guardian stands back")

    def on_ack(self, ack, now: float) -> None:
        step = self.inflight
        if step is None or step.command_id != ack.command:
            return
        if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return
        self._resolve(step, ACK_NAMES.get(ack.result, str(ack.result)), now)
        if ack.result == mavlink.MAV_RESULT_ACCEPTED:
            if step.mode is not None:
                self.owned_mode = step.mode if self.saved_mode is not None else None
        else:
            self._failed(step, now)
        self._pump(now)

    def poll(self, now: float) -> None:
        step = self.inflight
        if step is not None and now - step.sent_at >= self.config.ack_timeout_s - 1e-9:
            if step.record.attempts >= self.config.ack_attempts:
                self._resolve(step, "TIMEOUT", now)
                self._failed(step, now)
            else:
                self._send(step, now)
        self._pump(now)

    def _resolve(self, step: Step, ack: str, now: float) -> None:
        step.record.ack = ack
        step.record.ack_t = now
        self.inflight = None
        self.resolved.append(step.record)

    def take_resolved(self) -> list[CommandRecord]:
        out, self.resolved = self.resolved, []
        return out

    def _failed(self, step: Step, now: float) -> None:
        self.notices.append(f"{step.label}: {step.record.ack}")
        if step.mode is None:
            return
        # What depended on this mode change cannot work: drop it, then fall back.
        self.queue = deque(s for s in self.queue if s.group != step.group)
        self.speed_set = self.target_set = None
        if self.config.on_failure == "hold" and step.mode != RoverMode.HOLD:
            self._group += 1
            self.notices.append("falling back to HOLD")
            self._queue(self._set_mode(RoverMode.HOLD), step.record.core_t, now)

    # ------------------------------------------------------------ sending

    def _queue(self, step: Step, core_t: float | None, now: float) -> None:
        step.group = self._group
        step.record = CommandRecord(step.label, now, core_t)
        self.records.append(step.record)
        self.queue.append(step)

    def _pump(self, now: float) -> None:
        while self.inflight is None and self.queue:
            step = self.queue.popleft()
            self._send(step, now)
            if step.command_id is not None:
                self.inflight = step

    def _send(self, step: Step, now: float) -> None:
        self.outgoing.append(step.build(step.record.attempts))
        step.record.attempts += 1
        step.sent_at = now

    def take_outgoing(self) -> list:
        out, self.outgoing = self.outgoing, []
        return out

    # ------------------------------------------------------------- builders

    def _command(self, label: str, command: int, *params: float, mode: int | None = None) -> Step:
        padded = (list(params) + [0.0] * 7)[:7]
        cfg = self.config

        def build(confirmation: int):
            return mavlink.MAVLink_command_long_message(
                cfg.target_system, cfg.target_component, command, min(confirmation, 255), *padded
            )

        return Step(label, build, command_id=command, mode=mode)

    def _set_mode(self, mode: int) -> Step:
        return self._command(f"DO_SET_MODE {mode_name(mode)}", mavlink.MAV_CMD_DO_SET_MODE,
                             mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(mode), mode=int(mode))

    def _change_speed(self, speed: float) -> Step:
        return self._command(f"DO_CHANGE_SPEED {speed:g}", mavlink.MAV_CMD_DO_CHANGE_SPEED, GROUND_SPEED, speed, -1.0)

    def _gripper_release(self) -> Step:
        return self._command("DO_GRIPPER release", mavlink.MAV_CMD_DO_GRIPPER, 1.0, GRIPPER_RELEASE)

    def _position_target(self, target: Vec2) -> Step | None:
        place = self.to_global(target)
        if place is None:
            return None
        cfg = self.config

        def build(_confirmation: int):
            return mavlink.MAVLink_set_position_target_global_int_message(
                0, cfg.target_system, cfg.target_component, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY,
                degE7_from_deg(place.lat_deg), degE7_from_deg(place.lon_deg), 0.0, 0, 0, 0, 0, 0, 0, 0, 0,
            )

        return Step(f"SET_POSITION_TARGET {target[0]:.2f},{target[1]:.2f}", build)


def unsupported_autopilot(status: AutopilotStatus) -> str | None:
    """The autopilot's name if this commander's ArduPilot Rover mode numbers would be wrong for it, else None.

    Mode numbers mean different things on other firmware: 4 is HOLD on Rover
    but GUIDED on ArduCopter, and PX4 packs a main and a sub mode into
    custom_mode. Commanding those with Rover's numbers would be unsafe.
    """
    if status.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and status.vehicle_type in ROVER_TYPES:
        return None
    autopilot = _enum_name("MAV_AUTOPILOT", status.autopilot)
    vehicle = _enum_name("MAV_TYPE", status.vehicle_type)
    return f"{autopilot} {vehicle}"


FIRMWARE_NAMES = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", mavlink.MAV_AUTOPILOT_PX4: "PX4"}


def _enum_name(enum: str, value: int) -> str:
    if enum == "MAV_AUTOPILOT" and value in FIRMWARE_NAMES:
        return FIRMWARE_NAMES[value]
    entry = mavlink.enums[enum].get(value)
    return entry.name.removeprefix(f"{enum}_") if entry is not None else f"{enum} {value}"


def mode_name(mode: int | None) -> str:
    try:
        return RoverMode(mode).name
    except ValueError:
        return f"mode {mode}"
