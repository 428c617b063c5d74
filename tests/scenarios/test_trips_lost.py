"""Which trips a policy loses (scenarios.trips_lost): the count by hand and bad input; on a real
search's run files in tests/scenarios/test_fleet_search.py (it shares that module's SUMO days)."""
from __future__ import annotations

import pandas as pd
import pytest

from scenarios.trips_lost import lost_table, main


def _trips(rows):
    return pd.DataFrame(rows, columns=["traffic", "sweep", "policy", "variant", "fleet_buses", "seed", "trip_id",
                                       "line_id", "planned_departure_s", "status", "departure_delay_s"])


def test_lost_and_late_are_counted_per_seed_and_fleet():
    t = _trips([("heavy", "s", "dynamic", "", 15, 1, "X1_7", "X1", 26400.0, "cancelled", float("nan")),
                ("heavy", "s", "dynamic", "", 15, 2, "X1_7", "X1", 26400.0, "served", 181.0),
                ("heavy", "s", "dynamic", "", 15, 3, "X1_7", "X1", 26400.0, "stranded", 0.0),
                ("heavy", "s", "dynamic", "", 15, 4, "X1_7", "X1", 26400.0, "served", 180.0),  # not > 3 min
                ("heavy", "s", "dynamic", "", 16, 1, "X1_7", "X1", 26400.0, "served", 0.0),
                ("heavy", "s", "static", "", 15, 1, "X1_7", "X1", 26400.0, "not_served", 0.0)])
    table = lost_table(t).set_index(["policy", "fleet_buses"])
    assert table.loc[("dynamic", 15), ["seeds", "seeds_lost", "seeds_late_3min"]].tolist() == [4, 2, 1]
    assert table.loc[("dynamic", 16), ["seeds", "seeds_lost", "seeds_late_3min"]].tolist() == [1, 0, 0]
    # SUMO's teleport (not_served) is not the policy's loss, as the search does not hold it against a day
    assert table.loc[("static", 15), ["seeds", "seeds_lost", "seeds_late_3min"]].tolist() == [1, 0, 0]


@pytest.mark.parametrize("args, problem", [
    (["{tmp}/nowhere"], "not a directory"),
    (["{tmp}"], "no finished runs"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, problem):
    assert main([a.format(tmp=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and problem in err[0]
