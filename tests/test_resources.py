"""Shipped presets and campaign files by name, so that the commands work outside a checkout."""

from pathlib import Path

from click.testing import CliRunner

from guardian.cli import main
from guardian.resources import config_root, shipped_file

ROOT = Path(__file__).resolve().parents[1]


def test_a_checkout_reads_its_own_config_folder():
    assert config_root() == ROOT / "config"


def test_presets_and_campaigns_are_found_by_name_or_by_their_config_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no config/ here
    root = config_root()
    assert shipped_file("guardian") == root / "guardian.toml"
    assert shipped_file("paper-fixed.toml") == root / "paper-fixed.toml"
    assert shipped_file("paper") == root / "campaigns/paper.toml"
    assert shipped_file("efficacy/fast") == root / "campaigns/efficacy/fast.toml"
    assert shipped_file("config/campaigns/paper.toml") == root / "campaigns/paper.toml"


def test_a_file_that_exists_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("guardian").write_text("[trigger]\n")
    assert shipped_file("guardian") == Path("guardian")


def test_an_unknown_name_is_refused_as_a_missing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["campaign", "--config", "no-such-campaign", "--out", "o"])
    assert result.exit_code != 0 and "no-such-campaign: <file>: no such file" in result.output
    assert not Path("o").exists()
