"""Encounter and campaign pictures are real PNGs of the expected size."""

import struct

from click.testing import CliRunner

from guardian.cli import main
from guardian.plots import plot_campaign, plot_encounter
from sim.campaign import load_campaign, run_encounter

from .test_campaign import PAPER


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_encounter_plot(tmp_path):
    records = []
    run_encounter(load_campaign(PAPER, sets=4), 3, "persistent", "A", records)
    path = plot_encounter(records, tmp_path / "encounter.png")
    assert png_size(path) == (800, 1000)
    assert path.stat().st_size > 20_000


def test_campaign_plot_via_cli(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["campaign", "--config", str(PAPER), "--sets", "3", "--workers", "1",
                                       "--out", str(out), "--quiet", "--trace", "1"])
    assert result.exit_code == 0, result.output
    assert f"plot: {out / 'campaign.png'}" in result.output
    assert png_size(out / "campaign.png") == (1400, 900)
    traces = sorted((out / "traces").glob("*.png"))
    assert len(traces) == 6 and all(png_size(p) == (800, 1000) for p in traces)
    again = CliRunner().invoke(main, ["plot", "campaign", str(out), "--out", str(tmp_path / "again.png")])
    assert again.exit_code == 0 and png_size(tmp_path / "again.png") == (1400, 900)


def test_plot_campaign_refuses_a_directory_without_summary(tmp_path):
    result = CliRunner().invoke(main, ["plot", "campaign", str(tmp_path)])
    assert result.exit_code != 0 and "summary.json: no such file" in result.output


def test_plot_encounter_refuses_a_log_without_decisions(tmp_path):
    log = tmp_path / "empty.jsonl"
    log.write_text('{"kind": "encounter"}\n')
    result = CliRunner().invoke(main, ["plot", "encounter", str(log)])
    assert result.exit_code != 0 and "no decision records" in result.output


def test_campaign_plot_draws_without_the_papers_numbers(tmp_path):
    summary = {"sets": 2, "tables": {"persistent": {"A": {"encounters": 2, "goal_reached": 1, "captured": 1,
                                                           "inconclusive": 0, "triggered": {"flee": 2, "none": 0}}}}}
    assert png_size(plot_campaign(summary, tmp_path / "c.png")) == (1400, 450)


def test_a_trace_of_several_drones_draws_each_drone():
    from guardian.plots import _threat_points

    record = {"truth": {"rover": [0, 0, 0], "drone": [1, 2, -1.7], "drones": [[1, 2, -1.7], [3, 4, -1.7]]}}
    assert _threat_points(record) == [[1, 2, -1.7], [3, 4, -1.7]]
    assert _threat_points({"truth": {"rover": [0, 0, 0], "drone": [1, 2, -1.7]}}) == [[1, 2, -1.7]]
    assert _threat_points({"threat": "x", "threats": {"x": [5, 6, -1]}}) == [[5, 6, -1]]
    assert _threat_points({"threats": {}}) == []
