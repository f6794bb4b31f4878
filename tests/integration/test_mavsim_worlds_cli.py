"""``guardian sim --config`` with a campaign file of the efficacy suite, as a process."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from mavsim_procs import REPO

from sim.campaign import load_campaign, run_encounter

PAIR = REPO / "config/campaigns/efficacy/pair.toml"


def test_once_on_a_campaign_file_prints_that_campaigns_outcome_of_the_set():
    set_index = 3
    proc = subprocess.run(
        [sys.executable, "-m", "guardian.cli", "sim", "--listen", "udpin:127.0.0.1:0", "--config", str(PAIR),
         "--set", str(set_index), "--autostart", "--once", "--speed", "0"],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stdout.strip().splitlines()
    outcome = json.loads(line)
    campaign = load_campaign(PAIR)
    expected = run_encounter(campaign, set_index, campaign.modes[0], "C")
    assert (outcome["seed"], outcome["set"], outcome["mode"]) == (campaign.seed, set_index, campaign.modes[0])
    assert (outcome["outcome"], outcome["t_s"]) == (expected.outcome, expected.end_time_s)
    assert outcome["final_distance_m"] == pytest.approx(expected.final_distance_m, abs=1e-6)  # the nearest drone's


def test_a_shipped_campaign_is_served_by_name_from_any_directory(tmp_path):
    """Outside a checkout there is no config/ beside the user: the name finds the shipped file."""
    by_path = subprocess.run(
        [sys.executable, "-m", "guardian.cli", "sim", "--listen", "udpin:127.0.0.1:0", "--config", str(PAIR),
         "--set", "1", "--autostart", "--once", "--speed", "0"],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    by_name = subprocess.run(
        [sys.executable, "-m", "guardian.cli", "sim", "--listen", "udpin:127.0.0.1:0", "--config",
         "campaigns/efficacy/pair", "--set", "1", "--autostart", "--once", "--speed", "0"],
        cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert by_name.returncode == 0, by_name.stderr
    assert json.loads(by_name.stdout) == json.loads(by_path.stdout)
    missing = subprocess.run([sys.executable, "-m", "guardian.cli", "sim", "--config", "campaigns/no-such-world"],
                             cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert missing.returncode != 0 and "no such file" in missing.stderr
