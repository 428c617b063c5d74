"""Sweeps: parsing, run ids, and real runs (SUMO, local and on a real dask LocalCluster).

The SUMO sweep is 2 grid points (charger power 150 / 300 kW) x 1 seed of the default scenario
cut at 06:20 (4 trips), static mode only: the resume, kill, dask, truncation and full-disk tests
each recompute runs of it, and a second mode would double their SUMO time without testing more
of the sweep. Both modes inside one run are checked on the failed-run test's sweep.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from ecp.errors import InputError
from scenarios.config import Scenario, default_scenario
from scenarios.sweep import apply_overrides, load_sweep, main, read_results, read_run

REPO = Path(__file__).resolve().parents[2]
TINY = """
[sweep]
name = "tiny"
base = "default"
seeds = [1]
until = "06:20"
modes = ["static"]

[grid]
"chargers.power_kw" = [150.0, 300.0]

[set]
"outputs.trace_every_s" = 10.0
"planning.energy_source" = "ecp"  # no planning history: one SUMO day per run
"""
VOLATILE = ("wall_time_s", "run_wall_s")  # timings differ between runs, nothing else may


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _comparable(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    summary, trips, _ = read_results(out)
    summary = summary.drop(columns=list(VOLATILE)).sort_values(["run_id", "mode"]).reset_index(drop=True)
    trips = trips.sort_values(["run_id", "mode", "trip_id"]).reset_index(drop=True)
    return summary, trips


# ------------------------------------------------------------------ parsing (no SUMO)
def test_grid_times_seeds_and_stable_ids(tmp_path):
    f = _write(tmp_path / "s.toml", TINY.replace("seeds = [1]", "seeds = [1, 2, 3]"))
    sweep = load_sweep(f)
    assert len(sweep.runs) == 2 * 3
    assert {(dict(r.point)["chargers.power_kw"], r.seed) for r in sweep.runs} == {
        (p, s) for p in (150.0, 300.0) for s in (1, 2, 3)}
    assert [r.run_id for r in load_sweep(f).runs] == [r.run_id for r in sweep.runs]
    assert len({r.run_id for r in sweep.runs}) == 6
    # the seed and the charger power reach the resolved scenario, in SI
    r = next(r for r in sweep.runs if r.seed == 2 and dict(r.point)["chargers.power_kw"] == 300.0)
    assert r.scenario["meta"]["seed"] == 2
    assert all(c["power_w"] == pytest.approx(300e3) for c in r.scenario["chargers"])
    # a different until is a different result: a different id
    other = load_sweep(_write(tmp_path / "t.toml", TINY.replace('"06:20"', '"06:30"')))
    assert not {x.run_id for x in other.runs} & {x.run_id for x in sweep.runs}


def test_base_relative_to_sweep_file(tmp_path):
    (tmp_path / "sc").mkdir()
    text = (REPO / "scenarios" / "default.toml").read_text().replace("seed = 1 ", "seed = 5 ")
    _write(tmp_path / "sc" / "mine.toml", text)
    (tmp_path / "sw").mkdir()
    f = _write(tmp_path / "sw" / "s.toml", TINY.replace('base = "default"', 'base = "../sc/mine.toml"'))
    sweep = load_sweep(f)
    assert sweep.base == "../sc/mine.toml" and len(sweep.runs) == 2


def test_apply_overrides_chargers_and_replace_keys():
    sc = apply_overrides(default_scenario(), {"chargers.power_kw": 50.0, "chargers.points": 3,
                                              "fleet.buses": 7, "traffic": "heavy"})
    assert [c.power_w for c in sc.chargers] == [50e3] and [c.points for c in sc.chargers] == [3]
    assert sc.fleet.buses == 7 and sc.meta.traffic == "heavy"


BAD = {
    "unknown sweep key": ('[sweep]\nname="x"\nseeds=[1]\nseedz=[2]\n[grid]\ntraffic=["light"]\n', "seedz"),
    "unknown table": ('[sweep]\nname="x"\nseeds=[1]\n[grids]\ntraffic=["light"]\n', "grids"),
    "seeds wrong type": ('[sweep]\nname="x"\nseeds=["a"]\n[grid]\ntraffic=["light"]\n', "seeds"),
    "negative seed": ('[sweep]\nname="x"\nseeds=[-1]\n[grid]\ntraffic=["light"]\n', "seeds"),
    "missing name": ('[sweep]\nseeds=[1]\n[grid]\ntraffic=["light"]\n', "name"),
    "bad mode": ('[sweep]\nname="x"\nseeds=[1]\nmodes=["fast"]\n[grid]\ntraffic=["light"]\n', "modes"),
    "bad until": ('[sweep]\nname="x"\nseeds=[1]\nuntil="6h"\n[grid]\ntraffic=["light"]\n', "until"),
    "missing base": ('[sweep]\nname="x"\nseeds=[1]\nbase="nope.toml"\n[grid]\ntraffic=["light"]\n', "nope.toml"),
    "empty grid": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\n', "[grid]"),
    "grid not a list": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\ntraffic="light"\n', "traffic"),
    "unknown traffic": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\ntraffic=["light","jam"]\n', "jam"),
    "out of range": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\n"fleet.buses"=[9, 0]\n', "fleet.buses"),
    "wrong type": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\n"fleet.buses"=[9.5]\n', "fleet.buses"),
    "unknown key": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\n"fleet.bussess"=[9]\n', "bussess"),
    "unknown charger key": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\n"chargers.kw"=[9.0]\n', "kw"),
    "unquoted dotted key": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\nfleet.buses=[9]\n', "fleet"),
    "seed in grid": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\nseed=[1, 2]\n', "seed"),
    "duplicate value": ('[sweep]\nname="x"\nseeds=[1]\n[grid]\ntraffic=["light","light"]\n', "duplicate"),
    "not toml": ('[sweep\n', "TOML"),
    "name escapes the root": ('[sweep]\nname="../../../x"\nseeds=[1]\n[grid]\ntraffic=["light"]\n', "../../../x"),
    "absolute name": ('[sweep]\nname="/tmp/x"\nseeds=[1]\n[grid]\ntraffic=["light"]\n', "plain directory name"),
    "until before first departure": ('[sweep]\nname="x"\nseeds=[1]\nuntil="05:00"\n[grid]\ntraffic=["light"]\n',
                                     "not after the first departure (06:00)"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_sweep_files_one_line_messages(tmp_path, case):
    text, word = BAD[case]
    f = _write(tmp_path / "bad.toml", text)
    with pytest.raises(InputError) as exc:
        load_sweep(f)
    msg = str(exc.value)
    assert "\n" not in msg and (msg.startswith("bad.toml") or msg.startswith(str(f))), msg
    assert word in msg, msg


def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys):
    f = _write(tmp_path / "bad.toml", BAD["out of range"][0])
    assert main([str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.toml" in err and "fleet.buses" in err
    assert main([str(tmp_path / "missing.toml")]) == 2
    assert main([str(_write(tmp_path / "ok.toml", TINY)), "--scheduler", "localhost:1"]) == 2
    assert not (tmp_path / "o").exists()


def test_cli_until_before_first_departure_is_bad_input(tmp_path, capsys):
    f = _write(tmp_path / "early.toml", BAD["until before first departure"][0])
    assert main([str(f), "--out", str(tmp_path / "o")]) == 2
    assert "first departure" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_cli_out_is_a_file_is_bad_input(tmp_path, capsys):
    _write(tmp_path / "taken", "x")
    assert main([str(_write(tmp_path / "ok.toml", TINY)), "--out", str(tmp_path / "taken")]) == 2
    assert capsys.readouterr().err.strip() == f"error: --out: {tmp_path / 'taken'}: exists and is not a directory"


# ------------------------------------------------------------------ real SUMO runs
@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("sweepfile") / "tiny.toml", TINY)


@pytest.fixture(scope="module")
def local_out(tiny_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    assert main([str(tiny_file), "--out", str(out), "--workers", "2"]) == 0
    return out


@pytest.mark.sumo
def test_local_sweep_writes_one_file_per_run(local_out, tiny_file):
    sweep = load_sweep(tiny_file)
    files = sorted(p.stem for p in (local_out / "runs").glob("*.parquet"))
    assert files == sorted(r.run_id for r in sweep.runs)
    rec, trips = read_run(local_out / "runs" / f"{sweep.runs[0].run_id}.parquet")
    assert rec["seed"] == 1 and rec["scenario"]["meta"]["seed"] == 1
    assert [s["mode"] for s in rec["summaries"]] == ["static"]
    assert set(trips["mode"]) == {"static"} and (trips["run_id"] == rec["run_id"]).all()
    summary = pd.read_csv(local_out / "summary.csv")
    assert len(summary) == 2 and (summary["trips_planned"] == 4).all()
    assert not list(local_out.glob("runs/*.tmp")) and not (local_out / "failures").exists()
    # re-running skips every finished run
    t0 = time.perf_counter()
    assert main([str(tiny_file), "--out", str(local_out)]) == 0
    assert time.perf_counter() - t0 < 10.0


@pytest.mark.sumo
def test_one_run_of_a_sweep_traced_keeps_every_output_and_matches_the_sweep(local_out, tiny_file, tmp_path, capsys):
    """``--trace RUN_ID`` re-runs one run of a study with the main job's outputs (decisions, SOC,
    charging), to see why it did what it did: the same day as the sweep's run."""
    sweep = load_sweep(tiny_file)
    run_id = sweep.runs[1].run_id
    out = tmp_path / "trace"
    assert main([str(tiny_file), "--trace", run_id, "--out", str(out)]) == 0
    for name in ("decisions_static.parquet", "soc_static.parquet", "charging_static.parquet", "summary.json"):
        assert (out / name).is_file(), name
    _, swept = read_run(local_out / "runs" / f"{run_id}.parquet")
    traced = pd.read_parquet(out / "trips.parquet")
    cols = ["trip_id", "bus_id", "status", "actual_departure_s", "actual_energy_kwh"]
    pd.testing.assert_frame_equal(traced.sort_values("trip_id")[cols].reset_index(drop=True),
                                  swept.sort_values("trip_id")[cols].reset_index(drop=True))
    capsys.readouterr()
    assert main([str(tiny_file), "--trace", "no-such-run", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--trace: no run 'no-such-run'" in err[0]


@pytest.mark.sumo
def test_dask_cluster_gives_the_same_results(local_out, tiny_file, tmp_path):
    import shutil

    import distributed

    # one of the two runs is copied from the local sweep (a finished run is skipped), so the
    # cluster computes the other, which must equal the local one
    out = tmp_path / "dask"
    shutil.copytree(local_out, out)
    sorted((out / "runs").glob("*.parquet"))[1].unlink()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        assert main([str(tiny_file), "--out", str(out), "--scheduler", cluster.scheduler_address]) == 0
    assert len(list((out / "runs").glob("*.parquet"))) == 2
    a, b = _comparable(local_out), _comparable(out)
    pd.testing.assert_frame_equal(a[0], b[0])
    pd.testing.assert_frame_equal(a[1], b[1])


@pytest.mark.sumo
def test_killed_sweep_resumes_to_the_same_results(local_out, tiny_file, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "scenarios.sweep", str(tiny_file), "--out", str(tmp_path),
                             "--workers", "1"], cwd=REPO, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list((tmp_path / "runs").glob("*.parquet")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended before writing its first run"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes, as a kill would
        proc.wait()
    assert len(list((tmp_path / "runs").glob("*.parquet"))) == 1
    assert main([str(tiny_file), "--out", str(tmp_path), "--workers", "1"]) == 0
    a, b = _comparable(local_out), _comparable(tmp_path)
    pd.testing.assert_frame_equal(a[0], b[0])
    pd.testing.assert_frame_equal(a[1], b[1])


@pytest.mark.sumo
def test_failed_run_is_recorded_and_the_others_finish(tmp_path, capsys):
    # a depot the sweep parser cannot check (stops need the network): fails when the run
    # builds its instance, in the worker
    text = (TINY.replace('"chargers.power_kw" = [150.0, 300.0]', '"fleet.depot" = ["NOWHERE", "ADL"]')
            .replace('modes = ["static"]', 'modes = ["static", "dynamic"]'))
    f = _write(tmp_path / "fail.toml", text)
    out = tmp_path / "out"
    assert main([str(f), "--out", str(out), "--workers", "2"]) == 3  # some runs failed
    fails = list((out / "failures").glob("*.json"))
    assert len(fails) == 1
    rec = json.loads(fails[0].read_text())
    assert "NOWHERE" in rec["error"] and "\n" not in rec["error"] and rec["point"] == [["fleet.depot", "NOWHERE"]]
    done = list((out / "runs").glob("*.parquet"))
    rec, trips = read_run(done[0])
    assert len(done) == 1 and rec["point"] == [["fleet.depot", "ADL"]]
    # both modes run inside the one run: same plan, same seed, one summary each
    assert [s["mode"] for s in rec["summaries"]] == ["static", "dynamic"]
    assert set(trips["mode"]) == {"static", "dynamic"} and (trips["run_id"] == rec["run_id"]).all()
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["failed"] == 1


@pytest.mark.sumo
def test_truncated_run_file_is_ignored_and_run_again(local_out, tiny_file, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(local_out, out)
    victim = sorted((out / "runs").glob("*.parquet"))[0]
    with open(victim, "r+b") as fh:
        fh.truncate(victim.stat().st_size // 2)
    ignored = []
    summary, _, _ = read_results(out, ignored)
    assert [p.name for p, _ in ignored] == [victim.name] and "unreadable" in ignored[0][1]
    assert summary["run_id"].nunique() == 1
    assert main([str(tiny_file), "--out", str(out), "--workers", "1"]) == 0
    a, b = _comparable(local_out), _comparable(out)
    pd.testing.assert_frame_equal(a[0], b[0])
    pd.testing.assert_frame_equal(a[1], b[1])


@pytest.mark.sumo
def test_full_disk_keeps_the_finished_runs(local_out, tiny_file, tmp_path):
    """A real 1 MiB tmpfs (root only) holding two finished runs, nearly filled: the new run's
    file cannot be written; the sweep stops with one line, the two runs read back intact."""
    import shutil

    from scenarios.outputs import OutputError
    from scenarios.sweep import run_sweep

    if os.geteuid() != 0:
        pytest.skip("a tmpfs needs root (tests/scenarios/test_outputs.py covers RLIMIT_FSIZE)")
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)], capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip()}")
    try:
        out = disk / "sweep"
        shutil.copytree(local_out / "runs", out / "runs")
        before = {p.name: p.read_bytes() for p in (out / "runs").glob("*.parquet")}
        more = _write(tmp_path / "more.toml", TINY.replace("[150.0, 300.0]", "[150.0, 300.0, 75.0]"))
        free = shutil.disk_usage(disk).free
        (disk / "filler").write_bytes(b"f" * (free - 4096 * 3))
        with pytest.raises(OutputError, match=r"cannot write run .*the 2 finished run\(s\) on disk are kept"):
            run_sweep(load_sweep(more), out, workers=1)
        after = {p.name: p.read_bytes() for p in (out / "runs").glob("*.parquet")}
        assert after == before
        assert not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]
    finally:
        subprocess.run(["umount", str(disk)], check=True)


# ------------------------------------------------------------- the shipped sweep files (no SUMO)
SHIPPED_SWEEPS = sorted((REPO / "scenarios" / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED_SWEEPS, ids=lambda p: p.stem)
def test_every_shipped_sweep_file_loads(path):
    # the files the README and docs/fair.md tell users to run: each parses, every run resolves
    sweep = load_sweep(path)
    assert sweep.runs and len({r.run_id for r in sweep.runs}) == len(sweep.runs)


def test_the_two_plug_ablation_changes_only_the_plugs():
    # a comparison holds everything else equal: same grid points, seeds, modes and scenario
    one = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_static_dynamic.toml")
    two = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs.toml")

    def without_points(scenario: dict) -> dict:
        return {**scenario, "chargers": [{k: v for k, v in c.items() if k != "points"}
                                         for c in scenario["chargers"]]}

    assert one.modes == two.modes and len(one.runs) == len(two.runs)
    for a, b in zip(one.runs, two.runs):
        assert (a.point, a.seed) == (b.point, b.seed)
        assert [c["points"] for c in a.scenario["chargers"]] == [1]
        assert [c["points"] for c in b.scenario["chargers"]] == [2]
        assert without_points(a.scenario) == without_points(b.scenario)


def _without(scenario: dict, *paths: str) -> dict:
    """``scenario`` with the dotted keys ``paths`` removed (absent ones ignored): what two sweep
    files must still share when they differ in those keys."""
    out = dict(scenario)
    for path in paths:
        *parents, leaf = path.split(".")
        node = out
        for key in parents:
            node[key] = dict(node[key])  # copy down the path: the run's own dict stays whole
            node = node[key]
        node.pop(leaf, None)
    return out


@pytest.mark.parametrize("base, risk", [("fair_fleet_static_dynamic", "fair_fleet_strand_risk"),
                                        ("fair_fleet_two_plugs", "fair_fleet_two_plugs_strand_risk")])
def test_the_strand_risk_files_change_only_the_risk_weight(base, risk):
    a_sweep = load_sweep(REPO / "scenarios" / "sweeps" / f"{base}.toml")
    b_sweep = load_sweep(REPO / "scenarios" / "sweeps" / f"{risk}.toml")
    assert tuple(b_sweep.modes) == ("dynamic",) and len(a_sweep.runs) == len(b_sweep.runs)
    for a, b in zip(a_sweep.runs, b_sweep.runs):
        assert (a.point, a.seed) == (b.point, b.seed)
        assert "strand" not in a.scenario["dynamic"]["weights"]
        assert b.scenario["dynamic"]["weights"]["strand"] == 30_000.0
        assert _without(a.scenario, "dynamic.weights.strand") == _without(b.scenario, "dynamic.weights.strand")


def test_the_held_out_strand_risk_file_is_the_two_plug_day_on_new_seeds():
    """Round 10's held-out check: the two-plug risk file's day on seeds 11-20, the weight 0 or
    30000 and the fleet the only axes besides traffic."""
    risk = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_strand_risk.toml")
    held = load_sweep(REPO / "scenarios" / "sweeps" / "fair_two_plugs_strand_risk_heldout.toml")
    ref = next(r for r in risk.runs if dict(r.point)["traffic"] == "heavy")
    varied = ("dynamic.weights.strand", "meta.seed", "fleet.buses")

    assert tuple(held.modes) == ("dynamic",) and held.until == risk.until
    assert sorted({r.seed for r in held.runs}) == list(range(11, 21))
    assert not {r.seed for r in held.runs} & {r.seed for r in risk.runs}
    assert {(dict(r.point)["fleet.buses"], r.scenario["dynamic"]["weights"].get("strand", 0.0))
            for r in held.runs} == {(10, 0.0), (10, 30000.0), (12, 0.0), (12, 30000.0)}
    for r in held.runs:
        assert _without(r.scenario, *varied) == _without(ref.scenario, *varied)


def test_the_no_predictions_risk_file_changes_only_the_predictions():
    with_p = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_strand_risk.toml")
    without = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_strand_risk_no_predictions.toml")
    assert tuple(without.modes) == ("dynamic",) and len(with_p.runs) == len(without.runs)
    assert without.policy != with_p.policy
    for a, b in zip(with_p.runs, without.runs):
        assert (a.point, a.seed) == (b.point, b.seed)
        assert a.scenario["dynamic"]["use_predictions"] and not b.scenario["dynamic"]["use_predictions"]
        assert _without(a.scenario, "dynamic.use_predictions") == _without(b.scenario, "dynamic.use_predictions")


def test_the_history_planned_two_plug_file_changes_only_the_plan():
    """The competent static baseline's fleet search: round 10's two-plug day with the risk term,
    planned from the history instead of the ECP, static and dynamic both."""
    risk = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_strand_risk.toml")
    hist = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_history.toml")
    assert tuple(hist.modes) == ("static", "dynamic") and hist.policy is None
    assert len(risk.runs) == len(hist.runs) and hist.until == risk.until
    for a, b in zip(risk.runs, hist.runs):
        assert (a.point, a.seed) == (b.point, b.seed)
        assert (a.scenario["planning"]["energy_source"], b.scenario["planning"]["energy_source"]) == ("ecp", "history")
        assert _without(a.scenario, "planning.energy_source") == _without(b.scenario, "planning.energy_source")


@pytest.mark.parametrize("name, mode", [("fair_fleet_two_plugs_history_fixed", "dynamic"),
                                        ("fair_fleet_two_plugs_history_fixed_static", "static")])
def test_the_fixed_history_files_are_the_history_file_with_one_history_fleet(name, mode):
    """Each policy's fixed-history file is the history file's run with
    ``planning.history_buses`` = 15 and only its mode, so all its fleets of a seed plan on one
    history (the static file's policy is static: the search compares the dispatchers with it)."""
    from scenarios.planning_history import history_key  # noqa: PLC0415

    hist = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_history.toml")
    fixed = load_sweep(REPO / "scenarios" / "sweeps" / f"{name}.toml")
    assert tuple(fixed.modes) == (mode,) and fixed.policy is None and fixed.until == hist.until
    assert len(fixed.runs) == len(hist.runs)
    for a, b in zip(hist.runs, fixed.runs):
        assert (a.point, a.seed) == (b.point, b.seed)
        assert "history_buses" not in a.scenario["planning"] and b.scenario["planning"]["history_buses"] == 15
        assert _without(a.scenario, "planning.history_buses") == _without(b.scenario, "planning.history_buses")
    heavy = Scenario.from_dict(next(r.scenario for r in fixed.runs if dict(r.point)["traffic"] == "heavy"))
    keys = {history_key(heavy.replace(**{"fleet.buses": n}), fixed.until, code="same") for n in (6, 9, 15)}
    assert len(keys) == 1


def test_the_fixed_history_file_without_predictions_differs_only_there():
    fixed = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_history_fixed.toml")
    bare = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_history_fixed_no_predictions.toml")
    assert tuple(bare.modes) == ("dynamic",) and bare.until == fixed.until
    for a, b in zip(fixed.runs, bare.runs):
        assert (a.point, a.seed) == (b.point, b.seed)
        assert (a.scenario["dynamic"]["use_predictions"], b.scenario["dynamic"]["use_predictions"]) == (True, False)
        assert _without(a.scenario, "dynamic.use_predictions") == _without(b.scenario, "dynamic.use_predictions")


@pytest.mark.parametrize("name, base", [("fair_fleet_heldout_predictions", "fair_fleet_static_dynamic"),
                                        ("fair_fleet_heldout_no_predictions", "fair_fleet_no_predictions"),
                                        ("fair_fleet_one_plug_history_p95_check_heldout",
                                         "fair_fleet_one_plug_history_p95_check"),
                                        ("fair_fleet_one_plug_history_p95_check_no_predictions_heldout",
                                         "fair_fleet_one_plug_history_p95_check_no_predictions")])
def test_the_held_out_files_are_their_base_on_new_seeds(name, base):
    held = load_sweep(REPO / "scenarios" / "sweeps" / f"{name}.toml")
    ref = load_sweep(REPO / "scenarios" / "sweeps" / f"{base}.toml")
    assert tuple(held.modes) == ("dynamic",) and set(held.seeds).isdisjoint(ref.seeds)
    ref_dynamic = {a.point: a.scenario for a in ref.runs}
    for b in held.runs:
        assert _without(b.scenario, "meta.seed") == _without(ref_dynamic[b.point], "meta.seed")


def test_the_history_planned_static_file_is_the_two_mode_file_static_only():
    both = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_history.toml")
    static = load_sweep(REPO / "scenarios" / "sweeps" / "fair_fleet_two_plugs_history_static.toml")
    assert tuple(static.modes) == ("static",) and static.policy == "static_history"
    assert [(r.point, r.seed, r.scenario) for r in both.runs] == [(r.point, r.seed, r.scenario) for r in static.runs]
