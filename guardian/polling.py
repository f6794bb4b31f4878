"""When the service's timer fires: one grid of instants on the link's clock, for the daemon and replay alike.

Time passes in the service (heartbeats, retries, staleness, and the beliefs'
confirmations: a mode change believed once it has lasted ``mode_confirm_s``)
only when it is polled, so a replay takes the daemon's decisions only if it
polls at the very same instants, in the same order against the packets. Both
therefore poll at whole multiples of POLL_PERIOD_US on the .tlog's microsecond
clock, and the daemon, like replay, runs every poll due before it handles a
packet: the order is the timestamps' order, not the event loop's.
"""

from __future__ import annotations

POLL_PERIOD_US = 100_000
#: A gap longer than this (a process stopped, or a foreign or damaged log) passes in one step,
#: not polled through: a live guardian sends its own heartbeat every second, so it never leaves one.
MAX_POLLED_GAP_US = 60_000_000


class PollSchedule:
    """The poll instants due by a link time, each once, in order."""

    def __init__(self) -> None:
        self.next_us: int | None = None

    def due(self, now_us: int) -> list[float]:
        """The grid instants up to ``now_us`` (inclusive) not yet polled, in seconds."""
        if self.next_us is None or now_us - self.next_us > MAX_POLLED_GAP_US:
            self.next_us = now_us - now_us % POLL_PERIOD_US  # the grid instant at or before now
        instants = []
        while self.next_us <= now_us:
            instants.append(self.next_us / 1e6)
            self.next_us += POLL_PERIOD_US
        return instants


__all__ = ["MAX_POLLED_GAP_US", "POLL_PERIOD_US", "PollSchedule"]
