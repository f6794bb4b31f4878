"""Success criteria counted on a hand-made set of outcomes (docs/paper-model.md, "Success criteria")."""

from sim.metrics import EncounterResult, format_tables, tables


def r(k, config, outcome, final, triggered=()):
    return EncounterResult(k, "persistent", config, outcome, 30.0, final, 1.0, {b: 10.0 for b in triggered})


RESULTS = [
    # set 0: C reaches the goal; A is captured (relative failure); B reaches it farther away
    r(0, "C", "goal", 5.0), r(0, "A", "captured", 1.8, ["flee", "refuge"]), r(0, "B", "goal", 6.0, ["flee"]),
    # set 1: C is captured; A reaches the goal (relative success); B times out closer than C
    r(1, "C", "captured", 1.7), r(1, "A", "goal", 9.0, ["flee", "protean"]), r(1, "B", "timeout", 1.6, ["flee"]),
    # set 2: all reach the goal; A equal distance (not increased); B no behaviour
    r(2, "C", "goal", 4.0), r(2, "A", "goal", 4.0, ["flee"]), r(2, "B", "goal", 4.5),
]


def test_table_two_counts():
    cells = tables(RESULTS)["persistent"]
    a, b, c = cells["A"], cells["B"], cells["C"]
    assert (a["goal_reached"], a["captured"], a["inconclusive"]) == (2, 1, 0)
    assert (b["goal_reached"], b["captured"], b["inconclusive"]) == (2, 0, 1)
    assert (c["goal_reached"], c["captured"], c["inconclusive"]) == (2, 1, 0)
    assert a["distance_increased"] == [1, 2]  # set 1 (9 > 1.7); set 2 ties; set 0 was captured
    assert b["distance_increased"] == [2, 3]  # sets 0 and 2; set 1 is closer than C
    assert a["relative_success"] == [1, 1] and b["relative_success"] == [0, 1]
    assert a["relative_failure"] == [1, 2] and b["relative_failure"] == [0, 2]
    assert c["distance_increased"] is None and c["relative_success"] is None


def test_table_three_counts():
    cells = tables(RESULTS)["persistent"]
    assert cells["A"]["triggered"] | {} == {"flee": 3, "protean": 1, "refuge": 1, "thanatosis": 0, "autotomy": 0, "evade": 0, "none": 0}
    assert cells["B"]["triggered"]["flee"] == 2 and cells["B"]["triggered"]["none"] == 1


def test_formatted_tables_show_ours_beside_the_papers():
    text = format_tables(tables(RESULTS))
    row = next(line for line in text.splitlines() if line.strip().startswith("Rover was captured"))
    assert row.split()[-6:] == ["1", "32", "0", "12", "1", "11"]
