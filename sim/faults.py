"""Link faults for testing, sans-I/O and seeded: loss, latency and jitter, duplication, reordering, corruption.

``LinkFaults.apply(packet, now)`` says what becomes of one packet sent at
``now``: a list of (delivery time, bytes), empty when it is lost, two entries
when it is duplicated. The caller (the endpoint) does the waiting and the
sending; this module only decides, from its own random generator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import Field

from sim.config import Frozen


class FaultConfig(Frozen):
    loss: float = Field(0.0, ge=0, le=1)  # probability a packet is dropped
    latency_s: float = Field(0.0, ge=0, le=60)  # fixed one-way delay
    jitter_s: float = Field(0.0, ge=0, le=60)  # extra delay, uniform in [-jitter, +jitter], never below zero
    duplicate: float = Field(0.0, ge=0, le=1)  # probability a packet is delivered twice
    reorder: float = Field(0.0, ge=0, le=1)  # probability a packet is held back so later ones overtake it
    reorder_delay_s: float = Field(0.05, ge=0, le=60)  # how long a held-back packet waits
    corrupt: float = Field(0.0, ge=0, le=1)  # probability one byte of a packet is flipped

    @property
    def active(self) -> bool:
        return any((self.loss, self.latency_s, self.jitter_s, self.duplicate, self.reorder, self.corrupt))


@dataclass
class FaultCounters:
    packets: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class LinkFaults:
    config: FaultConfig
    rng: np.random.Generator
    counters: FaultCounters = field(default_factory=FaultCounters)

    def apply(self, packet: bytes, now: float) -> list[tuple[float, bytes]]:
        config, rng = self.config, self.rng
        self.counters.packets += 1
        if not config.active:
            return [(now, packet)]
        if config.loss and rng.random() < config.loss:
            self.counters.dropped += 1
            return []
        copies = 1
        if config.duplicate and rng.random() < config.duplicate:
            copies = 2
            self.counters.duplicated += 1
        out = []
        for _ in range(copies):
            data = packet
            if config.corrupt and data and rng.random() < config.corrupt:
                data = _flip_one_byte(data, rng)
                self.counters.corrupted += 1
            delay = config.latency_s
            if config.jitter_s:
                delay = max(0.0, delay + float(rng.uniform(-config.jitter_s, config.jitter_s)))
            if config.reorder and rng.random() < config.reorder:
                delay += config.reorder_delay_s
                self.counters.reordered += 1
            out.append((now + delay, data))
        return out


def _flip_one_byte(data: bytes, rng: np.random.Generator) -> bytes:
    buf = bytearray(data)
    index = int(rng.integers(len(buf)))
    buf[index] ^= int(rng.integers(1, 256))
    return bytes(buf)
