"""Re-reading stored walks with the confirm-below rule: on real CSV files, and bad input."""
from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from ecp.errors import InputError
from scenarios.fleet_reread import comparison, comparisons, main, read_runs, reread

# round 10's seed-4 walk of the two-plug day (docs/fair_results/sumo_heavy_round10_runs.csv):
# one spare, start 13, reliable at 8-12 and 14, a bus stranded at 13 and at 7
SEED4 = [(7, False), (8, True), (9, True), (10, True), (11, True), (12, True), (13, False), (14, True)]


def _table(tmp: Path, rows, name="runs.csv", **extra) -> Path:
    df = pd.DataFrame([dict(policy=p, seed=s, fleet_total=f, reliable=ok, **extra) for p, s, f, ok in rows])
    path = tmp / name
    df.to_csv(path, index=False)
    return path


def test_the_confirmed_walk_asks_for_the_fleet_under_the_one_below(tmp_path):
    rows = [("risk", 4, f, ok) for f, ok in SEED4] + [("risk", 5, 13, False), ("risk", 5, 14, True)]
    t = reread(read_runs([_table(tmp_path, rows)]), 13, 16, confirm_below=2).set_index("seed")
    assert (t.at[4, "plain_status"], t.at[4, "plain_fleet"]) == ("found", 14)
    assert (t.at[4, "confirmed_status"], t.at[4, "confirmed_fleet"]) == ("needs", 6)
    assert (t.at[5, "confirmed_status"], t.at[5, "confirmed_fleet"]) == ("needs", 12)
    assert t.at[4, "fleets_run"] == "7x 8 9 10 11 12 13x 14"
    # once the fleet it asked for is in the table (unreliable), the walk stands at 8
    more = _table(tmp_path, [("risk", 4, 6, False)], "more.csv")
    t = reread(read_runs([_table(tmp_path, rows), more]), 13, 16, confirm_below=2).set_index("seed")
    assert (t.at[4, "confirmed_status"], t.at[4, "confirmed_fleet"]) == ("found", 8)


def test_groups_and_not_reached(tmp_path):
    rows = [("static", 1, f, False) for f in (13, 14, 15, 16)]
    path = _table(tmp_path, rows, plugs=2, traffic="heavy")
    t = reread(read_runs([path]), 13, 16)
    assert t[["plugs", "traffic", "plain_status", "confirmed_status"]].values.tolist() == \
        [[2, "heavy", "not reached", "not reached"]]


def test_the_command_writes_the_table(tmp_path, capsys):
    path = _table(tmp_path, [("risk", 4, f, ok) for f, ok in SEED4])
    assert main([str(path), "--start-fleet", "13", "--top-fleet", "16", "--out", str(tmp_path / "o.csv")]) == 0
    assert pd.read_csv(tmp_path / "o.csv")["confirmed_fleet"].tolist() == [6]
    assert "needs" in capsys.readouterr().out


@pytest.mark.parametrize("content, flags, problem", [
    ("policy,seed,fleet_total\nrisk,1,13\n", [], "no column 'reliable'"),
    ("policy,seed,fleet_total,reliable\nrisk,1,13,maybe\n", [], "column 'reliable' must be True or False"),
    ("policy,seed,fleet_total,reliable\nrisk,1,13,True\nrisk,1,13,False\n", [], "two rows that disagree"),
    ("policy,seed,fleet_total,reliable\nrisk,1,13,True\nrisk,1,13,True\nrisk,1,13,False\nrisk,1,13,False\n", [],
     "two rows that disagree"),
    ("policy,seed,fleet_total,reliable\nrisk,1,13,True\n", ["--confirm-below", "0"], "--confirm-below: expected"),
    ("policy,seed,fleet_total,reliable\nrisk,1,13,True\n", ["--start-fleet", "17"], "--start-fleet/--top-fleet"),
    ("policy,seed,fleet_total,reliable\nrisk,1,13,True\n", ["--max-late-3min", "-1"], "--max-late-3min: expected"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, content, flags, problem):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    args = [str(path), "--start-fleet", "13", "--top-fleet", "16"] + flags
    if "--start-fleet" in flags:
        args = [str(path), "--top-fleet", "16"] + flags
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and problem in err


def test_reliable_follows_from_cancellations_and_strandings(tmp_path):
    path = tmp_path / "runs.csv"
    path.write_text("policy,seed,fleet_total,trips_cancelled,stranded_buses\n"
                    "static,1,13,1,0\nstatic,1,14,0,0\nstatic,1,12,0,1\n")
    assert read_runs([path]).sort_values("fleet_total")["reliable"].tolist() == [False, False, True]


def test_a_lateness_bound_decides_the_verdict_again(tmp_path):
    # a stored "reliable" column is decided again: 16 is reliable by cancellations alone but has
    # two departures more than 3 min late
    path = tmp_path / "runs.csv"
    path.write_text("policy,seed,fleet_total,trips_cancelled,stranded_buses,late_departures_3min,reliable\n"
                    "hold,1,15,1,0,4,False\nhold,1,16,0,0,2,True\nhold,1,17,0,0,0,True\n")
    verdict = lambda n: read_runs([path], n).sort_values("fleet_total")["reliable"].tolist()
    assert verdict(None) == [False, True, True] and verdict(2) == [False, True, True]
    assert verdict(1) == verdict(0) == [False, False, True]
    t = reread(read_runs([path], 0), 16, 18, confirm_below=2).iloc[0]
    assert (t.plain_status, t.plain_fleet, t.confirmed_status, t.confirmed_fleet) == ("found", 17, "found", 17)
    lacking = tmp_path / "lacking.csv"
    lacking.write_text("policy,seed,fleet_total,reliable\nhold,1,15,True\n")
    with pytest.raises(InputError, match="no column 'trips_cancelled'.*--max-late-3min"):
        read_runs([lacking], 0)


def test_tables_that_group_differently_are_bad_input(tmp_path, capsys):
    # a table without the plugs column would be pooled with both plug counts of another
    a = _table(tmp_path, [("risk", 1, 13, True)], "a.csv", plugs=2)
    b = _table(tmp_path, [("risk", 1, 12, False)], "b.csv")
    assert main([str(a), str(b), "--start-fleet", "13", "--top-fleet", "16"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "b.csv: no column 'plugs'" in err


def test_a_missing_file_is_bad_input(tmp_path, capsys):
    assert main([str(tmp_path / "none.csv"), "--start-fleet", "13", "--top-fleet", "16"]) == 2
    assert "none.csv: no such file" in capsys.readouterr().err


def test_the_comparison_counts_the_confirmed_walks_against_static(tmp_path):
    rows = ([("static", 1, f, f >= 9) for f in range(7, 14)] + [("dynamic", 1, f, f >= 8) for f in range(6, 14)]
            + [("static", 2, f, False) for f in (13, 14, 15, 16)] + [("dynamic", 2, f, f != 12) for f in (11, 12, 13)])
    t = reread(read_runs([_table(tmp_path, rows)]), 13, 16, confirm_below=2)
    c = comparison(t).iloc[0]
    # seed 1: 8 against 9, fewer; seed 2: static never reliable, dynamic still needs 10: undecided
    assert (c.policy, c.fewer, c.same, c.more, c.undecided) == ("dynamic", 1, 0, 0, 1)
    assert comparison(t[t.policy == "dynamic"]).empty


def test_the_dispatchers_are_compared_with_no_predictions_too(tmp_path, capsys):
    """Without static walks (a held-out check of the predictions, round 25) the re-read still
    says what the predictions add, as the search's fleet_comparison.csv does."""
    rows = ([("dynamic_no_predictions", s, f, f >= 15) for s in (1, 2) for f in range(12, 18)]
            + [("dynamic", 1, f, f >= 13) for f in range(11, 18)] + [("dynamic", 2, f, f >= 16) for f in range(13, 18)])
    path = _table(tmp_path, rows)
    t = reread(read_runs([path]), 17, 17, confirm_below=2)
    c = comparisons(t).iloc[0]
    assert (c.policy, c.against, c.fewer, c.same, c.more, c.undecided) == ("dynamic", "dynamic_no_predictions", 1, 0, 1, 0)
    assert main([str(path), "--start-fleet", "17", "--top-fleet", "17"]) == 0
    assert "dynamic_no_predictions" in capsys.readouterr().out.splitlines()[-1]
    only = _table(tmp_path, [r for r in rows if r[0] == "dynamic"], name="only.csv")
    assert main([str(only), "--start-fleet", "17", "--top-fleet", "17"]) == 0
    assert "no policy to compare against" in capsys.readouterr().out
