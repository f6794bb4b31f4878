"""What one command to the autopilot is, sans-I/O: the step to send, its record, a mode change under way, the
commanding settings, whose COMMAND_ACK counts, and how long to wait for it (:class:`RetransmitTimer`).

The commander (``guardian/mavlink/commander.py``) orders, sends, retries and
settles these; the command profiles (``guardian/mavlink/profiles/``) build them.
Nothing here imports either, so the import graph runs one way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guardian.polling import POLL_PERIOD_US

ACK_NAMES = {
    mavlink.MAV_RESULT_ACCEPTED: "ACCEPTED",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
    mavlink.MAV_RESULT_DENIED: "DENIED",
    mavlink.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED",
    mavlink.MAV_RESULT_FAILED: "FAILED",
    mavlink.MAV_RESULT_IN_PROGRESS: "IN_PROGRESS",
}


def ack_addressed_to(ack, system: int, component: int) -> bool:
    """Whether a COMMAND_ACK is for this system and component (0: an old autopilot that leaves them unset)."""
    target_system = getattr(ack, "target_system", 0)
    target_component = getattr(ack, "target_component", 0)
    return target_system in (0, system) and target_component in (0, component)


@dataclass
class CommandRecord:
    """One command as the logs and the demo summary show it."""

    command: str
    sent_t: float
    core_t: float | None
    attempts: int = 0
    ack: str | None = None  # ACCEPTED, DENIED, ..., TIMEOUT; None while waiting or for messages with no ACK
    ack_t: float | None = None
    confirmed_t: float | None = None  # a target: when the autopilot's feedback showed it


@dataclass
class Step:
    """One thing to send: a COMMAND_LONG that waits for its ACK, or a message that has none."""

    label: str
    build: Callable[[int], object]  # confirmation -> message
    command_id: int | None = None  # MAV_CMD; None: fire and forget
    mode: int | None = None  # for DO_SET_MODE: the mode it asks for
    speed: float | None = None  # for DO_CHANGE_SPEED: the speed it asks for
    target: tuple[int, int] | None = None  # for a target: (lat, lon) degE7 as sent
    urgent: bool = True  # a threat response; the hand-back is not, and waits while the mode belief is unsettled
    held_since: float | None = None  # when it began to wait for the mode belief
    group: int = 0  # steps queued by one intent; a failed mode change drops the rest of its group
    record: CommandRecord | None = None
    sent_at: float | None = None
    # How long its last send waits for its COMMAND_ACK and for its echo (a target): the RTO at its first
    # send, doubled on each of its timeouts (RetransmitTimer.backed_off).
    ack_wait_s: float | None = None
    echo_wait_s: float | None = None


@dataclass
class ModeRequest:
    """A DO_SET_MODE under way: sent, then acknowledged or refused, until the HEARTBEATs settle it."""

    step: Step
    phase: Literal["sent", "accepted", "refused"] = "sent"
    deadline: float | None = None  # the HEARTBEATs must show the mode (accepted) or not (refused) by then
    unanswered: bool = False  # refused by TIMEOUT rather than by the autopilot


@dataclass(frozen=True)
class CommandingConfig:
    target_system: int = 1
    target_component: int = 1
    ack_timeout_s: float = 0.5  # the first wait for an ACK, and the longest (RetransmitTimer)
    ack_attempts: int = 4
    on_failure: Literal["hold", "report"] = "hold"
    target_confirm_s: float = 1.0
    mode_evidence_s: float = 2.5
    mode_hold_s: float = 3.0  # the hand-back waits at most this long while the mode belief is unsettled
    offboard: bool = False  # PX4: GoTo behaviours in Offboard, with a setpoint stream (daemon.commands.px4)
    setpoint_period_s: float = 0.2  # ... one setpoint this often while guardian owns Offboard
    ack_timeout_min_s: float = 0.2  # the shortest wait for an ACK or a target's echo (RetransmitTimer)


#: RFC 6298 section 2: the gains of SRTT and RTTVAR, and RTTVAR's weight in the RTO.
RTT_ALPHA, RTT_BETA, RTT_K = 1 / 8, 1 / 4, 4
#: RFC 6298's clock granularity G: the service's timer fires once a poll period (guardian/polling.py), so a
#: resend is due up to one poll late whatever the RTO says.
RTT_GRANULARITY_S = POLL_PERIOD_US / 1e6


@dataclass
class RetransmitTimer:
    """How long to wait for an answer before sending again: RFC 6298's retransmission timeout, bounded.

    Round trips are measured on the service's clock (the ``now`` of the calls, never a clock read) from a
    send to its answer: a COMMAND_ACK, or a target's echo in POSITION_TARGET_GLOBAL_INT. As RFC 6298:
    before any sample the RTO is the configured wait (2.1); the first sample R sets SRTT = R,
    RTTVAR = R/2 (2.2), later ones RTTVAR = 3/4 RTTVAR + 1/4 |SRTT - R|, then SRTT = 7/8 SRTT + 1/8 R
    (2.3); RTO = SRTT + max(G, 4 RTTVAR). Karn's algorithm (section 3): the caller samples only answers
    to a first send, as an answer to a resend may be the first send's, late. Each timeout of a command
    doubles its wait (5.5, :meth:`backed_off`).

    Two departures from RFC 6298, both for a link that loses packets to radio noise rather than to queues,
    where a command is a few dozen bytes beside 10 Hz telemetry:

    - The RTO stays within [``min_s``, ``max_s``] (RFC 6298: a 1 s floor, 2.4; a ceiling of at least 60 s,
      2.5), ``max_s`` being the wait that was fixed before, so backoff never waits longer than that. TCP
      backs off to keep a congested network from collapse; here a threat response must get through, or be
      known lost and fallen back from, within the ``ack_attempts`` x ``ack_timeout_s`` it always had.
    - The backoff is the command's own: the next command starts from the measured RTO again, not from the
      backed-off one (5.5-5.7, which Karn's algorithm relies on for an RTT grown beyond the RTO). At 20 %
      loss one command in three loses its send or its ACK, and a threat response right after a lost one
      must not wait the longer for it. An RTT grown beyond the RTO costs duplicate sends, not time: the
      ACK of any send settles the command, and the last send waits the whole ``max_s`` as before.
    """

    max_s: float  # the RTO before any sample (RFC 6298 2.1) and its upper bound
    min_s: float
    srtt: float | None = None
    rttvar: float | None = None
    rto: float = field(init=False)

    def __post_init__(self) -> None:
        self.rto = self.max_s

    def sample(self, rtt: float) -> None:
        """A round trip to a first send's answer (Karn: never one to a resend)."""
        if self.srtt is None or self.rttvar is None:
            self.srtt, self.rttvar = rtt, rtt / 2
        else:  # RTTVAR first, with the SRTT before this sample (RFC 6298 2.3)
            self.rttvar = (1 - RTT_BETA) * self.rttvar + RTT_BETA * abs(self.srtt - rtt)
            self.srtt = (1 - RTT_ALPHA) * self.srtt + RTT_ALPHA * rtt
        self.rto = self._bounded(self.srtt + max(RTT_GRANULARITY_S, RTT_K * self.rttvar))

    def backed_off(self, wait: float) -> float:
        """The wait after a timeout of a send that waited ``wait``: twice as long, within the bounds (RFC 6298 5.5)."""
        return self._bounded(2 * wait)

    def _bounded(self, rto: float) -> float:
        return min(self.max_s, max(self.min_s, rto))


def command_long(config: CommandingConfig, command: int, *params: float) -> Callable[[int], object]:
    """A COMMAND_LONG builder: confirmation -> the message (the confirmation counts the resends, capped at 255)."""
    padded = (list(params) + [0.0] * 7)[:7]

    def build(confirmation: int):
        return mavlink.MAVLink_command_long_message(
            config.target_system, config.target_component, command, min(confirmation, 255), *padded
        )

    return build


__all__ = ["ACK_NAMES", "CommandRecord", "CommandingConfig", "ModeRequest", "RetransmitTimer", "Step",
           "ack_addressed_to", "command_long"]
