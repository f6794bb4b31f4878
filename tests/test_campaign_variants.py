"""Campaign variants: one file, several configurations on the same seeds; paper-noisy has raw and tracked."""

import csv
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from guardian.cli import main
from guardian.config import ConfigError
from sim.campaign import load_campaign, load_campaigns

ROOT = Path(__file__).resolve().parents[1]
NOISY = ROOT / "config/campaigns/paper-noisy.toml"


def test_paper_noisy_has_raw_and_tracked_on_the_same_sensing():
    raw, tracked = load_campaigns(NOISY)
    assert (raw.variant, tracked.variant) == ("raw", "tracked")
    assert not raw.guardian.tracking.enabled and tracked.guardian.tracking.enabled
    assert raw.world == tracked.world and raw.seed == tracked.seed == 2017 and raw.sets == 150
    sensing = raw.world.sensing
    assert (sensing.position_sigma_m, sensing.rate_hz, sensing.dropout, sensing.latency_s) == (0.5, 5.0, 0.1, 0.2)
    # everything else is the paper campaign's
    paper = load_campaign(ROOT / "config/campaigns/paper.toml")
    assert raw.guardian == paper.guardian and raw.world.rover == paper.world.rover


def test_a_file_without_variants_is_one_campaign():
    (only,) = load_campaigns(ROOT / "config/campaigns/paper.toml")
    assert only.variant is None


def test_a_bad_variant_is_refused_with_file_key_and_reason(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'extends = "{NOISY}"\n[campaign]\npreset = "{ROOT / "config/paper-2017.toml"}"\n'
                   "[campaign.variants.tracked.tracking]\nconfirm_m = 9\n")
    with pytest.raises(ConfigError) as caught:
        load_campaigns(bad)
    assert str(bad) in caught.value.source and "variant tracked" in caught.value.source
    assert caught.value.key == "tracking" and "confirm_m (9) must not exceed confirm_n (5)" in caught.value.reason
    with pytest.raises(ConfigError, match="no variant 'fast'"):
        load_campaign(NOISY, variant="fast")


def test_cli_runs_every_variant_and_writes_them_apart(tmp_path):
    out = tmp_path / "noisy"
    result = CliRunner().invoke(main, ["campaign", "--config", str(NOISY), "--sets", "2", "--workers", "1",
                                       "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    assert "== variant raw ==" in result.output and "== variant tracked ==" in result.output
    data = json.loads((out / "summary.json").read_text())
    assert set(data["variants"]) == {"raw", "tracked"} and data["encounters"] == 24
    for name in ("raw", "tracked"):
        tables = data["variants"][name]["tables"]
        assert tables["persistent"]["A"]["encounters"] == 2
        assert len(list(csv.DictReader((out / f"encounters-{name}.csv").open()))) == 12
