"""Fuzzing the whole service: random MAVLink beside a genuine autopilot. Last line: JSON.

    python bench/fuzz.py [--frames 1000000] [--seed 0]

GuardianService runs against the simulator's autopilot in memory
(sim/guardian_pair.py; guardian's preset in the efficacy suite's fast world,
on a set where it evades, so it owns the rover's mode part of the time),
while frames from anyone are fed in beside the genuine stream, on the
autopilot link and on the threats link:

- valid frames (``--valid`` of them, 70 %): a random message class of
  pymavlink's ardupilotmega dialect with random payload bytes (so random field
  values, NaNs and infinities included) and a correct CRC, from a random
  system and component; a quarter claim the autopilot's system id, since
  those are the frames that could move a belief;
- mutated frames (the rest): a valid or genuine frame with 1 to 8 bits
  flipped, cut short, or spliced from the heads and tails of two frames.

Counted: frames fed, exceptions raised by the service (each kind once with
its traceback), false state changes (what the genuine autopilot never does:
guardian turning advisory, a believed reboot, a believed mode change by a
person while guardian owns the mode, home moved, the goal or refuges changed
after they were loaded) and RSS growth (/proc/self/statm) from the start of
the fuzzing. Targets (issue 12, item 8): 0 exceptions, 0 false state changes,
under 10 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from sim.campaign import load_campaign  # noqa: E402
from sim.guardian_pair import GuardianSimPair  # noqa: E402

WORLD, CONFIGURATION, SET = "config/campaigns/efficacy/fast.toml", "preset", 9
FRAMES_PER_STEP = 100  # at the pair's 50 steps/s: 5,000 fuzz frames a second of simulated time
THREATS_LINK_SHARE = 0.3
AUTOPILOT_CLAIM_SHARE = 0.25
MATCH_S = 1.0
KINDS = ("advisory", "reboot", "mode_override", "home", "goal")
CLASSES = [cls for _, cls in sorted(mavlink.mavlink_map.items())]


def rss_bytes() -> int:
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def frame(cls, payload: bytes, sysid: int, compid: int, seq: int) -> bytes:
    """A MAVLink 2 frame of ``cls`` with this payload and a correct CRC (so every check but meaning passes)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq & 0xFF, sysid, compid, cls.id & 0xFFFF,
                         cls.id >> 16)
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return header + payload + struct.pack("<H", crc.crc)


class FrameSource:
    """Random valid and mutated frames from one seeded generator."""

    def __init__(self, rng: np.random.Generator, valid_share: float):
        self.rng = rng
        self.valid_share = valid_share
        self.seq = 0
        self.recent: list[bytes] = []  # frames to mutate and splice: the fuzz's own and the autopilot's

    def valid(self) -> bytes:
        rng = self.rng
        cls = CLASSES[int(rng.integers(len(CLASSES)))]
        payload = rng.bytes(cls.unpacker.size)
        if rng.random() < AUTOPILOT_CLAIM_SHARE:
            sysid, compid = 1, int(rng.choice((1, int(rng.integers(256)))))
        else:
            sysid, compid = int(rng.integers(256)), int(rng.integers(256))
        self.seq += 1
        return frame(cls, payload, sysid, compid, self.seq)

    def mutated(self) -> bytes:
        rng = self.rng
        base = self.recent[int(rng.integers(len(self.recent)))] if self.recent else self.valid()
        if len(base) < 2:
            base = self.valid()
        kind = int(rng.integers(3))
        if kind == 0:  # bit flips
            data = bytearray(base)
            for _ in range(int(rng.integers(1, 9))):
                data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
            return bytes(data)
        if kind == 1:  # truncation
            return base[:int(rng.integers(1, len(base)))]
        other = self.recent[int(rng.integers(len(self.recent)))] if self.recent else self.valid()
        return base[:int(rng.integers(1, len(base) + 1))] + other[int(rng.integers(len(other))):]  # splice

    def next(self) -> bytes:
        data = self.valid() if self.rng.random() < self.valid_share else self.mutated()
        if len(self.recent) < 256:
            self.recent.append(data)
        else:
            self.recent[int(self.rng.integers(256))] = data
        return data


class Watch:
    """The beliefs a forger would want moved, snapshotted each step; every change is an event, false unless
    the genuine run made it too."""

    def __init__(self, pair: GuardianSimPair):
        self.pair = pair
        self.places = self._places()
        self.home = self._home()
        self.reboots = pair.service.decoder.clock.reboots
        self.overridden = False
        self.events: list[tuple[str, float, str]] = []  # (kind, time, what)

    def _places(self):
        core = self.pair.service.core
        return core.goal, core.refuges

    def _home(self):
        return self.pair.service.places.home.origin

    def _note(self, what: str, detail: str) -> None:
        self.events.append((what, self.pair.now, detail))

    def false_changes(self, genuine: list[tuple[str, float, str]]) -> list[tuple[str, float, str]]:
        """The changes the genuine run (same autopilot, no fuzz) did not make within MATCH_S of them: the
        autopilot's own mode change to HOLD when the encounter ends is a person's change as guardian sees it."""
        return [event for event in self.events
                if not any(kind == event[0] and abs(t - event[1]) <= MATCH_S for kind, t, _ in genuine)]

    def check(self) -> None:
        service = self.pair.service
        if service.advisory is not None:
            self._note("advisory", service.advisory)
            service.advisory = None  # count each occurrence, then carry on commanding
        reboots = service.decoder.clock.reboots
        if reboots != self.reboots:
            self._note("reboot", f"{reboots - self.reboots} reboot(s) believed")
            self.reboots = reboots
        overridden = service.commander.overridden
        if overridden and not self.overridden:
            self._note("mode_override", "a person's mode change believed")
        self.overridden = overridden
        home = self._home()
        if home != self.home:
            self._note("home", f"{self.home} -> {home}")
            self.home = home
        places = self._places()
        if places != self.places:
            self._note("goal", f"{self.places} -> {places}")
            self.places = places


def play(frames: int, seed: int, valid_share: float, steps: int) -> dict:
    """The encounter for ``steps`` pair steps with ``frames`` fuzz frames spread over them (0: the genuine run)."""
    campaign = load_campaign(ROOT / WORLD)
    pair = GuardianSimPair.for_set(campaign.guardian_for(CONFIGURATION), campaign.world_for("persistent"), SET,
                                   seed=campaign.seed)
    pair.run_until_mission_loaded()
    pair.start_delivery()
    for _ in range(50):  # home and the own-position clock settled before anyone else speaks
        pair.step()
    watch = Watch(pair)
    source = FrameSource(np.random.default_rng(seed), valid_share)
    rss_start = rss_bytes()
    fed, exceptions, kinds = 0, 0, {}
    links = {"autopilot": 0, "threats": 0}
    started = time.perf_counter()

    def guarded(call, *arguments, **keywords):
        nonlocal exceptions
        try:
            call(*arguments, **keywords)
        except Exception as error:  # the point of the bench: count whatever escapes, keep going
            exceptions += 1
            key = f"{type(error).__name__}: {error}"[:200]
            if key not in kinds:
                kinds[key] = traceback.format_exc(limit=6)

    for _ in range(steps):
        for _ in range(min(FRAMES_PER_STEP, frames - fed)):
            data = source.next()
            link = "threats" if source.rng.random() < THREATS_LINK_SHARE else "autopilot"
            links[link] += 1
            guarded(pair.service.receive, data, pair.now, link=link, datagram=True)
            fed += 1
        guarded(pair.step)
        watch.check()
        if source.recent and source.rng.random() < 0.1:  # the autopilot's own frames, to mutate and splice
            genuine = (pair.autopilot._heartbeat(), pair.autopilot._global_position())[int(source.rng.integers(2))]
            source.recent[int(source.rng.integers(len(source.recent)))] = pair.codec.encode(genuine, 1, 1)
        if frames and fed % 100_000 < FRAMES_PER_STEP and fed:
            print(f"{fed:8d} frames, {exceptions} exceptions, {len(watch.events)} changes, "
                  f"RSS +{(rss_bytes() - rss_start) / 1e6:.1f} MB, {time.perf_counter() - started:.0f} s", flush=True)
    return {"pair": pair, "watch": watch, "fed": fed, "links": links, "exceptions": exceptions, "kinds": kinds,
            "rss_growth": rss_bytes() - rss_start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--valid", type=float, default=0.7, help="share of valid frames (the rest are mutated)")
    args = parser.parse_args()
    started = time.perf_counter()
    steps = -(-args.frames // FRAMES_PER_STEP)
    genuine = play(0, args.seed, args.valid, steps)["watch"].events
    run = play(args.frames, args.seed, args.valid, steps)
    pair, watch, exceptions, growth = run["pair"], run["watch"], run["exceptions"], run["rss_growth"]
    false = watch.false_changes(genuine)
    by_kind = {kind: sum(1 for event in false if event[0] == kind) for kind in KINDS}
    wall_s = time.perf_counter() - started
    for key, trace in run["kinds"].items():
        print(f"exception {key}\n{trace}")
    for kind, t, detail in genuine:
        print(f"genuine {kind} at t={t:.2f} s (the autopilot's own: {detail}), not counted")
    for kind, t, detail in false:
        print(f"FALSE {kind} at t={t:.2f} s: {detail}")
    service = pair.service
    links = run["links"]
    print(f"{run['fed']} frames ({links['autopilot']} on the autopilot link, {links['threats']} on the threats link) "
          f"over {pair.now:.0f} s simulated, {exceptions} exceptions, {len(false)} false state changes, "
          f"RSS +{growth / 1e6:.1f} MB; threats held {len(service.core.threat_positions)}; wall {wall_s:.0f} s "
          f"(with the genuine run)")
    print(json.dumps({
        "frames": run["fed"], "links": links, "exceptions": exceptions, "exception_kinds": list(run["kinds"]),
        "false_state_changes": len(false), "by_kind": by_kind, "genuine_changes": len(genuine),
        "rss_growth_mb": round(growth / 1e6, 2), "simulated_s": round(pair.now, 1),
        "refused": dict(service.rejected.most_common(12)),
        "targets_met": exceptions == 0 and not false and growth < 10e6,
        "wall_s": round(wall_s, 1), "seed": args.seed,
    }))


if __name__ == "__main__":
    main()
