"""A setpoint sent again and again at a steady rate, sans-I/O: what PX4's Offboard mode needs to stay engaged.

PX4 runs Offboard only while setpoints keep coming: the commander takes the
offboard signal as lost once the last one is older than COM_OF_LOSS_T
(``src/modules/commander/HealthAndArmingChecks/checks/offboardCheck.cpp``),
refuses the mode without it, and leaves the mode for COM_OBL_RC_ACT when it
goes (``src/modules/commander/failsafe/failsafe.cpp``,
``fromOffboardLossActParam``). A setpoint carries no ACK, so the stream is its
own retry: a lost one is replaced a period later.

Time is an argument: the service's poll drives the cadence (``due(now)``), so
a replay at the same poll instants sends the same setpoints. Sends are due
every ``period_s`` on average (the deadline moves on by one period, not to
"now + period"), so a poll grid coarser than the period never lowers the rate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: A poll this close before the deadline counts as on time (float time on a 100 ms grid).
ON_TIME_S = 1e-6


@dataclass
class SetpointStream:
    period_s: float
    build: Callable[[tuple[int, int]], object]  # the target (lat, lon degE7) -> the message
    target: tuple[int, int] | None = None  # None: not streaming
    next_at: float = 0.0
    sent: int = 0

    @property
    def running(self) -> bool:
        return self.target is not None

    def aim(self, target: tuple[int, int], now: float) -> list:
        """Stream towards ``target`` from now on; the first setpoint for a new target goes at once."""
        if target == self.target:
            return []
        self.target = target
        self.next_at = now + self.period_s
        return self._send()

    def due(self, now: float) -> list:
        """The setpoint, if one is due by ``now``."""
        if self.target is None or now < self.next_at - ON_TIME_S:
            return []
        # One period on from the deadline; a stream that fell behind (a stalled poll) starts afresh from now.
        self.next_at = self.next_at + self.period_s if now - self.next_at < self.period_s else now + self.period_s
        return self._send()

    def stop(self) -> None:
        self.target = None

    def _send(self) -> list:
        self.sent += 1
        return [self.build(self.target)]


__all__ = ["SetpointStream"]
