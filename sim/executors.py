"""Where a campaign's encounters run: a local process pool (the default) or a Dask cluster.

A task is a *block*: consecutive units of work (an initial set and a mode, every configuration
on it; see :func:`sim.campaign.set_specs`), so that scheduling costs little beside the encounters.
Blocks are handed out a window at a time and their results come back in block order, so
encounters.csv is written as the campaign runs and the client holds at most a window of results
(plus the tables' counts): memory does not grow with the campaign. Every encounter is a pure
function of (seed, set, mode, configuration), so whichever executor runs a block, and however
often (a Dask worker that dies has its blocks recomputed elsewhere), the files are the same.
"""

from __future__ import annotations

import csv
import hashlib
import math
import pickle
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.campaign import Campaign, default_workers, run_set, set_specs
from sim.campaign_outputs import CSV_FIELDS, csv_row, summary_of
from sim.metrics import EncounterResult, TableTally

Unit = tuple[int, str]  # (initial set, mode)
Block = tuple[Unit, ...]

#: Blocks per worker the units are cut into (more: better balance at the end; fewer: less overhead).
BLOCKS_PER_WORKER = 16
#: Largest block: 64 sets x 3 configurations of the paper's campaign are about a second of work.
MAX_BLOCK_UNITS = 64
#: Smallest block, in encounters: a Dask task costs a few milliseconds to schedule and return, a
#: paper encounter about five.
MIN_BLOCK_ENCOUNTERS = 8
#: Blocks in flight per worker: enough that none waits for the client, few enough that results
#: held back for order (behind a slow or recomputed block) stay a handful.
WINDOW_PER_WORKER = 4
CONNECT_TIMEOUT_S = 10.0
#: Dask settings for the workers of a LocalCluster this process starts (see the README for workers
#: started by hand): the statistical profiler samples every thread's stack every 10 ms (for the
#: dashboard, which a campaign does not open), and the system and memory monitors wake every 0.5 s
#: and 0.1 s. Measured on the paper campaign, 2 workers: about 4 % more encounters per second.
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


class ExecutorError(RuntimeError):
    """An executor that cannot be started, reached or trusted: a bad --dask address, no scheduler
    answering, a worker that cannot import guardian or runs other code than the client."""


class CodeMismatch(RuntimeError):
    """Raised on a worker whose guardian and sim sources differ from the client's."""


def code_digest() -> str:
    """A digest of this process's guardian/ and sim/ sources, computed once per process.

    A worker on another machine with another version installed would compute other encounters
    under the same seed, and the campaign's files would silently stop being a function of it; the
    client sends its digest with every block and a worker that differs refuses the block.
    """
    global _CODE_DIGEST
    if _CODE_DIGEST is None:
        import guardian
        import sim

        digest = hashlib.sha256()
        for package in (guardian, sim):
            root = Path(package.__file__).parent
            for source in sorted(root.rglob("*.py")):
                digest.update(f"{package.__name__}/{source.relative_to(root).as_posix()}\0".encode())
                digest.update(source.read_bytes())
        _CODE_DIGEST = digest.hexdigest()[:16]
    return _CODE_DIGEST


_CODE_DIGEST: str | None = None


# ------------------------------------------------------------------ work on the workers

_CAMPAIGNS: OrderedDict[str, tuple[str, Campaign]] = OrderedDict()  # per worker: payload digest -> (code, campaign)
_CAMPAIGNS_KEPT = 32  # a tuning study sends a new campaign per trial; old ones are dropped


def run_block(payload: bytes, block: Block) -> list[list[EncounterResult]]:
    """Every unit of a block: for each, its configurations' results (as :func:`sim.campaign.run_set`).

    The campaign arrives pickled with every block (a few KB), so that any worker, one started after
    another died included, can run any block; it is unpickled once per worker. With it comes the
    client's :func:`code_digest`, which this worker's must equal.
    """
    digest = hashlib.sha256(payload).hexdigest()
    unpickled = _CAMPAIGNS.get(digest)
    if unpickled is None:
        unpickled = _CAMPAIGNS[digest] = pickle.loads(payload)
        while len(_CAMPAIGNS) > _CAMPAIGNS_KEPT:
            _CAMPAIGNS.popitem(last=False)
    else:
        _CAMPAIGNS.move_to_end(digest)
    client_code, campaign = unpickled
    if client_code != code_digest():
        raise CodeMismatch(f"this worker's guardian sources (digest {code_digest()}) differ from the "
                           f"client's ({client_code})")
    return [run_set(campaign, set_index, mode) for set_index, mode in block]


def blocks(campaign: Campaign, workers: int) -> list[Block]:
    """The campaign's units, in set order, cut into blocks for ``workers`` workers."""
    units = set_specs(campaign)
    smallest = math.ceil(MIN_BLOCK_ENCOUNTERS / max(1, len(campaign.configurations)))
    size = max(smallest, min(MAX_BLOCK_UNITS, math.ceil(len(units) / (workers * BLOCKS_PER_WORKER))))
    return [tuple(units[start:start + size]) for start in range(0, len(units), size)]


# ------------------------------------------------------------------ executors


class PoolExecutor:
    """Worker processes on this machine (in this process for one worker)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.description = f"{workers} worker process(es)"
        self._pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None

    def submit(self, payload: bytes, block: Block) -> Future:
        if self._pool is not None:
            return self._pool.submit(run_block, payload, block)
        done: Future = Future()
        done.set_result(run_block(payload, block))
        return done

    def wait_first(self, futures: Sequence[Future]) -> None:
        wait_futures(futures, return_when=FIRST_COMPLETED)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)

    def __enter__(self) -> PoolExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class DaskExecutor:
    """A Dask cluster: a LocalCluster this process starts (``local[:N]``), or a running scheduler."""

    def __init__(self, address: str, connect_timeout_s: float | None = None):
        connect_timeout_s = CONNECT_TIMEOUT_S if connect_timeout_s is None else connect_timeout_s
        try:
            from distributed import Client, LocalCluster
        except ImportError as error:  # pragma: no cover - a dependency of the package
            raise ExecutorError(f"--dask {address}: the 'distributed' package is not installed ({error})") from None
        self._cluster = None
        local = parse_local(address)
        try:
            if local is not None:
                import logging

                import dask

                # One thread per worker process: encounters are pure Python and hold the GIL. The
                # workers' own housekeeping shares that GIL, so what a campaign does not use is turned
                # down (each nanny hands its worker the config it was made with, restarts included).
                with dask.config.set(QUIET_WORKERS):
                    self._cluster = LocalCluster(n_workers=local, threads_per_worker=1, processes=True,
                                                 host="127.0.0.1", dashboard_address=None,
                                                 silence_logs=logging.ERROR)
                self.client = Client(self._cluster, timeout=connect_timeout_s)
            else:
                self.client = Client(address, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as error:
            self.close()
            raise ExecutorError(f"--dask {address}: no Dask scheduler answers ({error})") from None
        self.workers = max(1, sum(self.client.nthreads().values()))
        where = "a local cluster" if local is not None else self.client.scheduler.address
        self.description = f"{self.workers} Dask worker thread(s) on {where}"

    def submit(self, payload: bytes, block: Block):
        # Named by what it computes, so that the same block of the same campaign is one task.
        key = f"guardian-block-{hashlib.sha256(payload).hexdigest()[:16]}-{block[0][0]}-{block[0][1]}-{len(block)}"
        return self.client.submit(run_block, payload, block, key=key)

    def wait_first(self, futures: Sequence) -> None:
        from distributed import wait

        wait(list(futures), return_when="FIRST_COMPLETED")

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def parse_local(address: str) -> int | None:
    """``local`` (one worker per core) or ``local:N``: N; a scheduler address: None."""
    if address != "local" and not address.startswith("local:"):
        if "://" not in address:
            raise ExecutorError(f"--dask {address}: expected local, local:N or a scheduler address "
                                "such as tcp://HOST:8786")
        return None
    count = address.partition(":")[2]
    if not count:
        return default_workers()
    if not count.isdigit() or int(count) < 1:
        raise ExecutorError(f"--dask {address}: N in local:N must be a whole number of workers, at least 1")
    return int(count)


def open_executor(dask: str | None, workers: int | None) -> PoolExecutor | DaskExecutor:
    """The executor the command line asks for: ``--dask ADDRESS``, else a pool of ``workers`` processes."""
    if dask is not None:
        return DaskExecutor(dask)
    return PoolExecutor(workers or default_workers())


# ------------------------------------------------------------------ streaming


def ordered_results(
    executor: PoolExecutor | DaskExecutor, campaign: Campaign, progress: Callable[[int], Any] | None = None,
) -> Iterator[list[EncounterResult]]:
    """The campaign's units' results, one list per unit, in set order, as soon as each is next in line.

    ``progress(n)`` is called as each block finishes, with its number of encounters, whatever order
    blocks finish in.
    """
    payload = pickle.dumps((code_digest(), campaign))
    todo = iter(blocks(campaign, executor.workers))
    window = executor.workers * WINDOW_PER_WORKER
    in_flight: deque = deque()  # futures, in block order
    uncounted: dict = {}  # future -> encounters, until it is seen finished
    block_of: dict = {}  # future -> its block, to name it if it fails
    per_unit = len(campaign.configurations)

    def top_up() -> None:
        while len(in_flight) < window and (block := next(todo, None)) is not None:
            future = executor.submit(payload, block)
            in_flight.append(future)
            uncounted[future] = len(block) * per_unit
            block_of[future] = block

    def count(future) -> None:
        encounters = uncounted.pop(future, None)
        if encounters is not None and progress is not None:
            progress(encounters)

    top_up()
    try:
        while in_flight:
            if not in_flight[0].done():
                # The head too: on Dask, a finished block whose worker died before it was fetched is
                # computed again, and is then no longer among the uncounted.
                executor.wait_first([*uncounted.keys() - {in_flight[0]}, in_flight[0]])
            for future in [f for f in uncounted if f.done()]:
                count(future)
            while in_flight and in_flight[0].done():
                head = in_flight.popleft()
                count(head)  # it may have finished since the line above
                yield from _block_result(head, block_of.pop(head))
                top_up()
    finally:
        for future in in_flight:
            future.cancel()


#: Failures that say the cluster, not the simulation, is wrong: a worker that cannot import
#: guardian (not installed there), runs other sources, or that Dask gave up on after it died
#: running the block again and again; and a scheduler that went away.
_CLUSTER_FAILURES = ("ImportError", "ModuleNotFoundError", "CodeMismatch", "KilledWorker", "CommClosedError",
                     "CancelledError")


def _block_result(future, block: Block) -> list[list[EncounterResult]]:
    """A finished block's results; a cluster failure becomes one clear ExecutorError naming the block.

    Anything else raised while computing encounters is a defect in the simulation and keeps its
    traceback.
    """
    try:
        return future.result()
    except Exception as error:
        names = {kind.__name__ for kind in type(error).__mro__}
        if names.isdisjoint(_CLUSTER_FAILURES):
            raise
        (first, mode), (last, _) = block[0], block[-1]
        hint = ""
        if names & {"ImportError", "ModuleNotFoundError", "CodeMismatch"}:
            hint = " (install the client's rover-guardian on every worker: pip install the same wheel)"
        raise ExecutorError(f"a worker failed on initial sets {first}..{last} ({mode}): "
                            f"{type(error).__name__}: {error}{hint}") from error


@dataclass
class StreamedRun:
    """What a streamed campaign leaves beside its CSV: the counts for summary.json."""

    campaign: Campaign
    tables: dict
    encounters: int
    sim_s: float
    wall_s: float

    def summary(self, workers: int) -> dict:
        return summary_of(self.campaign, self.tables, self.encounters, self.sim_s, self.wall_s, workers)


def stream_campaign(
    campaign: Campaign, executor: PoolExecutor | DaskExecutor, csv_path: Path | None,
    progress: Callable[[int], Any] | None = None, on_set: Callable[[list[EncounterResult]], Any] | None = None,
) -> StreamedRun:
    """Run the campaign, writing encounters.csv (if ``csv_path``) in set order as results arrive.

    The CSV is written beside its final name and renamed once complete: a campaign that fails
    leaves no half-written file.
    """
    started = time.perf_counter()
    tally = TableTally()
    encounters, sim_s = 0, 0.0
    partial = None if csv_path is None else csv_path.with_name(csv_path.name + ".part")
    handle = None if partial is None else open(partial, "w", newline="")
    try:
        writer = None if handle is None else csv.writer(handle)
        if writer is not None:
            writer.writerow(CSV_FIELDS)
        for unit in ordered_results(executor, campaign, progress):
            tally.add_set(unit)
            for result in unit:
                encounters += 1
                sim_s += result.end_time_s  # in spec order: the same float sum as summary()
            if writer is not None:
                writer.writerows(csv_row(r) for r in unit)
            if on_set is not None:
                on_set(unit)
    except BaseException:
        if handle is not None:
            handle.close()
            partial.unlink(missing_ok=True)
        raise
    if handle is not None:
        handle.close()
        partial.replace(csv_path)
    return StreamedRun(campaign, tally.tables(), encounters, sim_s, time.perf_counter() - started)
