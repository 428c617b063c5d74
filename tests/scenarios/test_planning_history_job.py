"""[planning] energy_source = "history" in the main job: a cached history of ordinary SUMO days
with seeds disjoint from the evaluated day, planned and dispatched on (a real, short run)."""
import json
from pathlib import Path
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import pandas as pd
import pytest

from ecp.errors import InputError
from scenarios.app import prepare
from scenarios.config import default_scenario
from scenarios.planning_history import HISTORY_SEED_BASE, history_key, load_history
from scheduler.plan import StaticPlanConfig
from tests._scenarios import history_in_a_process
from scheduler.run import main

UNTIL = "06:06"  # X1 06:00, X2 06:05, X3 06:00


def scenario(**kw):
    # parked_power_kw 0: the planner takes the layover draw from the history
    return default_scenario().replace(**{"planning.energy_source": "history", "planning.history_days": 1,
                                         "planning.parked_power_kw": 0.0, **kw})


def test_history_is_simulated_once_then_read_from_the_cache():
    # the cache root is $EBUS_CACHE: the suite's temporary one (tests/conftest.py)
    first = prepare(scenario(), UNTIL)
    assert first.history["seeds"] == [HISTORY_SEED_BASE] and first.history["simulated_now_s"] > 0
    assert first.history["trips"] == 3
    again = prepare(scenario(seed=2), UNTIL)  # another seed: same history
    assert again.history["simulated_now_s"] == 0.0 and again.history["dir"] == first.history["dir"]
    # the plan is made on the history's percentiles, not the ECP's empty-road energies
    ecp = prepare(default_scenario().replace(**{"planning.energy_source": "ecp"}), UNTIL)
    e_hist = first.instance.timetable.column("planned_energy_j")
    assert not np.allclose(e_hist, ecp.instance.timetable.column("planned_energy_j"))
    assert first.plan.parked_power_w == pytest.approx(first.history["parked_power_w"])
    # another scenario (more trips) is another history
    assert history_key(scenario(), UNTIL) != history_key(scenario(), "06:20")
    assert history_key(scenario(), UNTIL) != history_key(scenario(**{"fleet.battery_kwh": 200.0}), UNTIL)


def test_the_dispatchers_ablations_share_one_history():
    """The history's days run the static plan, so a [dynamic] setting must not make a new one
    (each would cost minutes of SUMO days); what the static days do read still does."""
    base = history_key(scenario(), UNTIL)
    assert base == history_key(scenario(**{"dynamic.energy_margin": 1.0, "dynamic.use_predictions": False,
                                           "dynamic.min_energy_ratio": 1.0}), UNTIL)
    assert base != history_key(scenario(**{"scenario.ambient_temperature_c": -5.0}), UNTIL)
    assert base != history_key(scenario(traffic="heavy"), UNTIL)


def test_a_set_history_fleet_makes_one_history_for_every_evaluated_fleet():
    from scenarios.planning_history import history_scenario

    fixed = {"planning.history_buses": 5}
    assert history_scenario(scenario(**fixed, **{"fleet.buses": 9})).fleet.buses == 5
    assert history_scenario(scenario(**{"fleet.buses": 9})).fleet.buses == 9  # unset: the evaluated fleet
    first = prepare(scenario(**fixed, **{"fleet.buses": 9}), UNTIL)
    other = prepare(scenario(**fixed, **{"fleet.buses": 7}), UNTIL)
    assert other.history["dir"] == first.history["dir"] and other.history["simulated_now_s"] == 0.0
    # without it each fleet has its own history; the one run with 5 buses is the fixed one's
    assert history_key(scenario(**{"fleet.buses": 9}), UNTIL) != history_key(scenario(**{"fleet.buses": 7}), UNTIL)
    assert history_key(scenario(**{"fleet.buses": 5}), UNTIL) == history_key(scenario(**fixed), UNTIL)
    with pytest.raises(InputError, match=r"\[planning\] history_buses: must be an integer"):
        scenario(**{"planning.history_buses": 0})


def test_a_history_simulated_by_other_code_is_not_reused(tmp_path):
    from scenarios.planning_history import code_digest

    (tmp_path / "ecp").mkdir()
    src = tmp_path / "ecp" / "model.py"
    src.write_text("K = 1\n")
    before = code_digest(tmp_path, ("ecp",))
    assert code_digest(tmp_path, ("ecp",)) == before
    src.write_text("K = 2\n")
    assert code_digest(tmp_path, ("ecp",)) != before
    assert history_key(scenario(), UNTIL, code=before) != history_key(scenario(), UNTIL, code=code_digest(tmp_path, ("ecp",)))
    assert history_key(scenario(), UNTIL) == history_key(scenario(), UNTIL, code=code_digest())


def test_an_evaluated_seed_inside_the_history_is_refused():
    with pytest.raises(InputError, match="also an evaluated seed"):
        prepare(scenario(seed=HISTORY_SEED_BASE), UNTIL)


def test_the_main_job_runs_on_a_history_from_a_scenario_file(tmp_path):
    from scenarios.config import DEFAULT_PATH

    text = DEFAULT_PATH.read_text()
    assert 'energy_source = "history"' in text  # the built-in scenario's default, written out
    text = text.replace("history_days = 3", "history_days = 1")
    text = text.replace("parked_power_kw = 17.0", "parked_power_kw = 0.0")  # the scenario of the first test
    path = tmp_path / "history.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["--scenario", str(path), "--mode", "static", "--until", UNTIL, "--out", str(out)]) == 0
    (s,) = json.loads((out / "summary.json").read_text())
    assert s["plan_energy_source"] == "history" and s["trips_served"] == 3
    rec = json.loads((out / "scenario.json").read_text())
    assert rec["planning_history"]["seeds"] == [HISTORY_SEED_BASE]
    assert rec["planning_history"]["simulated_now_s"] == 0.0  # built by the first test
    # the history's percentile is the plan's margin: the file's factor is recorded, not applied
    assert rec["plan"]["safety_margin"] == 1.0 and rec["scenario"]["planning"]["safety_margin"] > 1.0


def test_the_history_is_the_default_plan_source():
    assert StaticPlanConfig().energy_source == "history"
    assert default_scenario().planning.energy_source == "history"


def test_two_runs_asking_at_once_simulate_one_history_whose_parallel_days_equal_days_in_turn(tmp_path):
    # two runs of a sweep starting together: one simulates (its two days in two processes of
    # its own), the other waits on the lock and reads the result
    two = scenario(**{"planning.history_days": 2})
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        got = list(pool.map(history_in_a_process, [two, two], [UNTIL, UNTIL], [str(tmp_path)] * 2))
    (where_a, spent_a), (where_b, spent_b) = got
    assert where_a == where_b and sorted([spent_a == 0.0, spent_b == 0.0]) == [False, True]
    assert [p.name for p in (tmp_path / "history").iterdir() if p.is_dir()] == [Path(where_a).name]
    par = load_history(Path(where_a))
    # seed 10000 alone, in one process: the first test's history (read back from the cache)
    one = load_history(Path(prepare(scenario(), UNTIL).history["dir"]))
    assert par.seeds == (HISTORY_SEED_BASE, HISTORY_SEED_BASE + 1)
    assert len(one.trips) == 3 and len(par.trips) == 6  # three trips a day, in seed order
    pd.testing.assert_frame_equal(par.trips.iloc[:3].reset_index(drop=True), one.trips)


SWEEP = """[sweep]
name = "hist"
base = "default"
seeds = [1, 2]
until = "06:06"
modes = ["static"]

[grid]
"fleet.battery_kwh" = [260.0]

[set]
"planning.history_days" = 2  # two days: a worker of its own would start processes
"outputs.trace_every_s" = 60.0
"outputs.plots" = false
"""


def test_a_sweep_plans_its_runs_on_one_history_built_inside_a_worker(tmp_path):
    # dask's workers are daemonic: the history built there may not start processes of its own
    # (day_workers gives 1), and the second run reads what the first one simulated
    from scenarios.sweep import main as sweep_main, read_results

    f = tmp_path / "hist.toml"
    f.write_text(SWEEP)
    assert sweep_main([str(f), "--workers", "2", "--out", str(tmp_path / "out")]) == 0
    summary, _, failures = read_results(tmp_path / "out")
    assert not failures and len(summary) == 2
    assert set(summary["plan_energy_source"]) == {"history"}


def test_a_daemonic_process_simulates_its_history_days_in_turn():
    from scenarios.planning_history import day_workers

    assert day_workers(3) == 3
    with get_context("spawn").Pool(1) as pool:  # multiprocessing's pool workers are daemonic
        assert pool.apply(day_workers, (3,)) == 1
