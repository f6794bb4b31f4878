"""What one command to the autopilot is, sans-I/O: the step to send, its record, a mode change under way, the
commanding settings, and whose COMMAND_ACK counts.

The commander (``guardian/mavlink/commander.py``) orders, sends, retries and
settles these; the command profiles (``guardian/mavlink/profiles/``) build them.
Nothing here imports either, so the import graph runs one way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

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
    ack_timeout_s: float = 0.5
    ack_attempts: int = 4
    on_failure: Literal["hold", "report"] = "hold"
    target_confirm_s: float = 1.0
    mode_evidence_s: float = 2.5
    mode_hold_s: float = 3.0  # the hand-back waits at most this long while the mode belief is unsettled
    offboard: bool = False  # PX4: GoTo behaviours in Offboard, with a setpoint stream (daemon.commands.px4)
    setpoint_period_s: float = 0.2  # ... one setpoint this often while guardian owns Offboard


def command_long(config: CommandingConfig, command: int, *params: float) -> Callable[[int], object]:
    """A COMMAND_LONG builder: confirmation -> the message (the confirmation counts the resends, capped at 255)."""
    padded = (list(params) + [0.0] * 7)[:7]

    def build(confirmation: int):
        return mavlink.MAVLink_command_long_message(
            config.target_system, config.target_component, command, min(confirmation, 255), *padded
        )

    return build


__all__ = ["ACK_NAMES", "CommandRecord", "CommandingConfig", "ModeRequest", "Step", "ack_addressed_to", "command_long"]
