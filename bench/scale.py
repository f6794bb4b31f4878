"""The paper campaign on the process pool and on Dask, and the client's memory on a long campaign. Last line: JSON.

    python bench/scale.py [--repeat K] [--rss-encounters N] [--workers W]

Measures the paper campaign (config/campaigns/paper.toml, 900 encounters): encounters per second
with the process pool at 1 and W workers, and with a LocalCluster at 1 and W workers (each
cluster started before the clock runs, as a cluster that is already up); the parallel
efficiency of the cluster at W workers (rate at W / (W x rate at 1)); and the peak RSS of a
client process that streams an N-encounter campaign (default 100,000) through a W-worker
LocalCluster to encounters.csv (the workers are other processes; the scheduler runs in the
client, and counts). Each rate is the best of K runs (default 3), so a busy machine skews it less.

Targets on a 2-core machine: Dask within 15 % of the process pool, efficiency at 2 workers at
least 0.8, RSS under 300 MB, and at least 210 encounters per second on one worker, no slower
than sim.campaign.run_campaign (the loop before the executors; measured beside it, within 3 %).
The 210 was measured before the paper's world was calibrated to the authors' logs, so one
worker is also timed on that world (config/campaigns/paper-uncalibrated.toml), beside each
world's mean simulated seconds per encounter.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.campaign import load_campaign, run_campaign  # noqa: E402
from sim.executors import DaskExecutor, PoolExecutor, stream_campaign  # noqa: E402

PAPER = ROOT / "config/campaigns/paper.toml"
# The same campaign in the world before its calibration to the authors' logs: the workload the
# one-worker target (about 210/s) was measured on. The calibrated world's encounters are longer.
PAPER_UNCALIBRATED = ROOT / "config/campaigns/paper-uncalibrated.toml"
TARGET_DASK_VS_POOL = 0.85
TARGET_EFFICIENCY_2 = 0.8
TARGET_RSS_MB = 300.0
TARGET_ONE_WORKER = 210.0


def timed_run(executor, campaign, label: str) -> tuple[float, float]:
    """One streamed run: encounters per second, and simulated seconds per encounter (the same every run)."""
    started = time.perf_counter()
    run = stream_campaign(campaign, executor, None)
    wall = time.perf_counter() - started
    rate = run.encounters / wall
    print(f"{label}: {run.encounters} encounters in {wall:.2f} s ({rate:.0f}/s)", file=sys.stderr)
    return rate, round(run.sim_s / run.encounters, 2)


def best_rate(executor, campaign, repeat: int, label: str) -> tuple[float, float]:
    """The best of ``repeat`` runs' rates, and the simulated seconds per encounter."""
    runs = [timed_run(executor, campaign, f"{label} run {attempt + 1}") for attempt in range(repeat)]
    return max(rate for rate, _ in runs), runs[0][1]


def best_one_worker_rates(campaign, repeat: int) -> tuple[float, float, float]:
    """One worker through sim.campaign.run_campaign (the loop campaigns ran in before the executors) and
    through the one-worker pool, runs taken in turn, so that a machine speeding up or slowing down over
    the minutes they take (it does, by several per cent) weighs on both alike; the best of each, and the
    simulated seconds per encounter."""
    baseline = pooled = 0.0
    simulated = 0.0
    with PoolExecutor(1) as pool:
        for attempt in range(repeat):
            results, wall = run_campaign(campaign, workers=1)
            print(f"run_campaign x1 run {attempt + 1}: {len(results)} encounters in {wall:.2f} s", file=sys.stderr)
            baseline = max(baseline, len(results) / wall)
            rate, simulated = timed_run(pool, campaign, f"pool x1 run {attempt + 1}")
            pooled = max(pooled, rate)
    return baseline, pooled, simulated


def client_rss_mb(encounters: int, workers: int) -> tuple[float, float]:
    """Peak RSS (MB) of a fresh client process streaming ``encounters`` through Dask, and its wall time."""
    with tempfile.TemporaryDirectory() as folder:
        child = subprocess.run([sys.executable, __file__, "--rss-child", str(encounters), str(workers), folder],
                               capture_output=True, text=True, check=True)
    result = json.loads(child.stdout.strip().splitlines()[-1])
    return result["rss_mb"], result["wall_s"]


def rss_child(encounters: int, workers: int, folder: str) -> None:
    campaign = load_campaign(PAPER)
    per_set = len(campaign.modes) * len(campaign.configurations)
    campaign = replace(campaign, sets=math.ceil(encounters / per_set))
    with DaskExecutor(f"local:{workers}") as executor:
        run = stream_campaign(campaign, executor, Path(folder) / "encounters.csv")
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # Linux: kilobytes
    print(json.dumps({"rss_mb": round(peak_kb / 1024, 1), "wall_s": round(run.wall_s, 1),
                      "encounters": run.encounters}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rss-encounters", type=int, default=100_000)
    parser.add_argument("--rss-child", nargs=3, metavar=("ENCOUNTERS", "WORKERS", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.rss_child:
        rss_child(int(args.rss_child[0]), int(args.rss_child[1]), args.rss_child[2])
        return
    campaign = load_campaign(PAPER)
    workers = args.workers
    baseline_1, pool_1, simulated = best_one_worker_rates(campaign, args.repeat)
    uncalibrated = load_campaign(PAPER_UNCALIBRATED)
    with PoolExecutor(1) as pool:
        pool_1_uncalibrated, simulated_uncalibrated = best_rate(pool, uncalibrated, args.repeat,
                                                                "pool x1, uncalibrated world")
    with PoolExecutor(workers) as pool:
        timed_run(pool, campaign, f"pool x{workers} warm-up")  # forks and first imports, as a cluster start
        pool_n, _ = best_rate(pool, campaign, args.repeat, f"pool x{workers}")
    with DaskExecutor("local:1") as dask:
        dask_1, _ = best_rate(dask, campaign, args.repeat, "dask x1")
    with DaskExecutor(f"local:{workers}") as dask:
        dask_n, _ = best_rate(dask, campaign, args.repeat, f"dask x{workers}")
    efficiency = dask_n / (workers * dask_1)
    rss_mb, rss_wall = client_rss_mb(args.rss_encounters, workers)
    print(f"client RSS after {args.rss_encounters} encounters on {workers} Dask workers: {rss_mb:.0f} MB "
          f"({rss_wall:.0f} s)", file=sys.stderr)
    # What one worker does alone: on a cluster of dedicated cores, each worker's own rate.
    per_worker = dask_1
    result = {
        "pool_encounters_per_s": round(pool_n, 1),
        "dask_encounters_per_s": round(dask_n, 1),
        "dask_efficiency_2": round(efficiency, 3),
        "rss_mb_100k": rss_mb,
        "workers": workers,
        "pool_1_encounters_per_s": round(pool_1, 1),
        "dask_1_encounters_per_s": round(dask_1, 1),
        "dask_vs_pool": round(dask_n / pool_n, 3),
        "run_campaign_1_encounters_per_s": round(baseline_1, 1),
        "pool_1_encounters_per_s_uncalibrated_world": round(pool_1_uncalibrated, 1),
        "mean_simulated_s": {"paper": simulated, "uncalibrated": simulated_uncalibrated},
        "rss_encounters": args.rss_encounters,
        "worker_hours_per_million": round(1e6 / (per_worker * 3600), 2),
        "targets_met": {
            "dask_within_15_percent": dask_n >= TARGET_DASK_VS_POOL * pool_n,
            "efficiency_2_at_least_0.8": efficiency >= TARGET_EFFICIENCY_2,
            "rss_under_300_mb": rss_mb < TARGET_RSS_MB,
            "one_worker_at_least_210": pool_1 >= TARGET_ONE_WORKER,
            "one_worker_at_least_210_on_the_world_it_was_set_on": pool_1_uncalibrated >= TARGET_ONE_WORKER,
            "one_worker_not_slower_than_run_campaign": pool_1 >= 0.97 * baseline_1,
        },
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
