"""bench/fidelity.py: the KS statistic, the logs reader, and the quantities both sides are reduced to."""

import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "bench/data/paper_persistent_runs.json"


def _load_bench():
    spec = importlib.util.spec_from_file_location("bench_fidelity", ROOT / "bench/fidelity.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


fidelity = _load_bench()
Row, Encounter = fidelity.Row, fidelity.Encounter


# ------------------------------------------------------------------ statistics


@pytest.mark.parametrize(("a", "b", "d"), [
    ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 0.0),  # same sample: the ECDFs coincide
    ([1.0, 2.0], [3.0, 4.0], 1.0),  # disjoint: at x = 2, F_a = 1 and F_b = 0
    # At x = 2, 3, 4: F_a = 1/2, 3/4, 1 and F_b = 0, 1/4, 1/2, so the gap is 1/2 throughout.
    ([1.0, 2.0, 3.0, 4.0], [3.0, 4.0, 5.0, 6.0], 0.5),
    # Ties and unequal sizes. At x = 1, 2, 3, 4: F_a = 1/4, 3/4, 1, 1 and F_b = 0, 1/2, 1/2, 1.
    ([1.0, 2.0, 2.0, 3.0], [2.0, 4.0], 0.5),
    ([5.0], [1.0, 2.0, 3.0, 4.0, 5.0], 0.8),  # F_b(4) = 4/5 while F_a(4) = 0
])
def test_ks_statistic_is_the_largest_gap_between_the_empirical_cdfs(a, b, d):
    assert fidelity.ks_statistic(a, b) == pytest.approx(d)
    assert fidelity.ks_statistic(b, a) == pytest.approx(d)


def test_ks_statistic_of_an_empty_side_is_none():
    assert fidelity.ks_statistic([], [1.0]) is None
    assert fidelity.ks_statistic([1.0], []) is None


def test_percentiles_interpolate_linearly():
    assert fidelity.percentiles([0.0, 10.0]) == [1.0, 5.0, 9.0]
    assert fidelity.percentiles([3.0]) == [3.0, 3.0, 3.0]
    assert fidelity.percentiles([]) is None


# ------------------------------------------------------------------ quantities


def _rows(*spec):
    return tuple(Row(t, behaviour, distance, risk) for t, behaviour, distance, risk in spec)


def test_episodes_count_runs_of_one_response_summed_over_responses():
    behaviours = ["goal", "flee", "flee", "protean", "flee", "goal", "refuge", "refuge"]
    rows = tuple(Row(float(t), b, 5.0, 25.0) for t, b in enumerate(behaviours))
    assert fidelity.episodes(rows) == 4  # flee, protean, flee, refuge
    assert fidelity.episodes(rows[:1]) == 0
    assert fidelity.episodes(()) == 0


def test_quantities_of_a_hand_made_encounter():
    rows = _rows(
        (0.0, "goal", None, 0.0),
        (6.0, "goal", 18.0, 3.2),
        (7.0, "goal", 17.0, 3.6),
        (15.0, "protean", 9.0, 31.0),
        (16.0, "flee", 8.0, 24.0),
        (17.0, "goal", 8.5, 12.0),
        (18.0, "flee", 7.0, 21.0),
    )
    q = fidelity.quantities(Encounter("A", 1, "captured", 19.0, rows))
    assert q.flee and q.captured
    assert (q.first_trigger_s, q.first_trigger_distance_m) == (15.0, 9.0)  # protean counts: it leaves the task
    assert q.max_risk == 31.0
    assert (q.first_reading_s, q.first_reading_risk) == (6.0, 3.2)
    assert (q.drive_row_s, q.drive_row_distance_m, q.drive_row_risk) == (6.0, 18.0, 3.2)  # the logs' way: the same row
    later = fidelity.quantities(Encounter("A", 1, "captured", 19.0, rows, drive_start_s=6.5))
    assert (later.drive_row_s, later.drive_row_distance_m, later.drive_row_risk) == (7.0, 17.0, 3.6)
    assert q.episodes == 3
    assert q.goal_end_s is None  # captured: not a delivery


def test_quantities_of_an_encounter_that_never_leaves_its_task():
    rows = _rows((0.0, "goal", None, None), (4.0, "goal", 8.0, None), (9.0, "goal", 6.0, None))
    q = fidelity.quantities(Encounter("C", 2, "goal", 23.0, rows))
    assert not q.flee and not q.captured
    assert q.first_trigger_s is None and q.first_trigger_distance_m is None
    assert q.max_risk is None and q.first_reading_risk is None
    assert q.first_reading_s == 4.0
    assert q.episodes == 0
    assert q.goal_end_s == 23.0


# ------------------------------------------------------------------ our side: decision traces


def _decision(t, behaviour, risk, own, threats):
    return {"kind": "decision", "t": t, "risk": risk, "behaviour": behaviour, "own": own, "threats": threats,
            "factors": {}, "intents": []}


def test_rows_from_a_hand_made_trace_keep_whole_seconds_and_the_3d_distance():
    drone = {"drone": [3.0, 4.0, -1.7]}
    trace = [
        {"kind": "encounter", "t": 0.0},
        _decision(0.0, "goal", 0.0, [0.0, 0.0, 0.0], {}),
        _decision(0.5, "goal", 0.2, [0.0, 0.0, 0.0], drone),  # between whole seconds: not a row
        _decision(1.0, "goal", 21.0, [0.0, 0.0, 0.0], drone),
        _decision(2.0000000001, "flee", 22.0, [0.0, 0.0, 0.0], drone),  # the grid's rounding error
        _decision(2.9, "protean", 35.0, [0.0, 0.0, 0.0], drone),  # a flicker between rows is not seen
        _decision(3.0, "flee", 23.0, [0.5, 0.0, 0.0], {"drone": [3.5, 4.0, -1.7]}),
        _decision(4.0, "done", 23.0, [0.5, 0.0, 0.0], drone),  # after the end: not a row
        {"kind": "outcome", "t": 4.0, "outcome": "goal"},
    ]
    rows = fidelity.rows_from_trace(trace)
    distance = math.sqrt(3.0**2 + 4.0**2 + 1.7**2)
    assert [(r.t, r.behaviour) for r in rows] == [(0.0, "goal"), (1.0, "goal"), (2.0, "flee"), (3.0, "flee")]
    assert rows[0].distance_m is None
    assert [r.distance_m for r in rows[1:]] == pytest.approx([distance, distance, distance])
    q = fidelity.quantities(Encounter("A", 0, "goal", 4.0, rows))
    assert (q.first_reading_s, q.first_reading_risk) == (1.0, 21.0)
    assert (q.first_trigger_s, q.max_risk, q.episodes) == (2.0, 23.0, 1)


def test_our_encounters_are_traced_for_a_and_b_only():
    from sim.campaign import load_campaign
    from sim.scenarios import generate

    config = str(ROOT / "config/campaigns/paper.toml")
    campaign = load_campaign(config, sets=3)
    scenario = generate(campaign.seed, 2, campaign.world_for("persistent"))
    first_reading = max(scenario.first_reading_s, scenario.drone_launch_s)  # a drone on the ground is not read
    a = fidelity.our_encounter((config, 3, 2, "A"))
    c = fidelity.our_encounter((config, 3, 2, "C"))
    assert a.rows and all(r.t == int(r.t) for r in a.rows)
    q = fidelity.quantities(a)
    assert first_reading <= q.first_reading_s < first_reading + 1.0
    assert a.drive_start_s == scenario.rover_start_s and a.drive_start_s <= q.drive_row_s < a.drive_start_s + 1.0
    assert c.rows == () and c.end_s == int(c.end_s)


# ------------------------------------------------------------------ the logs


def _run(config="A", run=1, outcome="goal", end_time=21.0, steps=None, **extra):
    if steps is None:
        steps = [[0.0, "move_to_goal", 0.0, 0.0], [5.0, "move_to_goal", 12.0, 9.0], [14.0, "flee", 6.0, 20.5],
                 [15.0, "flee", 5.5, 21.0], [16.0, "move_to_goal", 6.0, 10.0]]
    return {"config": config, "run": run, "outcome": outcome, "end_time": end_time, "steps": steps, **extra}


def test_reads_a_tiny_hand_made_log(tmp_path):
    path = tmp_path / "runs.json"
    c_steps = [[0.0, "move_to_goal", 0.0, None], [3.0, "move_to_goal", 9.0, None]]
    path.write_text(json.dumps({"runs": [
        _run(outcome="captured", drone_capture_kind="startup_zero_only"),
        _run(config="C", run=1, end_time=28.0, steps=c_steps),
    ]}))
    a, c = fidelity.read_logs(path)
    assert (a.configuration, a.index, a.outcome, a.end_s, a.startup_capture) == ("A", 1, "captured", 21.0, True)
    assert a.rows[0] == Row(0.0, "goal", None, 0.0)  # move_to_goal is the task; distance 0 is no reading
    assert a.rows[2] == Row(14.0, "flee", 6.0, 20.5)
    qa, qc = fidelity.quantities(a), fidelity.quantities(c)
    assert (qa.first_trigger_s, qa.first_trigger_distance_m, qa.max_risk, qa.episodes) == (14.0, 6.0, 21.0, 1)
    assert (qa.first_reading_s, qa.first_reading_risk, qa.captured) == (5.0, 9.0, True)
    assert (qc.goal_end_s, qc.max_risk, qc.first_reading_s) == (28.0, None, 3.0)
    assert not c.startup_capture


@pytest.mark.parametrize(("content", "says"), [
    ('{"runs": [{"config": "A", "run": 1, "outcome": "goal", "end_ti', "not valid JSON"),  # cut off
    ("", "not valid JSON"),
    ('{"source": "x"}', "no list of runs"),
    (json.dumps({"runs": [_run(), 5]}), "runs[1]: not an object"),
    (json.dumps({"runs": [{k: v for k, v in _run().items() if k != "steps"}]}), "runs[0]: missing steps"),
    (json.dumps({"runs": [_run(steps=[[0.0, "move_to_goal", 0.0, 0.0], [1.0, "dance", 3.0, 1.0]])]}),
     "runs[0].steps[1]"),
    (json.dumps({"runs": [_run(steps=[[0.0, "move_to_goal", 0.0]])]}), "runs[0].steps[0]"),
    (json.dumps({"runs": [_run(end_time="soon")]}), "runs[0]: run or end_time is not a number"),
])
def test_a_malformed_log_is_refused_naming_the_file(tmp_path, content, says):
    path = tmp_path / "broken.json"
    path.write_text(content)
    with pytest.raises(fidelity.LogError) as error:
        fidelity.read_logs(path)
    assert str(path) in str(error.value) and says in str(error.value)


def test_a_missing_log_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "nowhere.json"
    with pytest.raises(fidelity.LogError, match="nowhere.json: cannot read"):
        fidelity.read_logs(path)


def test_the_shipped_logs_give_the_authors_own_summaries():
    """Each run's quantities, worked out from its rows, equal the summary fields stored beside them."""
    runs = json.loads(DATA.read_text())["runs"]
    encounters = fidelity.read_logs(DATA)
    assert [e.configuration for e in encounters].count("A") == 150 and len(encounters) == 450
    for run, encounter in zip(runs, encounters):
        q = fidelity.quantities(encounter)
        assert q.first_trigger_s == run["first_trigger_time"]
        assert q.first_trigger_distance_m == run["first_trigger_distance"]
        assert q.max_risk == run["max_risk"]
        assert q.first_reading_s == run["initial_distance_time"]
        assert q.episodes == sum(run["behaviour_episodes"].values())
        assert q.flee == (run["behaviour_episodes"]["flee"] > 0)
        assert q.captured == (run["outcome"] == "captured")


def test_the_last_line_is_one_json_object_in_the_issues_shape(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["fidelity.py", "--sets", "2", "--workers", "1"])
    fidelity.main()
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads(lines[-1])
    for name in ("A", "B"):
        assert set(result[name]) == {"flee", "captured", "first_trigger_s", "max_risk", "first_trigger_distance_m",
                                     "episodes"}
        assert set(result[name]["max_risk"]) == {"ours", "logs", "ks"}
        assert len(result[name]["max_risk"]["logs"]) == 3
    assert set(result["C"]) == {"captured", "goal_end_s"}
    assert result["sets"] == 2 and result["wall_s"] >= 0
    assert any("time of the first distance reading" in line for line in lines)
