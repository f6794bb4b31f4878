"""Replay a telemetry log through the decision core, synchronously and much faster than real time.

Every good record of the .tlog goes, in file order, to a fresh GuardianService
with ``now`` = the record's timestamp, exactly as the daemon fed it live; time
passes at the daemon's poll instants (guardian/polling.py), on the log's clock.
What the guardian sent (its own packets in the log) is not fed back. The
result is the decision log the guardian would have written with this
configuration, plus what the reader had to skip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from guardian.config import GuardianConfig
from guardian.logs.decisions import read_decisions
from guardian.logs.tlog import Skipped, TlogReader
from guardian.mavlink.codec import WANTED_MESSAGE_IDS
from guardian.polling import PollSchedule
from guardian.service import GuardianService



@dataclass
class ReplayResult:
    records: list[dict] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    messages: int = 0
    commands: list[dict] = field(default_factory=list)
    rejected: dict[str, int] = field(default_factory=dict)  # what was refused, by reason, as the daemon's "stopped"

    def behaviours(self) -> list[tuple[float, str]]:
        """Each behaviour change as (autopilot time, behaviour)."""
        return behaviour_changes(self.records)


def behaviour_changes(records: list[dict]) -> list[tuple[float, str]]:
    changes, current = [], "goal"
    for record in records:
        if record.get("kind") == "decision" and record["behaviour"] != current:
            current = record["behaviour"]
            changes.append((record["t"], current))
    return changes


def before_stop(records: list[dict]) -> list[dict]:
    """A daemon's records up to its stop sequence (the hand-back on SIGTERM is not in the telemetry)."""
    for index, record in enumerate(records):
        if record.get("kind") == "stopping":
            return records[:index]
    return records


def commands_of(records: list[dict]) -> list[tuple[float, str]]:
    return [(r["t"], r["command"]) for r in records if r.get("kind") == "command"]


def recorded_config(log_dir: Path) -> tuple[GuardianConfig, int] | None:
    """The configuration and seed a daemon wrote at the top of its decision log, if there is one."""
    path = log_dir / "decisions.jsonl"
    if not path.exists():
        return None
    records, _ = read_decisions(path)
    for record in records:
        if record.get("kind") == "config":
            return GuardianConfig.model_validate(record["config"]), int(record.get("seed", 0))
    return None


def replay(data: bytes, config: GuardianConfig, seed: int = 0) -> ReplayResult:
    service = GuardianService(config, np.random.default_rng(seed))
    guardian = (config.daemon.link.system_id, config.daemon.link.component_id)
    reader = TlogReader(data, decode=WANTED_MESSAGE_IDS)
    result = ReplayResult()
    polls = PollSchedule()
    for record in reader:
        now = record.timestamp_us / 1e6
        for instant in polls.due(record.timestamp_us):  # the daemon's timer, on the log's clock
            service.poll(instant)
        if (record.system, record.component) != guardian:
            result.messages += 1
            if record.message is not None:
                # The reader has decoded and checked the packet already; parsing it again would only cost time.
                service.handle_message(record.message, now)
        service.take_outgoing()
        result.records.extend(service.take_records())
    result.skipped = reader.skipped
    result.commands = service.command_summary()
    result.rejected = dict(service.decoder.rejected) | dict(service.core.rejected)
    return result


def differences(base: list[dict], other: list[dict]) -> list[str]:
    """Where and when two decision logs part: behaviour changes and commands, side by side."""
    lines = []
    for label, extract in (("behaviour", behaviour_changes), ("command", commands_of)):
        ours, theirs = extract(base), extract(other)
        for index in range(max(len(ours), len(theirs))):
            a = ours[index] if index < len(ours) else None
            b = theirs[index] if index < len(theirs) else None
            if a != b:
                lines.append(f"{label} #{index + 1}: {_show(a)}  |  {_show(b)}")
    return lines


def _show(entry: tuple[float, str] | None) -> str:
    return "(none)" if entry is None else f"t={entry[0]:.2f} s {entry[1]}"

