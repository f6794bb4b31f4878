"""``guardian run``: the daemon's event loop around GuardianService.

Bytes from the links go to the service with the loop's monotonic time; the
service's packets go back out on the autopilot link; every packet received
or sent is appended to the .tlog and every record to the decision log, each
written and flushed as it happens. A 100 ms timer lets time pass (heartbeats,
retries, staleness).

Stopping: SIGINT or SIGTERM ends the loop cleanly. If the guardian holds the
rover (it took over the mode for a behaviour), it first hands it back to the
mode it took over from, as when a threat clears, and waits for that ACK
(at most ack_timeout_s x ack_attempts); otherwise it leaves the mode alone.
Then the logs are closed. An exception inside a handler is logged with its
traceback and the daemon exits with status 1, for systemd to restart it.
"""

from __future__ import annotations

import asyncio
import logging
import secrets
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from guardian.config import GuardianConfig
from guardian.daemon.transport import Link, open_link
from guardian.events import ResumeTask
from guardian.logs.decisions import DecisionLog
from guardian.logs.tlog import TlogWriter
from guardian.mavlink.framing import header_ids
from guardian.mavlink.links import LinkRole
from guardian.mavlink.signing import signing_timestamp
from guardian.polling import PollSchedule
from guardian.service import POLL_PERIOD_S, GuardianService

log = logging.getLogger("guardian.daemon")
SEED_BITS = 64  # numpy's generators take any non-negative int; 64 bits fit the JSON log exactly


def signing_timestamp_now() -> int:
    return signing_timestamp(time.time())


@dataclass
class Daemon:
    """``connect`` and ``threats``: connection strings, or links already made (a MemoryLink in tests)."""

    config: GuardianConfig
    connect: str | Link
    threats: str | Link | None = None
    log_dir: Path | None = None
    # Seeds protean flight's randomness. None: drawn from the OS, so a pursuer cannot learn guardian's
    # "random" headings from another run; it is written at the top of the decision log, so replay reproduces.
    seed: int | None = None
    service: GuardianService = field(init=False)
    failure: BaseException | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        if self.seed is None:
            self.seed = secrets.randbits(SEED_BITS)
        self.service = GuardianService(self.config, np.random.default_rng(self.seed), signing_timestamp_now())
        # Each link by its role: the service gives each its own framer and rules (guardian/mavlink/links.py).
        self.links: dict[str, Link] = {LinkRole.AUTOPILOT.value: _link(self.connect)}
        if self.threats is not None:
            self.links[LinkRole.THREATS.value] = _link(self.threats)
        link = self.config.daemon.link
        self.autopilot_identity = (link.system_id, link.autopilot_component)
        self.epoch_offset_us = time.time_ns() // 1000 - time.monotonic_ns() // 1000
        self.tlog: TlogWriter | None = None
        self.decisions: DecisionLog | None = None
        self.stopping: asyncio.Event | None = None
        self.polls = PollSchedule()

    # ------------------------------------------------------------- wiring

    def _open_logs(self) -> None:
        if self.log_dir is None:
            return
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.tlog = TlogWriter.open(self.log_dir / "guardian.tlog")
        self.decisions = DecisionLog.open(self.log_dir / "decisions.jsonl")
        # What replay needs to take the same decisions: the configuration and the seed.
        self.decisions.write({"kind": "config", "seed": self.seed, "config": self.config.model_dump(mode="json")})
        log.info("decision log %s (seed %d)", self.log_dir / "decisions.jsonl", self.seed)

    def _stamp_us(self) -> int:
        """Monotonic time on the Unix epoch, in whole microseconds.

        The service's ``now`` is exactly the .tlog's timestamp divided by 1e6,
        so a replay of the log sees the very same times as the live run did.
        """
        return time.monotonic_ns() // 1000 + self.epoch_offset_us

    def _now(self) -> float:
        return self._stamp_us() / 1e6

    def _received(self, role: str, data: bytes) -> None:
        try:
            stamp = self._stamp_us()
            self._poll(stamp)  # what was due first, as replay will order it
            link = self.links[role]
            packets = self.service.receive(data, stamp / 1e6, link=role, datagram=link.datagrams)
            if self.tlog is not None:
                for packet in packets:
                    self.tlog.write(stamp, packet)
            if role == LinkRole.AUTOPILOT.value and any(
                    header_ids(packet)[1:] == self.autopilot_identity for packet in packets):
                link.heard_autopilot(stamp / 1e6)  # a listening UDP link answers this sender from now on
            self._flush()
        except Exception as error:  # a broken handler must not be silently swallowed by the loop
            self._fail(error)

    def _flush(self, stamp: int | None = None) -> None:
        """Sends and logs what the service has to send; ``stamp``: log it at that time (the .tlog never goes back)."""
        outgoing = self.service.take_outgoing()
        if outgoing:
            stamp = self._stamp_us() if stamp is None else stamp
            autopilot = self.links[LinkRole.AUTOPILOT.value]
            for packet in outgoing:
                autopilot.send(packet)
                if self.tlog is not None:
                    self.tlog.write(stamp, packet)
        records = self.service.take_records()
        if self.decisions is not None:
            for record in records:
                self.decisions.write(record)

    def _poll(self, stamp_us: int) -> None:
        """Every poll instant due by ``stamp_us`` (guardian/polling.py: the grid replay polls on too)."""
        for instant in self.polls.due(stamp_us):
            self.service.poll(instant)
            self._flush(stamp_us)  # not later than a packet about to be logged at stamp_us

    def _record(self, record: dict) -> None:
        if self.decisions is not None:
            self.decisions.write(record)

    def _fail(self, error: BaseException) -> None:
        log.exception("guardian handler failed; stopping", exc_info=error)
        self.failure = error
        if self.stopping is not None:
            self.stopping.set()

    # --------------------------------------------------------------- loop

    async def run(self) -> int:
        self.stopping = asyncio.Event()
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, self.stopping.set)
        self._open_logs()
        try:
            for role, link in self.links.items():
                await link.start(lambda data, role=role: self._received(role, data))
                # The real port of a listener asked for port 0: tests and scripts read it here.
                log.info("guardian %s link on %s", role, link.endpoint)
            while not self.stopping.is_set():
                try:
                    self._poll(self._stamp_us())
                except Exception as error:
                    self._fail(error)
                    break
                # A plain sleep: waiting on the event with a timeout costs a task per tick.
                await asyncio.sleep(POLL_PERIOD_S)
            if self.failure is None:
                # Marks where telemetry stops deciding: what follows is the stop sequence (replay cannot see it).
                self._record({"kind": "stopping", "link_t": self._now(), "t": self.service.decoder.autopilot_t})
                await self._hand_back()
        finally:
            self._close()
        return 1 if self.failure is not None else 0

    async def _hand_back(self) -> None:
        commander = self.service.commander
        if commander.saved_mode is None:
            return
        log.info("stopping: handing the rover back to the mode it was taken over from")
        commander.apply([ResumeTask()], self.service.decoder.autopilot_t, self._now())
        self._flush()
        commands = self.config.daemon.commands
        deadline = time.monotonic() + commands.ack_timeout_s * (commands.ack_attempts + 1)
        while (commander.inflight is not None or commander.queue) and time.monotonic() < deadline:
            await asyncio.sleep(POLL_PERIOD_S)
            self._poll(self._stamp_us())

    def _close(self) -> None:
        for link in self.links.values():
            link.close()
        if self.decisions is not None:
            service = self.service
            self.decisions.write({"kind": "stopped", "link_t": self._now(), "commands": service.command_summary(),
                                  "counters": dict(service.counters),
                                  "rejected": dict(service.decoder.rejected) | dict(service.core.rejected),
                                  "links_refused": {role: dict(reader.refused)
                                                    for role, reader in service.links.items() if reader.refused}})
            self.decisions.close()
        if self.tlog is not None:
            self.tlog.close()


def _link(link: str | Link) -> Link:
    return open_link(link) if isinstance(link, str) else link


def run_daemon(config: GuardianConfig, connect: str, threats: str | None, log_dir: Path | None) -> int:
    daemon = Daemon(config, connect, threats, log_dir)
    return asyncio.run(daemon.run())


def run_for(config: GuardianConfig, connect: str, threats: str | None, seconds: float,
            log_dir: Path | None = None) -> tuple[int, GuardianService]:
    """The daemon for ``seconds`` (or until a signal), then stopped as on SIGTERM; its status and its service."""
    daemon = Daemon(config, connect, threats, log_dir)

    async def timed() -> int:
        running = asyncio.create_task(daemon.run())
        done, _ = await asyncio.wait({running}, timeout=seconds)
        if not done and daemon.stopping is not None:
            daemon.stopping.set()
        return await running

    return asyncio.run(timed()), daemon.service
