"""bench/fuzz_live.py, bounded: 20,000 fuzz frames at a live guardian over UDP, beside the simulator's autopilot."""

import time

from bench.fuzz_live import run_live_fuzz
from guardian.demo import Processes

FRAMES = 20_000
WALL_BOUND_S = 120.0  # start-up and the mission download take ~20 s on an idle machine, the fuzz 4 s


def test_a_live_guardian_takes_20000_fuzz_frames_and_changes_no_belief_the_autopilot_did_not(tmp_path):
    processes = Processes()
    started = time.monotonic()
    result = run_live_fuzz(FRAMES, rate=5000.0, seed=3, out=tmp_path, processes=processes)
    assert time.monotonic() - started < WALL_BOUND_S
    assert len(processes.started) == 2 and all(p.poll() is not None for p in processes.started)  # none left
    assert result.frames_sent == FRAMES and result.to_autopilot_port > 0 and result.to_threats_port > 0
    assert result.stayed_up and result.exit_status == 0
    assert result.false_changes == {"advisory": 0, "autopilot_rebooted": 0, "home_moved": 0, "identity_changed": 0}
    # The fuzz reached guardian and was judged: the threats link refused what is not a threat report...
    assert result.links_refused["threats"].get("not_a_threat_source", 0) > 0
    # ... and guardian went on deciding on the genuine autopilot's telemetry meanwhile.
    assert result.counters["own_states"] > 0 and result.decisions > 0
