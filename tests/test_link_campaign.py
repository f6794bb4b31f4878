"""`guardian campaign --link`: every encounter through the real bytes (sim/link_campaign.py)."""

from dataclasses import replace

import pytest
from click.testing import CliRunner

from guardian.cli import main
from sim.campaign import load_campaign, run_campaign
from sim.campaign_outputs import write_csv
from sim.faults import FaultConfig, FaultCounters
from sim.link_campaign import run_link_campaign

from .test_campaign import PAPER

# Three sets, the paper's persistent drone, a configuration that commands (A) and one that never does (C).
CAMPAIGN = replace(load_campaign(PAPER, sets=3), modes=("persistent",), configurations=("A", "C"))
FAULTY = FaultConfig(loss=0.2, latency_s=0.1, jitter_s=0.05, duplicate=0.05, reorder=0.05, corrupt=0.01)


def test_a_faulty_link_campaign_is_the_same_csv_twice_for_one_seed(tmp_path):
    csvs = []
    for run in range(2):
        counters = FaultCounters()
        results, _ = run_link_campaign(CAMPAIGN, FAULTY, counters=counters)
        write_csv(results, tmp_path / f"run{run}.csv")
        csvs.append((tmp_path / f"run{run}.csv").read_text())
        assert counters.dropped > 0 and counters.corrupted > 0  # the faults were really applied
    assert len(csvs[0].splitlines()) == 1 + 3 * 2
    assert csvs[0] == csvs[1]


def test_a_clean_link_ends_every_encounter_as_the_in_process_campaign():
    over_bytes, _ = run_link_campaign(CAMPAIGN)
    in_process, _ = run_campaign(CAMPAIGN)
    assert [(r.set_index, r.configuration, r.outcome) for r in over_bytes] == \
           [(r.set_index, r.configuration, r.outcome) for r in in_process]


def test_the_cli_runs_a_link_campaign_and_writes_the_campaign_files(tmp_path):
    result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "1", "--workers", "1",
                                       "--link", "--loss", "0.1", "--out", str(tmp_path), "--quiet"])
    assert result.exit_code == 0, result.output
    assert len((tmp_path / "encounters.csv").read_text().splitlines()) == 1 + 6
    assert (tmp_path / "summary.json").exists()


@pytest.mark.parametrize("arguments, message", [
    (["--link", "--loss", "1.5"], "'--loss': 1.5 is not in the range"),
    (["--link", "--corrupt", "-0.1"], "'--corrupt': -0.1 is not in the range"),
    (["--loss", "0.2"], "need --link"),
])
def test_a_fault_out_of_range_or_without_link_is_a_clear_error(tmp_path, arguments, message):
    result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "1", "--out", str(tmp_path),
                                       "--quiet", *arguments])
    assert result.exit_code == 2
    assert message in result.output
