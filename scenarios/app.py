"""The main job: a service day in SUMO, planned statically and dispatched dynamically.

    python -m scheduler.run [--scenario FILE] [--mode static|dynamic|both] [--traffic LEVEL]
                            [--seed N] [--out DIR] [--until HH:MM]

With no arguments it runs the built-in default scenario (``scenarios/default.toml``) in both
modes and prints a side-by-side table. Writes into ``--out`` (default ``out/run``):
``summary.json`` (one object per mode, the results contract), ``trips.parquet`` (one row per
trip and mode), ``scenario.json`` (the resolved scenario and seed), per mode
``trace_<mode>.parquet`` (per-step bus states and predictions), ``ecp_trips_<mode>.parquet``
(per-trip prediction quality), ``decisions_<mode>.parquet`` (one row per dispatcher command),
``soc_<mode>.parquet``, ``charging_<mode>.parquet``, the plots ``soc_<mode>.png``,
``gantt_<mode>.png`` and ``comparison.png``, and ``manifest.json`` plus a completion marker.
The output directory is checked before anything is simulated and written atomically
(:mod:`scenarios.outputs`): a crash, a full disk or a kill leaves the old result or the new
one, never a mix. Exit status 0 on success, 2 on bad input or an unusable output location
(one line on stderr), 1 a bug.

The job sits above both packages: the scenario is wired once (:func:`scenarios.wiring.wire`)
and every component is built from that wiring; ``scheduler.run`` only forwards here.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ebus.glossary import RunMode
from ecp.errors import InputError
from scenarios.cli import HelpFormatter, Progress, apply_cli_overrides, run_cli
from scenarios.config import Scenario, default_scenario, load_scenario, parse_hhmm
from scenarios.cosim.engine import Engine, EngineResult
from scenarios.cosim.executor import run_day
from scenarios.cosim.facts import deadhead_legs, line_facts
from scenarios.instance import build_instance, instance_places
from scenarios.live_traffic import LiveTraffic, line_edges_of
from scenarios.modes import OnlineModes, signal_prior_of
from scenarios.outputs import preflight_output_dir, staged_output
from scenarios.planning_history import cached_history
from scenarios.plant.external import known_regen_limit_w
from scenarios.wiring import Wiring, wire
from scheduler.dynamic import DynamicDispatcher
from scheduler.history import plan_config_with_history, planning_instance
from scheduler.ledger import DayResult
from scheduler.model import Instance, Timetable
from scheduler.plan import Plan
from scheduler.plots import plot_run, run_title
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from sumo_nets.build import BuiltNetwork, build_network

SUMMARY_ORDER = ("trips_planned", "trips_served", "trips_cancelled", "late_departures_1min",
                 "late_departures_3min", "mean_departure_delay_s", "p95_departure_delay_s",
                 "buses_used", "spares_used", "min_soc", "bus_minutes_below_reserve",
                 "stranded_buses", "energy_driven_kwh", "energy_charged_kwh", "energy_parked_kwh",
                 "charging_cost_eur", "deadhead_km", "wape_mean_percent", "end_stored_energy_kwh",
                 "stored_energy_change_kwh", "net_charging_cost_eur", "layover_violations",
                 "sumo_teleports")
RUN_MODES = tuple(m.value for m in RunMode)
#: the plant's truth of each trip in the per-trip table: the pack's energy, its split into the
#: wheels' traction, the auxiliaries and the pack's own losses, and the cabin when it left
TRUE_TRIP_ENERGY_COLUMNS = ("energy_battery_true_kwh", "energy_traction_true_kwh", "energy_aux_true_kwh",
                            "energy_battery_loss_true_kwh", "cabin_at_departure_c")


@dataclass
class Prepared:
    """A wired scenario on its built network: the instance and the static plan."""

    scenario: Scenario
    wiring: Wiring
    built: BuiltNetwork
    instance: Instance
    plan: Plan
    #: the planning history used (energy_source "history"): directory, seeds, trips; else None
    history: dict | None = None


@dataclass
class ModeResult:
    """One mode's finished day: its summary, trip table and the tables behind them."""

    mode: str
    summary: dict
    per_trip: pd.DataFrame
    day: DayResult
    engine: EngineResult


def _parse_args(argv):
    ap = argparse.ArgumentParser(prog="python -m scheduler.run", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter,
                                 epilog="exit status: 0 ok, 2 bad input or output location, 1 a bug")
    ap.add_argument("--scenario", type=Path, default=None,
                    help="scenario TOML file (default: the built-in scenarios/default.toml)")
    ap.add_argument("--mode", choices=(*RUN_MODES, "both"), default="both",
                    help="static plan, dynamic dispatcher, or both on the same day")
    ap.add_argument("--traffic", default=None,
                    help="background traffic level: none, light, medium, heavy or congested "
                         "(overrides the file)")
    ap.add_argument("--seed", type=int, default=None, help="seed of every random draw (overrides the file)")
    ap.add_argument("--out", type=Path, default=Path("out/run"),
                    help="results directory (replaced atomically; must be absent, empty or an earlier result)")
    ap.add_argument("--until", default=None, metavar="HH:MM",
                    help="serve only the trips departing before this time")
    return ap.parse_args(argv)


def cut_until(instance, until: str | None):
    """The instance with only the trips departing before ``until`` (None: unchanged)."""
    if until is None:
        return instance
    try:
        cut = parse_hhmm(until)
    except ValueError as exc:
        raise InputError(f"--until: {exc}") from None
    keep = tuple(t for t in instance.timetable.trips if t.departure_s < cut)
    if not keep:
        raise InputError(f"--until: {until} is before the first departure")
    return dataclasses.replace(instance, timetable=Timetable(keep))


def prepare(scenario, until: str | None = None, history_cache=None) -> Prepared:
    """Wiring, network, problem instance and static plan of a scenario (optionally cut at ``until``).

    ``[planning] energy_source = "history"``: the plan, and both dispatchers, work on the
    planning history's percentiles (:func:`scenarios.planning_history.cached_history`, simulated
    once per scenario with seeds disjoint from the evaluated one, under ``history_cache``)."""
    w = wire(scenario)
    built = build_network(w.network)
    facts = {ln.line_id: line_facts(built, ln.line_id, w.plant.fleet) for ln in w.timetable.lines}
    legs = deadhead_legs(built, instance_places(w, built), w.plant.fleet)
    instance = cut_until(build_instance(w, built, facts, legs), until)
    planner, history_info = w.planner, None
    if planner.energy_source == "history":
        history, where, spent = cached_history(scenario, until, history_day, history_cache)
        history.check_disjoint([w.day.seed])
        instance = planning_instance(instance, planner, history)
        planner = plan_config_with_history(planner, history)
        history_info = {"dir": str(where), "seeds": list(history.seeds), "trips": len(history.trips),
                        "parked_power_w": history.parked_power_w, "simulated_now_s": round(spent, 1)}
    plan = plan_static(instance, planner)
    return Prepared(scenario, w, built, instance, plan, history_info)


def history_day(scenario, work: Path, until: str | None):
    """One ordinary day of a planning history: the scenario in static mode (ECP planning), in
    SUMO; returns its trip table, SOC samples and the pack capacity [J]."""
    prep = prepare(scenario, until)
    r = run_mode(RunMode.STATIC.value, prep, work)
    return r.per_trip, r.day.soc_series, prep.instance.fleet.battery.capacity_j


def run_scenario(scenario, out: Path, modes=RUN_MODES, until: str | None = None):
    """Run a scenario in the given modes; writes ``out`` and returns (summaries, trip table,
    instance, plan).

    ``out`` is checked before anything is built and replaced atomically once every mode has
    finished (:func:`scenarios.outputs.staged_output`): a run that fails part-way leaves the
    earlier result untouched.
    """
    preflight_output_dir(out, "--out")
    prep = prepare(scenario, until)
    plan = prep.plan
    record = {"scenario": scenario.to_dict(), "seed": prep.wiring.day.seed, "until": until,
              "plan": {"method": plan.method, "fleet_size": plan.fleet_size, "status": plan.status,
                       # the factor the plan applied: 1 on a history plan, whatever [planning] says
                       "safety_margin": plan.safety_margin},
              "planning_history": prep.history}
    with staged_output(out) as stage:
        results = [run_mode(mode, prep, stage / "work" / mode) for mode in modes]
        summaries = [_jsonable(r.summary) for r in results]
        write_outputs(stage, prep.wiring, record, summaries, results)
    trips = pd.concat([r.per_trip for r in results], ignore_index=True)
    return summaries, trips, prep.instance, plan


def _with_mode(table: pd.DataFrame, mode: str) -> pd.DataFrame:
    return table if "mode" in table.columns else table.assign(mode=mode)


def write_outputs(out: Path, w: Wiring, record: dict, summaries: list[dict],
                  results: list[ModeResult]) -> None:
    """Every results file of a run, and only here (into the staging directory ``out``)."""
    (out / "scenario.json").write_text(json.dumps(record, indent=2, default=str))
    (out / "summary.json").write_text(json.dumps(summaries, indent=2))
    trips = pd.concat([r.per_trip for r in results], ignore_index=True)
    trips.to_parquet(out / "trips.parquet")
    for r in results:
        mode, day, eng = r.mode, r.day, r.engine
        eng.trace.to_parquet(out / f"trace_{mode}.parquet")
        if not eng.probe.empty:
            eng.probe.to_parquet(out / f"probe_{mode}.parquet")
        eng.trips.to_parquet(out / f"ecp_trips_{mode}.parquet")
        if not eng.deadheads.empty:
            eng.deadheads.to_parquet(out / f"deadheads_{mode}.parquet")
        day.soc_series.to_parquet(out / f"soc_{mode}.parquet")
        day.charging.to_parquet(out / f"charging_{mode}.parquet")
        day.decisions.to_parquet(out / f"decisions_{mode}.parquet")
    if w.outputs.plots:
        soc = pd.concat([_with_mode(r.day.soc_series, r.mode) for r in results], ignore_index=True)
        charging = pd.concat([_with_mode(r.day.charging, r.mode) for r in results], ignore_index=True)
        deadheads = pd.concat([r.engine.deadheads.assign(mode=r.mode) for r in results], ignore_index=True)
        plot_run(out, trips, soc, charging, title=run_title(w.name, w.day.traffic, w.day.seed),
                 reserve_soc=w.fleet.battery.reserve_soc, deadheads=deadheads)


def dispatcher_of(mode: str, prep: Prepared):
    """The dispatcher of a run mode, configured from the wiring."""
    w = prep.wiring
    if mode == RunMode.STATIC.value:
        return StaticDispatcher(prep.plan, prep.instance, min_charge_s=w.static_dispatch.min_charge_s)
    if mode == RunMode.DYNAMIC.value:
        return DynamicDispatcher(prep.instance, prep.plan, w.dynamic)
    raise InputError(f"--mode: expected one of {', '.join(RUN_MODES)}, got {mode!r}")


def modes_of(w: Wiring, built, engine: Engine) -> OnlineModes:
    """The scenario's prediction mode on this engine's routes (with live probe data if asked)."""
    live = None
    if w.prediction.probe_every_s > 0:
        live = LiveTraffic(engine.probe_edges, line_edges_of(built, engine.route, engine.probe_edges), None, {})
    prior = signal_prior_of(built, engine.route) if w.prediction.signal_prior else None
    regen = known_regen_limit_w(w.plant.model, w.plant.fleet.regen_limit_w)
    return OnlineModes(w.prediction.mode, engine.route, prior, live, regen_limit_w=regen)


def run_mode(mode: str, prep: Prepared, work_dir: Path) -> ModeResult:
    """One mode's day in SUMO; returns its summary, trip table and tables (writes nothing
    but SUMO's own inputs and log in ``work_dir``)."""
    w = prep.wiring
    setup = w.engine_setup(prep.built, prep.instance, work_dir)
    dispatcher = dispatcher_of(mode, prep)
    t0 = time.perf_counter()
    span = float(prep.instance.timetable.column("arrival_s").max()) - setup.begin_s
    with Engine(setup) as engine, Progress(round(span), f"{mode} day", unit="simulated second") as bar:
        def progress(now):
            done = int(min(now - setup.begin_s, span))
            if done > bar.done:
                bar.update(done - bar.done)
        run = run_day(engine, prep.instance, dispatcher, seed=w.day.seed,
                      observe_interval_s=w.day.observe_interval_s, traffic=w.day.traffic,
                      progress=progress, modes=modes_of(w, prep.built, engine))
    per_trip = trip_table(run.day, run.engine, run.predictions)
    summary = dict(run.day.summary)
    summary.update(prediction_quality(per_trip))
    eng = run.engine
    wape = eng.trips["wape_percent"].dropna() if not eng.trips.empty else pd.Series([], dtype=float)
    summary["wape_mean_percent"] = float(wape.mean()) if len(wape) else None
    plan = prep.plan
    summary.update(seed=w.day.seed, traffic=w.day.traffic, mode=mode, plant_model=w.plant.model,
                   prediction_mode=w.prediction.mode, plan_on=w.dynamic.plan_on,
                   probe_speeds=w.prediction.probe_every_s > 0,
                   plan_method=plan.method, plan_fleet_size=plan.fleet_size,
                   plan_energy_source=w.planner.energy_source,
                   plan_lower_bound=plan.lower_bound.value if plan.lower_bound else None,
                   sumo_teleports=eng.teleports, sumo_collisions=eng.collisions,
                   commands_rejected=len(run.day.rejected), wall_time_s=round(time.perf_counter() - t0, 1))
    return ModeResult(mode, summary, per_trip, run.day, eng)


def trip_table(day: DayResult, eng: EngineResult, predictions: pd.DataFrame) -> pd.DataFrame:
    """One row per trip: the ledger's record joined with the co-simulation's measurements and
    the prediction at the trip's first observation."""
    per_trip = day.per_trip.drop(columns=["wape_percent"])
    if eng.trips.empty:
        per_trip["wape_percent"] = np.nan
        per_trip["drove_whole_route"] = per_trip["teleported_by_sumo"] = False
        per_trip = per_trip.merge(predictions, on="trip_id", how="left")
        for c in TRUE_TRIP_ENERGY_COLUMNS:
            per_trip[c] = np.nan
        return per_trip
    q = eng.trips[["trip_id", "wape_percent", "pe_start_percent", "energy_consumed_kwh",
                   "finished", "teleported"]].rename(columns={
                       "energy_consumed_kwh": "traction_energy_measured_kwh",
                       "finished": "drove_whole_route", "teleported": "teleported_by_sumo"})
    per_trip = per_trip.merge(q, on="trip_id", how="left")
    for flag in ("drove_whole_route", "teleported_by_sumo"):  # a trip never driven: False
        per_trip[flag] = per_trip[flag].astype("boolean").fillna(False).astype(bool)
    per_trip = per_trip.merge(predictions, on="trip_id", how="left")
    return per_trip.merge(eng.trips[["trip_id", *TRUE_TRIP_ENERGY_COLUMNS]], on="trip_id", how="left")


def prediction_quality(per_trip: pd.DataFrame) -> dict:
    """How the dispatcher's inputs fared on the trips that drove their whole route: the mean
    |error| of the mode's battery-energy prediction at the trip's first observation, and the
    share of trips whose energy its P90 covered (None where the mode gave no P90)."""
    ok = per_trip[per_trip.get("drove_whole_route", pd.Series(False, index=per_trip.index)).fillna(False).astype(bool)]
    true = ok["energy_battery_true_kwh"].to_numpy(float)
    pred = ok["predicted_battery_at_start_kwh"].to_numpy(float)
    p90 = ok["predicted_p90_at_start_kwh"].to_numpy(float)
    sel = np.isfinite(true) & np.isfinite(pred) & (true > 0)
    has = sel & np.isfinite(p90)
    return {"battery_pe_start_mean_percent": float(np.mean(np.abs(pred[sel] - true[sel]) / true[sel]) * 100)
            if sel.any() else None,
            "battery_bias_start_mean_percent": float(np.mean((pred[sel] - true[sel]) / true[sel]) * 100)
            if sel.any() else None,
            "p90_coverage_start": float(np.mean(true[has] <= p90[has])) if has.any() else None,
            "p90_trips": int(has.sum())}


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.integer,)):
            v = int(v)
        elif isinstance(v, (np.floating, float)):
            v = None if not math.isfinite(float(v)) else float(v)
        out[k] = v
    return out


def print_table(summaries: list[dict]) -> None:
    modes = [s["mode"] for s in summaries]
    width = max(len(k) for k in SUMMARY_ORDER) + 2
    print(f"{'':{width}}" + "".join(f"{m:>12}" for m in modes))
    for key in SUMMARY_ORDER:
        cells = []
        for s in summaries:
            v = s.get(key)
            cells.append(f"{'-':>12}" if v is None else
                         f"{v:>12.2f}" if isinstance(v, float) else f"{v!s:>12}")
        print(f"{key:{width}}" + "".join(cells))


def main(argv=None) -> int:
    args = _parse_args(argv)

    def body() -> int:
        if args.scenario is not None and not args.scenario.is_file():
            raise InputError(f"--scenario: {args.scenario}: file not found")
        scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
        scenario = apply_cli_overrides(scenario, {"--traffic": args.traffic, "--seed": args.seed})
        preflight_output_dir(args.out, "--out")  # before any network is built
        modes = RUN_MODES if args.mode == "both" else (args.mode,)
        summaries, _, instance, plan = run_scenario(scenario, args.out, modes, args.until)
        print(f"scenario {scenario.meta.name!r}: {len(instance.timetable)} trips, traffic "
              f"{scenario.meta.traffic}, seed {scenario.meta.seed}; static plan: {plan.fleet_size} "
              f"buses ({plan.method}); results in {args.out}")
        print_table(summaries)
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
