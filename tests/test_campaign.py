"""The campaign: deterministic whatever the worker count, and the CLI writes what the issue asks."""

import csv
import json
from dataclasses import replace
from pathlib import Path

from click.testing import CliRunner

from guardian.cli import main
from sim.campaign import load_campaign, run_campaign, run_encounter
from sim.campaign_outputs import summary, write_outputs

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config/campaigns/paper.toml"


def test_same_seed_same_results_with_one_or_two_workers(tmp_path):
    campaign = load_campaign(PAPER, sets=12)
    one, wall_one = run_campaign(campaign, workers=1)
    two, wall_two = run_campaign(campaign, workers=2)
    assert one == two
    write_outputs(campaign, one, wall_one, 1, tmp_path / "one")
    write_outputs(campaign, two, wall_two, 2, tmp_path / "two")
    assert (tmp_path / "one/encounters.csv").read_text() == (tmp_path / "two/encounters.csv").read_text()
    tables = [json.loads((tmp_path / d / "summary.json").read_text())["tables"] for d in ("one", "two")]
    assert tables[0] == tables[1]


def test_an_encounter_can_be_rerun_alone():
    campaign = load_campaign(PAPER, sets=6)
    results, _ = run_campaign(campaign, workers=1)
    alone = run_encounter(campaign, 5, "cautious", "A")
    (in_campaign,) = [r for r in results if (r.set_index, r.mode, r.configuration) == (5, "cautious", "A")]
    assert alone == replace(in_campaign, escapable=None)  # the oracle runs once per set, not per encounter


def test_cli_campaign_writes_csv_and_summary(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "5", "--workers", "1", "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    assert "Table 2" in result.output and "Table 3" in result.output
    data = json.loads((out / "summary.json").read_text())
    assert data["encounters"] == 30 and data["sim_s"] > 0 and data["wall_s"] > 0
    for mode in ("persistent", "cautious"):
        for config in ("A", "B", "C"):
            cell = data["tables"][mode][config]
            assert cell["goal_reached"] + cell["captured"] + cell["inconclusive"] == 5
            assert set(cell["triggered"]) >= {"flee", "protean", "refuge", "none"}
    assert data["tables"]["persistent"]["A"]["distance_increased"][1] <= 5
    rows = list(csv.DictReader((out / "encounters.csv").open()))
    assert len(rows) == 30 and {"set", "mode", "config", "outcome", "end_time_s", "final_distance_m",
                                "min_distance_m", "behaviours", "flee_first_s"} <= set(rows[0])


def test_cli_reports_a_bad_config_without_a_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign]\nsets = -3\n")
    result = CliRunner().invoke(main, ["campaign", "--config", str(bad), "--out", str(tmp_path / "o")])
    assert result.exit_code != 0
    assert f"{bad}: campaign.sets:" in result.output and "Traceback" not in result.output


def test_summary_counts_simulated_time():
    campaign = load_campaign(PAPER, sets=2)
    results, wall = run_campaign(campaign, workers=1)
    data = summary(campaign, results, wall, 1)
    assert data["sim_s"] == round(sum(r.end_time_s for r in results), 1)


def test_autotomy_drops_the_parcel_even_as_the_rover_flees():
    from guardian.events import Behaviour, GoTo, ReleaseParcel
    from sim.campaign import control_after
    from sim.vehicles import RoverControl

    control = control_after(RoverControl(), [ReleaseParcel(), GoTo((1.0, 2.0), 1.0, Behaviour.AUTOTOMY)])
    assert control == RoverControl("guided", (1.0, 2.0), 1.0, release_parcel=True)


def test_preset_configuration_runs_thanatosis_and_autotomy():
    campaign = load_campaign(ROOT / "config/campaigns/thanatosis-autotomy.toml", sets=40)
    results, _ = run_campaign(campaign, workers=1)
    preset = [r for r in results if r.configuration == "preset"]
    assert any("autotomy" in r.triggered for r in preset) and any("thanatosis" in r.triggered for r in preset)
    assert all(r.parcel_released == ("autotomy" in r.triggered) for r in preset)
    assert not any(r.parcel_released for r in results if r.configuration == "C")


def test_configuration_c_without_the_core_is_the_same_encounter():
    # C skips the core when no trace is asked for; with a trace the core runs every step.
    campaign = load_campaign("config/campaigns/efficacy/fast.toml", sets=3, seed=11)
    for k in range(3):
        quick = run_encounter(campaign, k, "persistent", "C")
        traced = run_encounter(campaign, k, "persistent", "C", trace=[])
        assert quick == traced


def test_an_efficacy_world_is_the_same_with_one_or_two_workers(tmp_path):
    # Several drones, launch times, range-limited sensing, the oracle and evade with tracks: still a
    # pure function of (seed, set, mode, configuration), whatever the executor.
    for world in ("pair", "noisy"):
        campaign = replace(load_campaign(f"config/campaigns/efficacy/{world}.toml", sets=3, seed=99),
                           configurations=("C", "preset"))
        files = []
        for workers in (1, 2):
            results, wall_s = run_campaign(campaign, workers=workers)
            write_outputs(campaign, results, wall_s, workers, tmp_path / f"{world}{workers}")
            files.append((tmp_path / f"{world}{workers}" / "encounters.csv").read_bytes())
        assert files[0] == files[1]
        assert b"escapable" in files[0].splitlines()[0]
