"""Intents to autopilot commands, sans-I/O: ordered, acknowledged, confirmed, retried, and polite.

The firmware-neutral half: how a firmware drives to a target, holds and changes
mode is its command profile's (``guardian/mavlink/profiles/``, a subclass
filling in ``_goto``, ``_hold``, ``_set_mode``, ``mode_name``). Shared: the
hand-back (ResumeTask) to the mode *believed* at take-over, only while guardian
still owns the mode (a person's change is left alone and said), and DO_GRIPPER.
What one command is (its step, record, settings, whose ACK counts) is
``guardian/mavlink/commands.py``'s.

Every COMMAND_LONG / COMMAND_INT waits for its COMMAND_ACK: resent with the
confirmation field counting up (the MAVLink command protocol), and after
``ack_attempts`` sends it is reported as TIMEOUT. How long each send waits is
RFC 6298's retransmission timeout (:class:`RetransmitTimer`), measured on the
link's own round trips: ``ack_timeout_s`` before any is measured and at most,
``ack_timeout_min_s`` at least, doubled on each of the command's timeouts. The
last send always waits the whole ``ack_timeout_s``: a command is given up only
once its last send has gone unanswered as long as before, and never later than
before. Only an ACK for the command in flight counts; the service drops ACKs
addressed to another system or component first (:func:`ack_addressed_to`, as
MAVSDK's ``MavlinkCommandSender::receive_command_ack``). Any result but
ACCEPTED (and IN_PROGRESS, which waits) is a refusal: TEMPORARILY_REJECTED too.

An ACK is a claim, and anyone can forge one, so a mode change is settled by
the autopilot's HEARTBEATs (the mode belief, fed in through ``on_status``):
acknowledged but not shown within ``mode_evidence_s`` is reported and tried
again; refused or unanswered but shown is taken as done; refused and not shown
drops the steps that depended on it and falls back as configured. While the
mode belief weighs a change nobody asked for (``mode_unsettled_since``), the
hand-back waits, for at most ``mode_hold_s``: a person may be taking over.

A target is confirmed by the autopilot's POSITION_TARGET_GLOBAL_INT (the
destination its mode is driving to) while the profile's ``DRIVE_MODE`` is
shown: a target not echoed in time is sent again, ``ack_attempts`` times (the
wait as for an ACK, on its own timer measured from a send to its echo:
``target_confirm_s`` before any echo and at most; the echo comes in a stream,
at 2 Hz from Rover, so the measured wait keeps the stream's period and more);
after that the behaviour is reported and sent afresh (``retry``: the service
resets the core's navigation), never silently lost. A speed the autopilot
refused before the target arrived is sent again once the target is confirmed.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.events import GoTo, Hold, Intent, ReleaseParcel, ResumeTask, Vec2
from guardian.mavlink.codec import AutopilotStatus
from guardian.mavlink.commands import (ACK_NAMES, CommandingConfig, CommandRecord, ModeRequest, RetransmitTimer, Step,
                                       ack_addressed_to, command_long)
from guardian.mavlink.units import Geodetic

GRIPPER_RELEASE = 0  # GRIPPER_ACTIONS.GRIPPER_ACTION_RELEASE
TARGET_MATCH_DEGE7 = 2  # an echo of the int32 degE7 sent, allowing for rounding in the autopilot (~2 cm)

@dataclass
class Commander:
    """The firmware-neutral commander; a command profile's subclass says how its firmware is commanded.

    Used as it is, it is the commander of an autopilot no profile fits yet: the
    service never hands it an intent (it is not ``commanding`` then).
    """

    #: The mode that stops the rover where it is (the degraded fallback and on_failure "hold").
    HOLD_MODE: ClassVar[int | None] = None
    #: The mode in which the rover drives to guardian's targets (their feedback is judged only in it).
    DRIVE_MODE: ClassVar[int | None] = None
    #: What to set when no POSITION_TARGET_GLOBAL_INT ever comes, for the notice.
    FEEDBACK_HINT: ClassVar[str] = ""

    config: CommandingConfig
    to_global: Callable[[Vec2], Geodetic | None]
    rejected: Counter[str] = field(default_factory=Counter)
    autopilot_mode: int | None = None  # as the mode belief has it
    saved_mode: int | None = None  # the mode taken over from
    handed_back_to: int | None = None  # the mode last handed back to, until the heartbeats show it
    owned_mode: int | None = None  # the mode the guardian set and still owns
    overridden: bool = False  # someone else changed the mode while the guardian owned it
    speed_set: float | None = None
    target_set: Vec2 | None = None
    queue: deque[Step] = field(default_factory=deque)
    inflight: Step | None = None
    mode_request: ModeRequest | None = None
    target_pending: Step | None = None  # the last target, until the autopilot's feedback shows it
    speed_after_target: float | None = None  # a speed refused before the target arrived
    feedback_seen: bool = False  # the autopilot has sent POSITION_TARGET_GLOBAL_INT at least once
    mode_unsettled_since: float | None = None  # the mode belief weighs a change nobody asked for
    retry: str | None = None  # why the service should send the current behaviour afresh
    outgoing: list = field(default_factory=list)
    records: list[CommandRecord] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)
    resolved: list[CommandRecord] = field(default_factory=list)  # ACKed or timed out since last taken
    _group: int = 0
    _not_applied: int = 0  # acknowledged mode changes in a row the heartbeats never showed
    _said: set[str] = field(default_factory=set)
    # RFC 6298 retransmission timers: one for COMMAND_ACKs, one for targets' echoes (a 2 Hz stream's round trip).
    ack_timer: RetransmitTimer = field(init=False)
    confirm_timer: RetransmitTimer = field(init=False)

    def __post_init__(self) -> None:
        config = self.config
        self.ack_timer = RetransmitTimer(config.ack_timeout_s, min(config.ack_timeout_min_s, config.ack_timeout_s))
        self.confirm_timer = RetransmitTimer(config.target_confirm_s,
                                             min(config.ack_timeout_min_s, config.target_confirm_s))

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
                self._hold(core_t, now)
            elif isinstance(intent, ResumeTask):
                self._hand_back(core_t, now)
        self._pump(now)

    def hold_now(self, core_t: float | None, now: float, reason: str) -> None:
        """Degraded service: stop the rover whatever else was queued or awaited."""
        self.queue.clear()
        self.mode_request = None
        self.target_pending = None
        self.notices.append(f"holding the rover: {reason}")
        self._group += 1
        self._take_over()
        self._hold(core_t, now)
        self._pump(now)

    # What the profile fills in: how its firmware drives to a target, holds, and changes mode.

    def _goto(self, intent: GoTo, core_t: float, now: float) -> None:
        raise NotImplementedError("no command profile")

    def _hold(self, core_t: float | None, now: float) -> None:
        """Queue what stops the rover where it is (thanatosis, the degraded service)."""
        raise NotImplementedError("no command profile")

    def _set_mode(self, mode: int) -> Step:
        raise NotImplementedError("no command profile")

    def _change_speed(self, speed: float) -> Step:
        raise NotImplementedError("no command profile")

    def _released(self) -> None:
        """Guardian no longer drives the rover in its drive mode (a hand-back, a refusal, a person's change):
        a profile stops whatever it streams to keep that mode (PX4's Offboard setpoints)."""

    def _hand_back_steps(self, mode: int) -> list[Step]:
        """What hands the rover back to ``mode``, the mode taken over from."""
        return [self._set_mode(mode)]

    def mode_name(self, mode: int | None) -> str:
        return f"mode {mode}"

    def _take_over(self) -> None:
        if self.saved_mode is None:
            if self.handed_back_to is not None and self.autopilot_mode != self.handed_back_to:
                # Taken over again before the heartbeats showed the hand-back (a lossy link: a degraded
                # HOLD, a hand-back, another HOLD within a second or two): the rover was going back to
                # that mode, so that is the one to hand back, not the HOLD guardian itself left behind.
                self.saved_mode = self.handed_back_to
            elif self.autopilot_mode is not None:
                self.saved_mode = self.autopilot_mode
        self.handed_back_to = None

    def _hand_back(self, core_t: float, now: float) -> None:
        if self.saved_mode is None:
            return
        self._released()
        if self.overridden:
            self.notices.append("threat cleared; mode was changed by someone else, leaving it as it is")
        elif self.saved_mode == self._mode_after_queue():
            # Taken over from the mode guardian itself holds (a degraded HOLD of a rover parked in HOLD):
            # nothing to hand back, and sending it would undo a start a person made since, before the
            # heartbeats showed it (the link campaign's operator starting the rover as guardian recovers).
            # Guardian no longer owns the mode, so that start is no one overriding it either.
            self.owned_mode = None
        else:
            for step in self._hand_back_steps(self.saved_mode):
                step.urgent = False
                self._queue(step, core_t, now)
            self.handed_back_to = self.saved_mode
        self.saved_mode = None
        self.overridden = False
        self.speed_set = self.target_set = None
        self.target_pending = self.speed_after_target = None

    def _pending(self) -> list[Step]:
        """The step waiting for its ACK, then the queued ones, in sending order."""
        return ([self.inflight] if self.inflight is not None else []) + list(self.queue)

    def _mode_after_queue(self) -> int | None:
        for step in reversed(self._pending()):
            if step.mode is not None:
                return step.mode
        return self.owned_mode

    @property
    def requested_mode(self) -> int | None:
        """The mode guardian's own DO_SET_MODE asks for while it is under way (the mode belief expects it)."""
        return self.mode_request.step.mode if self.mode_request is not None else None

    # ------------------------------------------------------ from the link

    def set_mode_unsettled(self, unsettled: bool, now: float) -> None:
        if not unsettled:
            self.mode_unsettled_since = None
        elif self.mode_unsettled_since is None:
            self.mode_unsettled_since = now

    def on_status(self, status: AutopilotStatus, now: float) -> None:
        """The autopilot's mode as guardian believes it (the mode belief's, never one HEARTBEAT's)."""
        self.autopilot_mode = status.mode
        request = self.mode_request
        if request is not None and status.mode == request.step.mode:
            if request.phase != "sent":
                self._mode_shown(request, now)
            return  # shown before its ACK came: the ACK settles it
        if self.owned_mode is not None and status.mode == self.owned_mode:
            # The mode guardian itself set and holds, shown only now (lost HEARTBEATs) while its next
            # change is under way: no one else's. The pending request settles by its ACK or deadline.
            return
        # The belief moved to a mode guardian did not ask for, and only on consecutive HEARTBEATs
        # (guardian/beliefs/mode.py): a person, or the autopilot itself (a failsafe), changed it.
        if self.owned_mode is not None or (self.saved_mode is not None and request is not None):
            self.overridden = True
            self.owned_mode = None
            self.mode_request = None
            self._released()
            self.queue.clear()
            self.target_pending = None
            self.notices.append(f"mode changed to {self.mode_name(status.mode)} by someone else; guardian stands back")

    def _mode_shown(self, request: ModeRequest, now: float) -> None:
        """The HEARTBEATs show the mode asked for: the request is done, whatever its ACK said."""
        self.mode_request = None
        self._not_applied = 0
        if request.phase == "refused":
            self.rejected["command_ack_contradicted_by_heartbeat"] += 1
            self.notices.append(f"{request.step.label}: {request.step.record.ack}, yet the autopilot is in it")
            self.owned_mode = request.step.mode if self.saved_mode is not None else None
        self._pump(now)

    def on_ack(self, ack, now: float) -> None:
        """A COMMAND_ACK from the autopilot, already known to be addressed to guardian."""
        step, request = self.inflight, self.mode_request
        if step is None or step.command_id != ack.command:
            if (request is not None and request.phase == "refused" and not request.unanswered
                    and ack.command == request.step.command_id and ack.result == mavlink.MAV_RESULT_ACCEPTED):
                # Two answers to one command: one is not the autopilot's. Go on as accepted, as the
                # autopilot answers once; the HEARTBEATs settle it within mode_evidence_s either way.
                self.rejected["command_ack_conflict"] += 1
                request.phase = "accepted"
                request.step.record.ack = "ACCEPTED"
                self._accepted_mode(request.step, now)
                self._pump(now)
            else:
                self.rejected["command_ack_unexpected"] += 1
            return
        if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return
        if step.record.attempts == 1:  # Karn's algorithm (RFC 6298 section 3): never a resent command's round trip
            self.ack_timer.sample(now - step.sent_at)
        self._resolve(step, ACK_NAMES.get(ack.result, str(ack.result)), now)
        if step.mode is not None:
            self._mode_answered(step, ack.result == mavlink.MAV_RESULT_ACCEPTED, now, unanswered=False)
        elif ack.result != mavlink.MAV_RESULT_ACCEPTED:
            self._failed(step, now)
        self._pump(now)

    def _mode_answered(self, step: Step, accepted: bool, now: float, unanswered: bool) -> None:
        request = self.mode_request
        if request is None or request.step is not step:
            request = self.mode_request = ModeRequest(step)
        request.phase = "accepted" if accepted else "refused"
        request.deadline = now + self.config.mode_evidence_s
        request.unanswered = unanswered
        if accepted:
            self._accepted_mode(step, now)
        if self.autopilot_mode == step.mode:
            self._mode_shown(request, now)  # the heartbeats already show it

    def _accepted_mode(self, step: Step, now: float) -> None:
        self.owned_mode = step.mode if self.saved_mode is not None else None

    def on_position_target(self, feedback, now: float) -> None:
        """POSITION_TARGET_GLOBAL_INT from the autopilot: the destination its mode is driving to."""
        self.feedback_seen = True
        step = self.target_pending
        if step is None or not (abs(feedback.lat_int - step.target[0]) <= TARGET_MATCH_DEGE7
                                and abs(feedback.lon_int - step.target[1]) <= TARGET_MATCH_DEGE7):
            return
        if step.record.attempts == 1:  # Karn's algorithm, as for an ACK
            self.confirm_timer.sample(now - step.sent_at)
        step.record.confirmed_t = now
        self.target_pending = None
        if self.speed_after_target is not None:
            speed, self.speed_after_target = self.speed_after_target, None
            self._group += 1
            self._queue(self._change_speed(speed), step.record.core_t, now)
            self.speed_set = speed
            self._pump(now)

    def measured_round_trip(self, rtt: float) -> None:
        """A round trip the service measured to the same autopilot's COMMAND_ACK for a command of its own
        (its HOME_POSITION request, sent once): the path the commander's commands take, before any threat."""
        self.ack_timer.sample(rtt)

    def poll(self, now: float) -> None:
        self._settle_mode(now)
        step = self.inflight
        if step is not None and now - step.sent_at >= self._ack_wait(step) - 1e-9:
            step.ack_wait_s = self.ack_timer.backed_off(step.ack_wait_s)  # RFC 6298 5.5
            if step.record.attempts >= self.config.ack_attempts:
                self._resolve(step, "TIMEOUT", now)
                if step.mode is not None:
                    self._mode_answered(step, False, now, unanswered=True)
                else:
                    self._failed(step, now)
            else:
                self._send(step, now)
        self._check_target(now)
        self._pump(now)

    def _settle_mode(self, now: float) -> None:
        request = self.mode_request
        if request is None or request.deadline is None or now < request.deadline:
            return
        self.mode_request = None
        step = request.step
        if request.phase == "refused":
            self._failed(step, now)
            if request.unanswered and step.mode == self.DRIVE_MODE:
                self.retry = f"{step.label} unanswered"
            return
        # Acknowledged, yet the autopilot never showed it: a lost or forged ACK. Try again, boundedly.
        self.rejected["mode_change_not_applied"] += 1
        self._not_applied += 1
        shown = self.mode_name(self.autopilot_mode)
        if self._not_applied > self.config.ack_attempts:
            self.notices.append(f"{step.label} acknowledged {self._not_applied} times, never shown; giving up")
            self._not_applied = 0
            return
        self.notices.append(f"{step.label} acknowledged but the autopilot still reports {shown}; again")
        if self.owned_mode == step.mode:
            self.owned_mode = None
        if step.mode == self.DRIVE_MODE:
            # What followed it was for a drive mode the autopilot is not in: drop it, send the behaviour afresh.
            self.queue = deque(s for s in self.queue if s.group != step.group)
            if self.inflight is not None and self.inflight.group == step.group:
                self._resolve(self.inflight, "ABANDONED", now)
            self.speed_set = self.target_set = None
            self.target_pending = None
            self.retry = f"{step.label} not applied"
        else:
            self._group += 1
            again = self._set_mode(step.mode)
            again.urgent = step.urgent
            self._queue(again, step.record.core_t, now)

    def _check_target(self, now: float) -> None:
        step = self.target_pending
        # In the drive mode as the HEARTBEATs show it, or as the autopilot acknowledged it (they come at 1 Hz
        # and are lost too: a lost first target must not wait for them while the rover stands in GUIDED).
        in_drive_mode = self.DRIVE_MODE in (self.autopilot_mode, self.owned_mode)
        if (step is None or now - step.sent_at < self._confirm_wait(step) - 1e-9
                or self.overridden or not in_drive_mode or self.mode_unsettled_since is not None):
            return
        if step.record.attempts < self.config.ack_attempts:
            if step.command_id is not None:  # a target sent as a command (PX4's reposition): one in flight at a time
                if self.inflight is not None:
                    return
                self.inflight = step
            step.echo_wait_s = self.confirm_timer.backed_off(step.echo_wait_s)  # RFC 6298 5.5
            self._send(step, now)
            return
        self.target_pending = None
        self.rejected["guided_target_unconfirmed"] += 1
        if not self.feedback_seen:
            self._say_once("no POSITION_TARGET_GLOBAL_INT from the autopilot: targets cannot be confirmed"
                           + (f" ({self.FEEDBACK_HINT})" if self.FEEDBACK_HINT else ""))
            return
        self.notices.append(f"{step.label} not confirmed after {step.record.attempts} sends; sending it afresh")
        self.speed_set = self.target_set = None
        self.retry = f"{step.label} not confirmed"

    def _ack_wait(self, step: Step) -> float:
        """How long a send waits for its ACK: the RTO, but the last send the whole ack_timeout_s, as before."""
        return self.config.ack_timeout_s if step.record.attempts >= self.config.ack_attempts else step.ack_wait_s

    def _confirm_wait(self, step: Step) -> float:
        """How long a target waits for its echo: the RTO, but the last send the whole target_confirm_s, as before."""
        last = step.record.attempts >= self.config.ack_attempts
        return self.config.target_confirm_s if last else step.echo_wait_s

    def _say_once(self, text: str) -> None:
        if text not in self._said:
            self._said.add(text)
            self.notices.append(text)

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
        if step.speed is not None and self.target_pending is not None:
            self.speed_after_target, self.speed_set = step.speed, None  # refused before the target arrived
            target = self.target_pending
            if target.command_id is None and target.record.attempts < self.config.ack_attempts:
                # Rover refuses a speed in GUIDED without a destination: the target sent just before was
                # lost (or overtaken). Sent again now, not target_confirm_s later with the rover standing.
                self._send(target, now)
        if step.target is not None:  # a target refused (PX4's reposition): the next GoTo sends it again
            self.speed_set = self.target_set = None
            self.target_pending = None
        if step.mode is None:
            return
        # What depended on this mode change cannot work: drop it, then fall back.
        self._released()
        self.queue = deque(s for s in self.queue if s.group != step.group)
        self.speed_set = self.target_set = None
        self.target_pending = self.speed_after_target = None
        if self.config.on_failure == "hold" and step.mode != self.HOLD_MODE:
            self._group += 1
            self.notices.append(f"falling back to {self.mode_name(self.HOLD_MODE)}")
            self._queue(self._set_mode(self.HOLD_MODE), step.record.core_t, now)

    # ------------------------------------------------------------ sending

    def _queue(self, step: Step, core_t: float | None, now: float) -> None:
        step.group = self._group
        step.record = CommandRecord(step.label, now, core_t)
        self.records.append(step.record)
        self.queue.append(step)

    def pump(self, now: float) -> None:
        """Send what may go now (after the mode belief settled, say)."""
        self._pump(now)

    def _pump(self, now: float) -> None:
        while self.inflight is None and self.queue:
            step = self.queue[0]
            if self.mode_request is not None and self.mode_request.phase == "refused":
                return  # what follows waits for the HEARTBEATs to settle the refused mode change
            if step.mode is not None and not step.urgent and self.mode_unsettled_since is not None:
                # A person may be taking over: the hand-back waits for the mode belief to settle (a
                # threat response does not: a forged HEARTBEAT must not delay it), for mode_hold_s at most.
                if step.held_since is None:
                    step.held_since = now
                if now - step.held_since < self.config.mode_hold_s:
                    return
            self.queue.popleft()
            self._send(step, now)
            if step.command_id is not None:
                self.inflight = step
            if step.mode is not None:
                self.mode_request = ModeRequest(step)
            if step.target is not None:
                self.target_pending = step

    def _send(self, step: Step, now: float) -> None:
        self.outgoing.append(step.build(step.record.attempts))
        step.record.attempts += 1
        step.sent_at = now
        if step.ack_wait_s is None:  # its first send: the RTO as measured so far (RFC 6298 5.1)
            step.ack_wait_s, step.echo_wait_s = self.ack_timer.rto, self.confirm_timer.rto

    def take_outgoing(self) -> list:
        out, self.outgoing = self.outgoing, []
        return out

    # ------------------------------------------------------------- builders

    def _command(self, label: str, command: int, *params: float, mode: int | None = None,
                 speed: float | None = None) -> Step:
        return Step(label, command_long(self.config, command, *params), command_id=command, mode=mode, speed=speed)

    def _gripper_release(self) -> Step:
        return self._command("DO_GRIPPER release", mavlink.MAV_CMD_DO_GRIPPER, 1.0, GRIPPER_RELEASE)


# What a command is lives in guardian/mavlink/commands.py; re-exported for the profiles and the service.
__all__ = ["ACK_NAMES", "CommandRecord", "Commander", "CommandingConfig", "ModeRequest", "Step", "ack_addressed_to"]
