"""The SUMO fleet search: its walk, its bad input, and real searches on the default day.

The SUMO day is the default scenario cut at 06:20 (4 trips, all four on the road at 06:15, so
3 buses without a spare cannot serve them and 4 can), static mode only, planned on the ECP: two
searches and one reuse check cost three SUMO days in all.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios.fleet_search import (chains_of, fleet_comparison, fleets_table, main, next_fleet, plot_fleets,
                                    reliable)
from scenarios.sweep import load_sweep, read_results
from scenarios.trips_lost import main as trips_lost

DAY = """
[sweep]
name = "{name}"
base = "default"
seeds = [1]
until = "06:20"
modes = {modes}
{extra}
[grid]
{grid}

[set]
"fleet.spares" = 0
"outputs.trace_every_s" = 30.0
"planning.energy_source" = "ecp"  # no planning history: one SUMO day per run
"""


def _file(tmp: Path, name: str, grid: str = 'traffic = ["light"]', extra: str = "",
          modes: str = '["static"]') -> Path:
    path = tmp / f"{name}.toml"
    path.write_text(DAY.format(name=name, grid=grid, extra=extra, modes=modes))
    return path


def _walk(threshold, start: int, lowest: int, highest: int, confirm_below: int = 1) -> tuple[int | None, list[int]]:
    """Run a walk on a day reliable from ``threshold`` buses on, or by ``threshold(b)``."""
    ok = threshold if callable(threshold) else (lambda b: b >= threshold)
    known, visited = {}, []
    while True:
        b, done = next_fleet(known, start, lowest, highest, confirm_below)
        if done:
            return b, visited
        assert b not in known and lowest <= b
        known[b] = ok(b)
        visited.append(b)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 8), st.integers(0, 10), st.integers(1, 12), st.integers(0, 6))
def test_the_walk_finds_a_monotone_threshold(lowest, threshold, start_off, extra):
    start = lowest + start_off % 5
    highest = start + extra
    smallest, visited = _walk(threshold, start, lowest, highest)
    expected = max(threshold, lowest) if threshold <= highest else None
    assert smallest == expected
    assert visited[0] == start and len(visited) <= abs(start - (expected or highest)) + 2


@settings(max_examples=300, deadline=None)
@given(st.lists(st.booleans(), min_size=12, max_size=12), st.integers(1, 4), st.integers(0, 6),
       st.integers(0, 5))
def test_confirming_below_never_stops_above_a_reliable_fleet_it_was_told_to_check(
        pattern, lowest, start_off, extra):
    # any reliability by fleet, monotone or not (pattern[b - 1] for fleet b)
    ok = lambda b: b > len(pattern) or pattern[b - 1]  # noqa: E731
    start = lowest + start_off
    highest = start + extra
    plain, seen1 = _walk(ok, start, lowest, highest, 1)
    confirmed, seen2 = _walk(ok, start, lowest, highest, 2)
    assert set(seen1) <= set(seen2) and seen2[:len(seen1)] == seen1   # the plain walk, then more
    if plain is None:
        assert confirmed is None and seen2 == seen1
        return
    assert ok(confirmed) and confirmed <= plain
    for below in (confirmed - 1, confirmed - 2):   # both run and unreliable, or below the lowest
        assert below < lowest or (below in seen2 and not ok(below))
    if all(ok(b) == (b >= plain) for b in range(lowest, highest + 1)):   # monotone: one run more at most
        assert confirmed == plain and len(seen2) <= len(seen1) + 1


def test_confirming_below_finds_the_fleets_under_a_chance_stranding():
    # docs/fair.md round 10, seed 4: reliable at 8-12, one bus stranded at 13, reliable at 14
    ok = lambda b: 8 <= b <= 12 or b >= 14  # noqa: E731
    assert _walk(ok, 13, 1, 15, 1) == (14, [13, 14])
    assert _walk(ok, 13, 1, 15, 2) == (8, [13, 14, 12, 11, 10, 9, 8, 7, 6])
    assert _walk(ok, 13, 1, 15, 3)[0] == 8
    assert next_fleet({12: True, 11: False}, 12, 1, 17, 2) == (10, False)
    assert next_fleet({12: True, 11: False, 10: False}, 12, 1, 17, 2) == (12, True)
    assert next_fleet({12: True, 11: False}, 12, 11, 17, 2) == (12, True)   # 10 is below the lowest


def test_the_walk_by_hand():
    assert next_fleet({}, 12, 1, 17) == (12, False)
    assert next_fleet({12: False}, 12, 1, 17) == (13, False)
    assert next_fleet({12: False, 13: True}, 12, 1, 17) == (13, True)
    assert next_fleet({12: True}, 12, 1, 17) == (11, False)
    assert next_fleet({12: True, 11: False}, 12, 1, 17) == (12, True)
    assert next_fleet({12: True}, 12, 12, 17) == (12, True)       # reliable at the lowest
    assert next_fleet({12: False, 13: False}, 12, 1, 13) == (None, True)   # not reached


def _day(served: int, cancelled: int = 0, stranded: int = 0, late: int = 0) -> dict:
    return dict(mode="static", trips_planned=4, trips_served=served, trips_cancelled=cancelled,
                stranded_buses=stranded, late_departures_3min=late, net_charging_cost_eur=10.0)


def test_the_table_tells_found_not_reached_and_unfinished(tmp_path):
    sweep = load_sweep(_file(tmp_path, "day"))
    found, missed, open_ = (chains_of(sweep, 3, 1)[0] for _ in range(3))
    found.results = {3: [_day(3, cancelled=1)], 4: [_day(4)]}
    missed.results = {3: [_day(3, cancelled=1)], 4: [_day(4, stranded=1)]}
    open_.results = {3: [_day(3, cancelled=1)]}
    t = fleets_table([found, missed, open_])
    assert t["search"].tolist() == ["found", "not reached", "unfinished"]
    assert t["smallest_fleet"].iloc[0] == 4 and t["smallest_fleet"].iloc[1:].isna().all()
    assert t["top_fleet"].tolist() == [4, 4, 4] and t["cancelled_at_start"].tolist() == [1, 1, 1]


def test_a_trip_sumo_did_not_let_finish_is_counted_not_held_against_the_day(tmp_path):
    # in SUMO a bus stuck past the time-to-teleport is moved on and its trip is not served: the
    # same trip at every fleet of a seed, so it must not push the search up
    ch = chains_of(load_sweep(_file(tmp_path, "day")), 3, 1)[0]
    ch.results = {2: [_day(2, cancelled=1)], 3: [_day(3)]}
    t = fleets_table([ch])
    assert t["search"].iloc[0] == "found" and t["smallest_fleet"].iloc[0] == 3
    assert t["not_served_at_smallest"].iloc[0] == 1
    ch.results = {3: [_day(4, stranded=1)], 4: [_day(3, stranded=1)]}
    assert fleets_table([ch])["search"].iloc[0] == "not reached"


def test_a_lateness_bound_walks_past_the_late_fleets(tmp_path):
    # a dispatcher that holds trips instead of cancelling them: reliable by the plain rule at 2,
    # but 3 and 1 departures more than 3 min late at 2 and 3 buses
    days = {1: [_day(3, cancelled=1)], 2: [_day(4, late=3)], 3: [_day(4, late=1)], 4: [_day(4)]}
    sweep = load_sweep(_file(tmp_path, "day"))
    rows = []
    for bound in (None, 3, 1, 0):
        ch = chains_of(sweep, 2, 2, max_late_3min=bound)[0]
        ch.results = dict(days)
        rows.append(fleets_table([ch]).iloc[0])
    assert [r.smallest_fleet for r in rows] == [2, 2, 3, 4]
    assert [r.late_3min_at_smallest for r in rows] == [3, 3, 1, 0]
    assert pd.isna(rows[0].max_late_3min) and rows[3].max_late_3min == 0
    assert reliable(_day(4, late=2), 2) and not reliable(_day(4, late=3), 2) and reliable(_day(4, late=9))


def test_the_comparison_keeps_the_seeds_a_policy_never_made():
    nan = float("nan")
    rows = [  # seed: (static, dynamic) as (search, smallest)
        (1, ("found", 15), ("found", 14)),              # fewer
        (2, ("not reached", nan), ("found", 16)),       # fewer: static is above its top, 16
        (3, ("not reached", nan), ("not reached", nan)),  # undecided
        (4, ("found", 13), ("found", 13)),              # same
        (5, ("found", 12), ("not reached", nan)),       # more
        (6, ("unfinished", nan), ("found", 12)),        # undecided
    ]
    fleets = pd.DataFrame([dict(policy=p, traffic="heavy", seed=seed, search=r[0], smallest_fleet=r[1], top_fleet=16)
                           for seed, st_, dy in rows for p, r in (("static", st_), ("dynamic", dy))])
    c = fleet_comparison(fleets).iloc[0]
    assert (c.policy, c.n_seeds, c.fewer, c.same, c.more, c.undecided) == ("dynamic", 6, 2, 1, 1, 2)
    assert c.sign_test_p == pytest.approx(1.0)   # 2 against 1 is no evidence


@pytest.mark.parametrize("grid, problem", [
    ('"fleet.buses" = [3, 4]', "fleet.buses: the fleet search sets it"),
    ('"chargers.power_kw" = [150.0, 300.0]', "pairs only over traffic and dynamic.use_predictions"),
])
def test_bad_sweep_files_exit_2_with_one_line(tmp_path, capsys, grid, problem):
    assert main([str(_file(tmp_path, "bad", grid)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and problem in err and "bad.toml" in err


@pytest.mark.parametrize("flags, problem", [
    (["--traffic", "heavy"], "--traffic: 'heavy' is in none of the sweep files (they have: light)"),
    (["--seeds", "1", "7"], "--seeds: 7 is in none of the sweep files (they have: 1)"),
])
def test_a_filter_no_file_has_is_bad_input(tmp_path, capsys, flags, problem):
    assert main([str(_file(tmp_path, "day")), *flags, "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == f"error: {problem}"


def test_two_files_of_one_policy_name_are_bad_input(tmp_path, capsys):
    # the same policy in two files would mix two days in one row of the tables
    args = [str(_file(tmp_path, "a")), str(_file(tmp_path, "b")), "--out", str(tmp_path / "o")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "b.toml: policy 'static' is also" in err and "[sweep] policy" in err


@pytest.mark.parametrize("policy, modes, problem", [
    ('"a/b"', '["static"]', "[sweep] policy: expected a plain name"),
    ('"x"', '["static", "dynamic"]', "names the policy of a one-mode file"),
])
def test_a_bad_policy_name_is_bad_input(tmp_path, capsys, policy, modes, problem):
    path = _file(tmp_path, "p", extra=f"policy = {policy}", modes=modes)
    assert main([str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and problem in err and "p.toml" in err


def test_confirm_below_must_be_positive(tmp_path, capsys):
    assert main([str(_file(tmp_path, "day")), "--confirm-below", "0", "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == "error: --confirm-below: expected an integer >= 1, got 0"


def test_a_negative_lateness_bound_is_bad_input(tmp_path, capsys):
    assert main([str(_file(tmp_path, "day")), "--max-late-3min", "-1", "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == "error: --max-late-3min: expected an integer >= 0, got -1"


def test_reuse_must_be_a_sweep_directory(tmp_path, capsys):
    assert main([str(_file(tmp_path, "day")), "--reuse", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "--reuse" in capsys.readouterr().err


@pytest.fixture(scope="module")
def searched(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("search")
    day, out = _file(tmp, "day"), tmp / "out"
    assert main([str(day), "--start-buses", "3", "--max-extra", "2", "--workers", "1", "--out", str(out)]) == 0
    return day, out


@pytest.mark.sumo
def test_search_up_stops_at_the_first_reliable_fleet(searched, capsys):
    day, out = searched
    fleets = pd.read_csv(out / "fleets.csv")
    row = fleets.iloc[0]
    assert (row.policy, row.seed, row.start_fleet, row.smallest_fleet) == ("static", 1, 3, 4)
    assert row.fleets_run == "3 4" and row.cancelled_at_start > 0 and row.search == "found"
    assert (out / "fleets.png").stat().st_size > 10_000
    assert pd.read_csv(out / "blocking_trips.csv").empty  # the search ended
    # the verdicts stand on the run files a sweep reader sees
    summary, _, _ = read_results(out / "day")
    by_fleet = summary.set_index("fleet.buses")
    assert by_fleet.loc[3, "trips_cancelled"] + by_fleet.loc[3, "stranded_buses"] > 0
    assert by_fleet.loc[4, ["trips_cancelled", "stranded_buses"]].sum() == 0
    assert (by_fleet["trips_planned"] == 4).all()
    assert pd.read_csv(out / "paired.csv").query("column == 'smallest_fleet'")["diff_vs_static"].eq(0).all()


@pytest.mark.sumo
def test_search_down_reuses_finished_runs(searched, capsys):
    day, out = searched
    capsys.readouterr()
    assert main([str(day), "--start-buses", "5", "--max-extra", "0", "--workers", "1", "--out", str(out)]) == 0
    text = capsys.readouterr()
    counts = json.loads(text.out.strip().splitlines()[-1])
    assert (counts["runs"], counts["reused"]) == (1, 2)   # 5 is new; 4 and 3 were on disk
    row = pd.read_csv(out / "fleets.csv").iloc[0]
    assert (row.start_fleet, row.smallest_fleet, row.fleets_run) == (5, 4, "3 4 5")


@pytest.mark.sumo
def test_confirming_below_runs_the_fleet_under_the_one_below(searched, tmp_path, capsys):
    day, out = searched
    capsys.readouterr()
    # 3 + 0 cancels, 4 + 0 is reliable: the plain walk ends at 4; confirming two below runs 2 + 0
    assert main([str(day), "--start-buses", "3", "--max-extra", "2", "--confirm-below", "2",
                 "--reuse", str(out / "day"), "--workers", "1", "--out", str(tmp_path / "o")]) == 0
    counts = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (counts["runs"], counts["reused"]) == (1, 2)
    row = pd.read_csv(tmp_path / "o" / "fleets.csv").iloc[0]
    assert (row.smallest_fleet, row.fleets_run, row.confirm_below) == (4, "2 3 4", 2)
    summary, _, _ = read_results(tmp_path / "o" / "day")
    two = summary.set_index("fleet.buses").loc[2]
    assert two["trips_cancelled"] + two["stranded_buses"] > 0   # the new run is a real, unreliable day


@pytest.mark.sumo
def test_reuse_takes_the_same_day_under_another_slug(searched, tmp_path, capsys):
    day, out = searched
    # another grid that resolves to the same scenario (the default uses the predictions)
    other = _file(tmp_path, "other", '"dynamic.use_predictions" = [true]')
    capsys.readouterr()
    assert main([str(other), "--start-buses", "3", "--max-extra", "2", "--reuse", str(out / "day"),
                 "--out", str(tmp_path / "o")]) == 0
    counts = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (counts["runs"], counts["reused"]) == (0, 2)
    assert pd.read_csv(tmp_path / "o" / "fleets.csv").iloc[0].smallest_fleet == 4


@pytest.mark.sumo
def test_a_named_policy_goes_by_its_name_in_every_table(searched, tmp_path, capsys):
    day, out = searched
    # the same day under a policy name (an ablation's file next to the policy it varies)
    named = _file(tmp_path, "named", extra='policy = "static_named"')
    capsys.readouterr()
    assert main([str(named), "--start-buses", "3", "--max-extra", "2", "--reuse", str(out / "day"),
                 "--out", str(tmp_path / "o")]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["runs"] == 0
    fleets = pd.read_csv(tmp_path / "o" / "fleets.csv")
    assert fleets["policy"].tolist() == ["static_named"] and fleets.iloc[0].smallest_fleet == 4


@pytest.mark.sumo
def test_a_search_that_does_not_end_names_the_trips_in_its_way(searched, capsys):
    day, out = searched
    # the 3-bus day is on disk: a search capped at 3 buses runs nothing and ends unreliable
    assert main([str(day), "--start-buses", "3", "--max-extra", "0", "--out", str(out)]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["runs"] == 0
    row = pd.read_csv(out / "fleets.csv").iloc[0]
    assert row.search == "not reached" and pd.isna(row.smallest_fleet) and row.top_fleet == 3
    blocking = pd.read_csv(out / "blocking_trips.csv")
    assert len(blocking) == row.cancelled_at_start + row.stranded_at_start > 0
    assert set(blocking["status"]) <= {"cancelled", "stranded"} and (blocking["fleet"] == 3).all()
    _, trips, _ = read_results(out / "day")
    lost = trips[trips["run_id"].str.startswith("traffic-light_buses-3_")]
    assert sorted(blocking["trip_id"]) == sorted(lost.loc[lost["status"].isin(["cancelled", "stranded"]), "trip_id"])


def test_the_plot_names_each_policys_own_top_fleet(tmp_path):
    """Joined searches stop at different fleets: a walk not reached says up to where it ran."""
    rows = [("static", 1, "found", 21.0, 24), ("static", 2, "not reached", float("nan"), 24),
            ("dynamic", 1, "found", 16.0, 20), ("dynamic", 2, "not reached", float("nan"), 20)]
    fleets = pd.DataFrame(rows, columns=["policy", "seed", "search", "smallest_fleet", "top_fleet"]).assign(
        traffic="congested")
    labels = plot_fleets(fleets, tmp_path / "fleets.png")
    assert "dynamic: not reliable up to 20 buses" in labels and "static: not reliable up to 24 buses" in labels
    assert (tmp_path / "fleets.png").stat().st_size > 10_000


@pytest.mark.parametrize("stem, buses", [("fair_fleet_congested_history", 20),
                                         ("fair_fleet_congested_history_static", 20),
                                         ("fair_fleet_two_plugs_history_fixed", 12),
                                         ("fair_fleet_one_plug_history", 19),
                                         ("fair_fleet_one_plug_history_no_predictions", 19),
                                         ("fair_fleet_congested_history_ratio_floor", 20),
                                         ("fair_fleet_one_plug_history_ratio_floor", 19),
                                         ("fair_fleet_one_plug_history_ratio_floor", 20),
                                         ("fair_fleet_one_plug_history_ratio_floor_no_predictions", 20),
                                         ("fair_fleet_congested_history_static", 21),
                                         ("fair_fleet_congested_history_ratio_floor", 21),
                                         ("fair_fleet_congested_history_p95_check", 21),
                                         ("fair_fleet_congested_history_p95_check_no_predictions", 21),
                                         ("fair_fleet_one_plug_history_p95_check", 20),
                                         ("fair_fleet_one_plug_history_p95_check_no_predictions", 20),
                                         ("fair_fleet_congested_history_hold", 21),
                                         ("fair_fleet_congested_history_hold_no_predictions", 21),
                                         ("fair_fleet_one_plug_history_hold", 20),
                                         ("fair_fleet_one_plug_history_hold_no_predictions", 20),
                                         ("fair_fleet_congested_history_p95_check_calibrated", 21),
                                         ("fair_fleet_one_plug_history_p95_check_calibrated", 20)])
def test_a_fixed_fleet_file_reuses_the_walks_runs(stem, buses):
    """The ``_atN`` files compare the policies at one fleet by running into the search's sweep
    directory: their run ids must be the ones the walk gives that fleet (docs/fair.md round 15)."""
    sweeps = Path(__file__).resolve().parents[2] / "scenarios" / "sweeps"
    at = next(sweeps.glob(f"{stem}_at{buses + 1}.toml"))
    walk = {(dict(c.base.point)["traffic"], c.base.seed): c.spec(buses).run_id
            for c in chains_of(load_sweep(sweeps / f"{stem}.toml"), buses, 0)}
    fixed = {(dict(r.point)["traffic"], r.seed): r.run_id for r in load_sweep(at).runs}
    assert len(fixed) == 10 and fixed == {k: walk[k] for k in fixed}


@pytest.mark.parametrize("stem, base, changed", [
    ("fair_fleet_congested_history_p95_check_calibrated", "fair_fleet_congested_history_p95_check",
     {"prediction_mode"}),
    ("fair_fleet_one_plug_history_p95_check_calibrated", "fair_fleet_one_plug_history_p95_check",
     {"prediction_mode"}),
    ("fair_fleet_congested_history_p95_check_calibrated_heldout",
     "fair_fleet_congested_history_p95_check_calibrated", set()),
    ("fair_fleet_congested_history_p95_check_no_predictions_heldout",
     "fair_fleet_congested_history_p95_check_no_predictions", set())])
def test_an_ablation_file_changes_only_what_it_says(stem, base, changed):
    """Round 18's files: the learned-mode walks differ from round 17's only in the prediction mode
    (the paper's there), the held-out walks from theirs only in the seeds (11-20 against 1-10)."""
    sweeps = Path(__file__).resolve().parents[2] / "scenarios" / "sweeps"
    new, old = load_sweep(sweeps / f"{stem}.toml"), load_sweep(sweeps / f"{base}.toml")
    level = dict(new.runs[0].point)["traffic"]   # the base file may run more levels
    a = new.runs[0].scenario
    b = next(r.scenario for r in old.runs if dict(r.point)["traffic"] == level)
    meta = {k for k in a["meta"] if a["meta"][k] != b["meta"][k]} - {"seed"}
    assert meta == changed and {k for k in a if k != "meta" and a[k] != b[k]} == set()
    if changed:
        assert (a["meta"]["prediction_mode"], b["meta"]["prediction_mode"]) == ("calibrated", "paper")
        assert new.seeds == old.seeds
    else:
        assert new.seeds == tuple(range(11, 21)) and old.seeds == tuple(range(1, 11))


@pytest.mark.sumo
def test_a_lateness_bound_reaches_the_tables_and_the_trips_in_the_way(searched, tmp_path, capsys):
    day, out = searched
    o = tmp_path / "o"
    assert main([str(day), "--start-buses", "3", "--max-extra", "0", "--max-late-3min", "0",
                 "--reuse", str(out / "day"), "--out", str(o)]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["runs"] == 0
    row = pd.read_csv(o / "fleets.csv").iloc[0]
    assert row.search == "not reached" and row.max_late_3min == 0
    _, trips, _ = read_results(out / "day")
    three = trips[trips["run_id"].str.startswith("traffic-light_buses-3_")]
    late = (three["status"] == "served") & (three["departure_delay_s"] > 180.0)
    lost = three["status"].isin(["cancelled", "stranded"]) | late
    blocking = pd.read_csv(o / "blocking_trips.csv")
    assert sorted(blocking["trip_id"]) == sorted(three.loc[lost, "trip_id"])
    assert (blocking["status"] == "late").sum() == late.sum()


def test_the_plot_title_states_the_lateness_bound():
    from scenarios.fleet_search import _late_rule
    rows = lambda *b: pd.DataFrame(dict(policy="p", max_late_3min=list(b)))
    assert _late_rule(rows(None, None)) == "" and _late_rule(pd.DataFrame(dict(policy=["p"]))) == ""
    assert _late_rule(rows(0, 0)) == ", no departure > 3 min late"
    assert _late_rule(rows(2, 0)) == ", at most 0 / 2 departures > 3 min late"


def test_with_a_lateness_bound_the_late_departures_are_in_the_way_too():
    from scenarios.fleet_search import _in_the_way
    trips = pd.DataFrame(dict(mode=["dynamic"] * 4 + ["static"], trip_id=list("abcde"),
                              status=["served", "served", "cancelled", "stranded", "served"],
                              departure_delay_s=[181.0, 180.0, float("nan"), 0.0, 900.0]))
    assert _in_the_way(trips, "dynamic", None)["trip_id"].tolist() == ["c", "d"]
    got = _in_the_way(trips, "dynamic", 0)
    assert got["trip_id"].tolist() == ["a", "c", "d"] and got["status"].tolist() == ["late", "cancelled", "stranded"]


@pytest.mark.sumo
def test_a_real_search_loses_its_trips_at_3_buses_only(searched, tmp_path, capsys):
    _, out = searched
    path = tmp_path / "lost.csv"
    assert trips_lost([str(out / "day"), "--out", str(path)]) == 0
    printed = capsys.readouterr().out
    table = pd.read_csv(path)
    _, trips, _ = read_results(out / "day")
    trips["fleet"] = trips["run_id"].str.extract(r"buses-(\d+)_")[0].astype(int)
    for fleet in (3, 4):
        run = trips[trips.fleet == fleet]
        lost = set(run.loc[run.status.isin(["cancelled", "stranded"]), "trip_id"])
        mine = table[table.fleet_buses == fleet]
        assert set(mine.loc[mine.seeds_lost > 0, "trip_id"]) == lost
        assert len(mine) == len(run) and (mine.policy == "static").all() and (mine.seeds == 1).all()
    assert table.loc[table.fleet_buses == 3, "seeds_lost"].sum() > 0
    assert table.loc[table.fleet_buses == 4, "seeds_lost"].sum() == 0
    assert "fleet.buses 3, day: static, seeds run: 1" in printed
    assert trips_lost([str(out / "day"), "--fleet", "4", "--out", str(path)]) == 0
    assert set(pd.read_csv(path).fleet_buses) == {4}
    # the same directory twice (as a walk and a re-walk that holds its runs): each day once
    assert trips_lost([str(out / "day"), str(out / "day"), "--out", str(path)]) == 0
    assert pd.read_csv(path).equals(table)


@pytest.mark.sumo
def test_a_fleet_never_run_is_bad_input(searched, capsys):
    _, out = searched
    assert trips_lost([str(out / "day"), "--fleet", "9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none of [9] was run (fleets run: 3, 4" in err[0]
