"""Campaigns on Dask: the same files as the process pool, whatever dies on the way; clear refusals."""

import json
import os
import signal
from pathlib import Path

import pytest
from click.testing import CliRunner

from guardian.cli import main
from sim.campaign import load_campaign, specs
from sim.executors import DaskExecutor, ExecutorError, PoolExecutor, blocks, parse_local, stream_campaign

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config/campaigns/paper.toml"


@pytest.fixture(scope="module")
def cluster():
    """One 2-worker LocalCluster on loopback for the module (starting one costs seconds); closed after."""
    with DaskExecutor("local:2") as executor:
        yield executor


def test_cli_on_a_dask_cluster_writes_the_files_of_the_process_pool(tmp_path, cluster):
    address = cluster.client.scheduler.address  # tcp://127.0.0.1:PORT, as a cluster started by `dask scheduler`
    outputs = {}
    for name, executor_flags in (("pool", ["--workers", "2"]), ("dask", ["--dask", address])):
        out = tmp_path / name
        result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "8", "--out", str(out),
                                           "--quiet", *executor_flags])
        assert result.exit_code == 0, result.output
        outputs[name] = out
    assert (outputs["pool"] / "encounters.csv").read_bytes() == (outputs["dask"] / "encounters.csv").read_bytes()
    pool, dask = (json.loads((out / "summary.json").read_text()) for out in outputs.values())
    assert pool["tables"] == dask["tables"] and pool["sim_s"] == dask["sim_s"] and dask["encounters"] == 48
    assert not list(outputs["dask"].glob("*.part"))


def test_blocks_cover_every_unit_once_in_set_order():
    campaign = load_campaign(PAPER, sets=150)
    cut = blocks(campaign, workers=2)
    units = [unit for block in cut for unit in block]
    assert units == [(k, mode) for k in range(150) for mode in ("persistent", "cautious")]
    assert len(cut) >= 2 * 8  # enough blocks per worker to balance the end of the campaign


def test_dask_addresses_are_local_n_or_a_scheduler():
    assert parse_local("local:3") == 3
    assert parse_local("tcp://10.0.0.5:8786") is None
    assert parse_local("local") >= 1
    for bad in ("local:0", "local:two", "somewhere:8786"):
        with pytest.raises(ExecutorError, match=f"--dask {bad}: "):
            parse_local(bad)


def test_a_scheduler_that_does_not_answer_is_one_line_and_writes_nothing(tmp_path, monkeypatch, unused_port):
    monkeypatch.setattr("sim.executors.CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "never"
    address = f"tcp://127.0.0.1:{unused_port}"
    result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "2", "--dask", address,
                                       "--out", str(out), "--quiet"])
    assert result.exit_code != 0
    assert f"--dask {address}: no Dask scheduler answers" in result.output and "Traceback" not in result.output
    assert not out.exists()


@pytest.fixture
def unused_port():
    import socket

    with socket.socket() as probe:  # bound then closed: nothing listens there afterwards
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _set_worker_code(digest):
    import sim.executors

    sim.executors._CODE_DIGEST = digest


def test_workers_running_other_sources_refuse_the_campaign_in_one_line(tmp_path, cluster):
    """A worker with another guardian installed would compute other encounters under the same seed."""
    address = cluster.client.scheduler.address
    cluster.client.run(_set_worker_code, "0" * 16)
    try:
        out = tmp_path / "mixed"
        result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "8", "--out", str(out),
                                           "--quiet", "--dask", address])
    finally:
        cluster.client.run(_set_worker_code, None)  # each worker computes its own digest again
    assert result.exit_code != 0
    message = result.output.strip().splitlines()[-1]
    assert message.startswith("Error: a worker failed on initial sets 0..") and "CodeMismatch" in message
    assert "differ from the client's" in message and "pip install the same wheel" in message
    assert not list(out.glob("*.csv")) and not list(out.glob("*.part"))


def test_a_failing_simulation_keeps_its_traceback(monkeypatch):
    """Only cluster failures become one line: a defect in the encounters must stay debuggable."""
    def broken(*args):
        raise ZeroDivisionError("a defect")

    monkeypatch.setattr("sim.executors.run_set", broken)
    with PoolExecutor(1) as pool, pytest.raises(ZeroDivisionError, match="a defect"):
        stream_campaign(load_campaign(PAPER, sets=2), pool, None)


def test_a_killed_dask_worker_loses_nothing(tmp_path, cluster):
    """Last of the module: it kills one of the shared cluster's workers."""
    campaign = load_campaign(PAPER, sets=24)
    with PoolExecutor(1) as pool:
        stream_campaign(campaign, pool, tmp_path / "undisturbed.csv")
    finished: list[int] = []
    victim = sorted(cluster.client.run(os.getpid).values())[0]

    def kill_once_started(encounters: int) -> None:
        if not finished:  # the first block is in: the others are queued or running on both workers
            os.kill(victim, signal.SIGKILL)
        finished.append(encounters)

    run = stream_campaign(campaign, cluster, tmp_path / "disturbed.csv", progress=kill_once_started)
    after = cluster.client.run(os.getpid)
    assert victim not in after.values()  # the worker really died (its nanny started another)
    assert (tmp_path / "disturbed.csv").read_bytes() == (tmp_path / "undisturbed.csv").read_bytes()
    assert sum(finished) == run.encounters == len(specs(campaign))  # each encounter counted once
