"""guardian tune: a study that writes its outputs and resumes; tune files refused by key before anything runs."""

import csv
import json
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from guardian.cli import main
from guardian.config import ConfigError, load_config
from sim.tuning.spec import load_tune, nested

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "config/tune/guardian-efficacy.toml"

TINY = f"""
[tune]
name = "tiny"
base = "{ROOT / 'config/guardian.toml'}"
campaigns = ["{ROOT / 'config/campaigns/efficacy/fast.toml'}"]
seed = 2017
sets = 1
held_out_seed = 5
held_out_sets = 1
[tune.space]
"trigger.thresholds.evade" = {{ low = 10, high = 40 }}
"behaviours.evade.safe_separation_m" = {{ low = 1.0, high = 4.0, log = true }}
"risk.closing.rover_motion" = {{ choices = ["still", "current"] }}
"""


def tune_file(tmp_path: Path, text: str = TINY, **replace: str) -> Path:
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    return path


def invoke(*args: str):
    return CliRunner().invoke(main, ["tune", *args])


def test_a_study_writes_its_outputs_and_resumes_in_the_same_storage(tmp_path):
    config, out = tune_file(tmp_path), tmp_path / "out"
    first = invoke("--config", str(config), "--trials", "2", "--workers", "1", "--out", str(out))
    assert first.exit_code == 0, first.output
    assert "Held-out seed 5" in first.output
    again = invoke("--config", str(config), "--trials", "1", "--workers", "1", "--out", str(out))
    assert again.exit_code == 0, again.output
    assert "study 'tiny': 2 trial(s) stored; 1 more" in again.output
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [row["trial"] for row in rows] == ["0", "1", "2"] and all(row["state"] == "COMPLETE" for row in rows)
    assert (out / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # trial 0 is the base preset's own point (config/guardian.toml), the search starts from it
    assert (rows[0]["trigger.thresholds.evade"], rows[0]["behaviours.evade.safe_separation_m"],
            rows[0]["risk.closing.rover_motion"]) == ("20", "2.0", "still")

    # The best preset extends the base and names only the tuned keys, with the best trial's values.
    written = tomllib.loads((out / "best.toml").read_text())
    best = min(rows, key=lambda row: float(row["objective"]))
    assert set(written) == {"extends", "trigger", "behaviours", "risk"}
    assert written["trigger"] == {"thresholds": {"evade": int(best["trigger.thresholds.evade"])}}
    assert written["risk"] == {"closing": {"rover_motion": best["risk.closing.rover_motion"]}}
    tuned, _ = load_config(out / "best.toml")
    base, _ = load_config(ROOT / "config/guardian.toml")
    assert tuned.trigger.thresholds.evade == int(best["trigger.thresholds.evade"])
    assert tuned.tracking == base.tracking and tuned.behaviours.max_speed_mps == base.behaviours.max_speed_mps

    report = json.loads((out / "held_out.json").read_text())
    assert report["seed"] == 5 and report["trial"] == int(best["trial"])
    assert set(report["worlds"]["fast"]) == {"base", "best"}


@pytest.mark.parametrize("old, new, key, reason", [
    ('"trigger.thresholds.evade"', '"trigger.thresholds.evades"', "tune.space.trigger.thresholds.evades",
     "unknown config key"),
    ("low = 10, high = 40", "low = 40, high = 40", "tune.space.trigger.thresholds.evade", "empty range"),
    ('choices = ["still", "current"]', "choices = []", "tune.space.risk.closing.rover_motion", "empty choices"),
    ("low = 1.0, high = 4.0, log = true", "low = 0.0, high = 4.0, log = true",
     "tune.space.behaviours.evade.safe_separation_m", "a log range needs low > 0"),
    ('"risk.closing.rover_motion" = { choices = ["still", "current"] }',
     '"behaviours.evade.speed_mps" = { low = 1.0, high = 5.0 }', "tune.space.behaviours.evade.speed_mps",
     "the preset refuses 5.0"),
    ('"risk.closing.rover_motion" = { choices = ["still", "current"] }', '"risk.closing" = { low = 1, high = 2 }',
     "tune.space.risk.closing", "is a table"),
    ("held_out_seed = 5", "held_out_seed = 2017", "tune.held_out_seed", "is the training seed"),
])
def test_a_bad_tune_file_is_one_line_naming_file_and_key_and_writes_nothing(tmp_path, old, new, key, reason):
    config, out = tune_file(tmp_path, **{old: new}), tmp_path / "out"
    with pytest.raises(ConfigError) as refused:
        load_tune(config)
    assert refused.value.key == key and reason in refused.value.reason
    result = invoke("--config", str(config), "--trials", "1", "--out", str(out))
    assert result.exit_code != 0 and f"{config}: {key}: " in result.output and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1 and not out.exists()


def test_a_storage_that_cannot_be_opened_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    url = f"sqlite:///{tmp_path / 'no-such-folder' / 'study.db'}"
    result = invoke("--config", str(tune_file(tmp_path)), "--storage", url, "--workers", "1", "--out", str(out))
    assert result.exit_code != 0 and f"--storage {url}: cannot be opened" in result.output
    assert len(result.output.strip().splitlines()) == 1 and not out.exists()


def test_the_shipped_tune_file_tunes_guardians_preset_on_the_efficacy_suite():
    plan = load_tune(SHIPPED)
    assert plan.base == SHIPPED.parent / "../guardian.toml"
    assert sorted(path.stem for path in plan.campaign_files) == sorted(
        path.stem for path in (ROOT / "config/campaigns/efficacy").glob("*.toml"))
    assert plan.held_out_seed != plan.seed and all(c.seed == plan.seed for c in plan.campaigns)
    assert all(c.configurations == ("preset",) for c in plan.campaigns)
    assert "trigger.thresholds.evade" in plan.space and "behaviours.evade.race_margin_s" in plan.space


def test_dotted_keys_nest_as_toml_tables():
    assert nested({"a.b.c": 1, "a.b.d": 2, "e.f": 3}) == {"a": {"b": {"c": 1, "d": 2}}, "e": {"f": 3}}


def test_encounters_left_undelivered_at_the_time_limit_cost_the_objective():
    """A preset that parks the rover for good would otherwise score as one that escapes and delivers."""
    from sim.tuning.study import CampaignsRun, Score

    plan = load_tune(SHIPPED)
    assert plan.undelivered_weight == 0.5
    escaped = Score(escapable=1, captured=2, delivery_s=40.0, undelivered=0)
    parked = Score(escapable=1, captured=2, delivery_s=40.0, undelivered=6)
    assert parked.objective(plan) - escaped.objective(plan) == pytest.approx(6 * 0.5)
    pareto = replace(plan, objective="pareto")
    assert parked.objective(pareto) == (1 + 6 * 0.5, 40.0)

    class Run:  # the two fields of a StreamedRun that scoring reads
        campaign = plan.campaigns[0]
        tables = {"persistent": {"preset": {"captured_escapable": 1, "captured": 2, "inconclusive": 3}}}

    assert CampaignsRun([Run(), Run()], []).score("preset").undelivered == 6
