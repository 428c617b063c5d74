"""Prediction error under traffic: drive the lines at every traffic level over several seeds.

    python -m scenarios.evaluate [--network adlershof] [--lines X1,X2,X3]
        [--levels none,light,medium,heavy] [--seeds 3] [--start 07:00] [--window-min 30]
        [--headway-min 10] [--history-seeds 4] [--history-level LEVEL] [--ambient-c 0]
        [--no-signal-prior] [--ablate NAME[,NAME...]] [--plant MODEL]
        [--history-ablate NAME[,NAME...]] [--history-plant MODEL] [--ecp-loss-map MAP]
        [--workers N] [--out DIR]

Every run starts the lines' round trips every ``headway`` for ``window`` minutes in the
morning peak, one fresh bus per trip, in the named background traffic, and records every
trip's on-line predictions. Writes ``trips.parquet`` (one row per trip), ``wape_by_level.csv``
and ``wape_by_level.png`` (mean and p95 WAPE per level against a constant-kWh/km baseline and
the paper's 3.1 %), ``fig6_<level>.png`` / ``fig7_<level>.png`` for one trip per level, and
``runs/<level>-s<seed>[-<condition>].parquet`` as each run finishes (a re-run skips those; a
failed run is recorded in ``failures.csv`` and the others go on). ``<condition>`` names what
differs from the default day (``ablate-driver+noise``, ``mmpevem``, ...), so runs of
different conditions can share one ``runs/`` directory.

``--plant MODEL`` picks the truth (``testbed``, SUMO's ``mmpevem`` or ``sumo_energy``, see
:mod:`scenarios.plant.external`). ``--history-level`` / ``--history-ablate`` /
``--history-plant`` make the history runs the modes learn from a different day than the
evaluated one (a changed day: another traffic level, driver, regeneration, passengers or
truth); by default the history runs share the evaluated runs' conditions.

``--ecp-loss-map measured`` gives the buses' on-line ECP the evaluated truth's loss map as a
chassis dynamometer would measure it (:mod:`scenarios.loss_maps`; the paper's model had its
own bus's measured map) instead of its default synthetic map; the runs are then named
``...-measured_map`` and the trips and the table carry ``ecp_loss_map``.

The baseline predicts E_trip(d) = E_consumed(d) + r (L - d) with r the mean kWh/km of the
line's trips in this very evaluation: the best any constant rate could do, so the comparison
flatters the baseline, not the ECP.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

import ecp
from ebus.glossary import J_PER_KWH, TRAFFIC_LEVEL_NAMES
from ecp.errors import InputError
from ecp.metrics import wape_at_points_percent
from ecp.plots import plot_energy, plot_velocity
from ecp.prediction import (ADAPTIVE_COLUMNS, BASES, CALIBRATED, CALIBRATED_PACED,
                            INTERVAL_MODES, PAPER, PAPER_FITTED_DRIVER, PREDICTION_MODES,
                            RECORDED_COLUMNS, TRAFFIC_AWARE, LiveDelay, Models, PredictionMode,
                            TripSeries, battery_j, fit, fit_lines, prediction_mode, with_step)
from scenarios.cli import EXIT_RUNS_FAILED, HelpFormatter, Progress, run_cli
from scenarios.config import parse_hhmm
from scenarios.cosim.engine import Engine, EngineSetup, line_route_cached
from scenarios.live_traffic import LiveTraffic, line_edges_of, usual_bus_times_s, usual_speeds_mps
from scenarios.loss_maps import ECP_LOSS_MAPS, ecp_loss_map
from scenarios.modes import signal_prior_of
from scenarios.outputs import preflight_output_dir
from scenarios.plant import FleetDistributions, PassengerDemand, SensorParams, ablate, parse_ablations
from scenarios.plant.external import PLANT_MODELS, known_regen_limit_w as known_regen_limit_of
from sumo_nets.build import build_network

PAPER_WAPE_PERCENT = 3.1
#: how often the live probe speeds of the lines' edges are polled [s]
PROBE_EVERY_S = 30.0
LEVELS = TRAFFIC_LEVEL_NAMES
#: the mode whose interval columns carry no mode prefix (``p90_start_kwh``, ...)
HEADLINE_MODE = CALIBRATED


@dataclass(frozen=True)
class Evaluated:
    """One prediction scored on every evaluated trip: a mode, and what it reads.

    ``cold``: the line models from the signal programs alone (before any trip); ``live``: plus
    the live congestion delay replayed from the run's probe polls; ``interval``: its P10/P90
    is scored too (a live variant's is its mode's, calibrated without the live delay, as the
    on-line :class:`~ecp.prediction.OnlinePredictor` gives it); ``traction_scored``: False for the paper mode, whose traction WAPE is the
    run's own ``wape_percent``.
    """

    name: str
    prediction_mode: PredictionMode
    cold: bool = False
    live: bool = False
    interval: bool = False
    traction_scored: bool = True

    def interval_prefix(self, basis: str) -> str:
        """Column prefix of its interval columns: the mode's (:func:`interval_prefix`), a live
        variant's own name."""
        if not self.live:
            return interval_prefix(self.prediction_mode, basis)
        return ("" if basis == "traction" else "battery_") + f"{self.name}_"


def evaluated_predictions() -> tuple[Evaluated, ...]:
    """Every registered mode, then the variants: ``signals_only`` (traffic_aware from the
    signal programs alone), ``paper_fitted_driver`` (paper_fitted without the regeneration
    limit), ``calibrated_paced`` (calibrated at the trip's own pace, with its interval) and
    ``<mode>_live`` for each mode that takes the live delay, ``calibrated_paced`` too."""
    modes = [prediction_mode(name) for name in PREDICTION_MODES]
    out = [Evaluated(m.name, m, interval=m in INTERVAL_MODES, traction_scored=m is not PAPER)
           for m in modes]
    out.append(Evaluated("signals_only", TRAFFIC_AWARE, cold=True))
    out.append(Evaluated(PAPER_FITTED_DRIVER.name, PAPER_FITTED_DRIVER))
    out.append(Evaluated(CALIBRATED_PACED.name, CALIBRATED_PACED, interval=True))
    out += [Evaluated(f"{m.name}_live", m, live=True, interval=m in INTERVAL_MODES)
            for m in modes if m.takes_live_delay]
    out.append(Evaluated(f"{CALIBRATED_PACED.name}_live", CALIBRATED_PACED, live=True,
                         interval=True))
    return tuple(out)


EVALUATED = evaluated_predictions()
MODES = PREDICTION_MODES
#: variants evaluated beside the modes (see :func:`evaluated_predictions`)
VARIANTS = tuple(ev.name for ev in EVALUATED if ev.name not in PREDICTION_MODES)


@dataclass(frozen=True)
class RunSpec:
    network: str
    lines: tuple[str, ...]
    level: str
    seed: int
    start_s: float
    window_s: float
    headway_s: float
    out: Path
    history: bool = False  #: a run of "recent trips" the modes learn from, not evaluated
    ambient_temperature_c: float = 0.0
    #: sources of error switched off (``scenarios.plant.ablation``)
    ablate: tuple[str, ...] = ()
    #: the truth: ``scenarios.plant.external.PLANT_MODELS``
    plant_model: str = "testbed"
    #: the ECP's loss map: ``scenarios.loss_maps.ECP_LOSS_MAPS``
    ecp_loss_map: str = "default"

    @property
    def condition(self) -> str:
        """What differs from the default day, "" for none (``ablate-a+b``, ``mmpevem``,
        ``measured_map``)."""
        parts = ([f"ablate-{'+'.join(self.ablate)}"] if self.ablate else []) + (
            [self.plant_model] if self.plant_model != "testbed" else []) + (
            [f"{self.ecp_loss_map}_map"] if self.ecp_loss_map != "default" else [])
        return "-".join(parts)

    @property
    def name(self) -> str:
        base = f"{self.level}-{'h' if self.history else 's'}{self.seed}"
        return f"{base}-{self.condition}" if self.condition else base


def known_regen_limit_w(spec: RunSpec) -> float | None:
    """The buses' regeneration limit as their operator knows it [W] for this run's truth
    (:func:`scenarios.plant.external.known_regen_limit_w`; the testbed's range is the default
    fleet's)."""
    return known_regen_limit_of(spec.plant_model, FleetDistributions().regen_limit_w,
                                spec.plant_model == "testbed" and "regen_limit" in spec.ablate)


def _hhmm(text: str) -> float:
    """``--start`` -> seconds after midnight, by the scenario files' own rule (minutes < 60)."""

    try:
        return parse_hhmm(text)
    except ValueError:
        raise InputError(f"--start: expected HH:MM (00:00 to 30:00, minutes below 60), got {text!r}") from None


def run_one(spec: RunSpec) -> dict:
    """One (level, seed) run; returns trip rows and prediction samples. Runs in a worker."""


    built = build_network(spec.network)
    off = ablate(spec.ablate, FleetDistributions(ambient_temperature_c=spec.ambient_temperature_c),
                 SensorParams(current_location="traction_inverter"), PassengerDemand())
    params = ecp.BusParams(loss=ecp_loss_map(spec.ecp_loss_map, spec.plant_model, off.fleet,
                                             off.braking))
    departures = [(t, line) for line in spec.lines
                  for t in np.arange(spec.start_s, spec.start_s + spec.window_s, spec.headway_s)]
    departures.sort()
    setup = EngineSetup(built, len(departures), spec.seed, spec.level, spec.start_s - 600.0,
                        spec.start_s + spec.window_s + 3600.0,
                        spec.out / "work" / spec.name, trace_every_s=1.0,
                        ambient_temperature_c=spec.ambient_temperature_c, shadow_adaptive=True,
                        probe_every_s=PROBE_EVERY_S, fleet=off.fleet, sensors=off.sensors,
                        passengers=off.passengers, braking=off.braking,
                        driver_accel_decel_mps2=off.driver_accel_decel_mps2,
                        signals_green=off.signals_green, plant_model=spec.plant_model,
                        ecp_params=params)
    routes = {}
    with Engine(setup) as eng:
        for line in spec.lines:
            routes[line] = eng.route(line)
        k = 0
        while eng.time_s < setup.end_s:
            while k < len(departures) and eng.time_s >= departures[k][0]:
                t, line = departures[k]
                eng.start_trip(k, line, f"{line}.{int(t)}")
                k += 1
            eng.step()
            if k == len(departures) and not any(eng.on_trip(b) for b in range(setup.n_buses)):
                break
        res = eng.result()
    trips = res.trips.assign(teleports_run=res.teleports, collisions_run=res.collisions,
                             ecp_loss_map=spec.ecp_loss_map)
    return dict(trips=trips, samples=res.samples, trace=res.trace, probe=res.probe,
                points={ln: r.distance_m - r.distance_m[0] for ln, r in routes.items()})


def _save_atomic(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    os.close(fd)
    df.to_parquet(tmp)
    os.replace(tmp, path)


def baseline_wape(samples: dict, points: np.ndarray, rate_kwh_per_km: float) -> float:
    """WAPE of the constant-rate predictor E_consumed(d) + r (L - d) on one trip."""
    d = samples["distance_m"]
    e_con = samples["energy_consumed_j"]
    length_m = float(points[-1])
    pred = e_con + rate_kwh_per_km * J_PER_KWH * np.maximum(length_m - d, 0.0) / 1000.0
    return wape_at_points_percent(points, d, pred, float(e_con[-1]))


def interval_prefix(mode: "str | PredictionMode", basis: str) -> str:
    """Column prefix of a mode's interval columns: "" for :data:`HEADLINE_MODE` on traction."""
    mode = prediction_mode(mode)
    return ("" if basis == "traction" else "battery_") + (
        "" if mode is HEADLINE_MODE else f"{mode.name}_")


def summarize(trips: pd.DataFrame) -> pd.DataFrame:
    """WAPE table: per level, mean and p95 WAPE of every mode on the traction and the battery
    basis, the baseline's, and the calibrated P90's coverage; in level order."""
    ok = trips[trips["finished"] & trips["wape_percent"].notna()]
    rows = []
    for level in [lv for lv in LEVELS if lv in set(ok["traffic"])]:
        g = ok[ok["traffic"] == level]
        row = dict(traffic=level, trips=len(g), seeds=g["seed"].nunique())
        if "plant_model" in g:  # the truth the trips were scored against
            row["plant_model"] = ",".join(sorted(set(g["plant_model"].astype(str))))
        if "ecp_loss_map" in g:  # the ECP's loss map (--ecp-loss-map)
            row["ecp_loss_map"] = ",".join(sorted(set(g["ecp_loss_map"].astype(str))))
        for basis in ("", "battery_"):
            for ev in EVALUATED:
                # the paper's traction WAPE is the run's own column
                own = basis == "" and not ev.traction_scored
                col = "wape_percent" if own else f"wape_{basis}{ev.name}_percent"
                if col in g and g[col].notna().any():
                    row[f"wape_{basis}{ev.name}_mean_percent"] = g[col].mean()
                    row[f"wape_{basis}{ev.name}_p95_percent"] = g[col].quantile(0.95)
        row.update(pe_start_mean_percent=g["pe_start_percent"].mean(),
                   baseline_wape_mean_percent=g["baseline_wape_percent"].mean(),
                   baseline_wape_p95_percent=g["baseline_wape_percent"].quantile(0.95),
                   energy_per_km_mean_kwh=g["energy_per_km_kwh"].mean(),
                   duration_mean_s=g["duration_s"].mean(),
                   paper_wape_percent=PAPER_WAPE_PERCENT)
        if "aux_power_kw" in g:
            row["aux_power_mean_kw"] = g["aux_power_kw"].mean()
        for pre in INTERVAL_PREFIXES:
            if f"{pre}p90_covers_start" in g and g[f"{pre}p90_covers_start"].notna().any():
                row.update({f"{pre}p90_coverage_start": g[f"{pre}p90_covers_start"].mean(),
                            f"{pre}p10_p90_coverage_start": g[f"{pre}interval_covers_start"].mean(),
                            f"{pre}p90_coverage_points": g[f"{pre}p90_coverage_points"].mean()})
        for col in ("fitted_accel_limit_mps2", "fitted_decel_limit_mps2", "known_regen_limit_kw"):
            if col in g and g[col].notna().any():
                row[col] = g[col].mean()
        if "n_calibration_trips" in g:
            row["calibration_trips"] = g["n_calibration_trips"].max()
        rows.append(row)
    return pd.DataFrame(rows)


#: the interval columns' prefixes of every scored interval (:meth:`Evaluated.interval_prefix`)
INTERVAL_PREFIXES = tuple(ev.interval_prefix(b) for ev in EVALUATED if ev.interval for b in BASES)


class _Columns:
    """The columns the evaluation adds to the trips table, NaN where not scored."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.cols: dict[str, np.ndarray] = {}

    def put(self, name: str, i, value) -> None:
        self.cols.setdefault(name, np.full(self.n, np.nan))[i] = value


def _with_modes(trips: pd.DataFrame, history: pd.DataFrame, specs, out: Path,
                signal_prior: bool = True, history_level: str | None = None) -> pd.DataFrame:
    """Each evaluated trip's WAPE and PE at departure for every :data:`EVALUATED` prediction,
    on the traction and the battery basis, learned per level from the history runs' trips (on
    the signal programs' prior, unless ``signal_prior`` is False); the P10/P90's coverage of
    the :data:`ecp.prediction.INTERVAL_MODES`. ``history_level``: learn every level from the
    history runs of that one level (an ordinary day) instead of its own."""

    if history.empty:
        return trips
    network = specs[0].network
    route_of = lambda line: line_route_cached(network, line)  # noqa: E731
    built = build_network(network)
    signals = signal_prior_of(built, route_of)
    cold = fit_lines(route_of, [], signals, sorted(set(trips["line_id"])))
    cols = _Columns(len(trips))
    for level in trips["traffic"].unique():
        h = history[(history["traffic"] == (history_level or level)) & history["finished"]]
        recs = _history_trips(out, h)
        if not recs:
            continue
        evaluated = [sp for sp in specs if not sp.history and sp.level == level]
        regen = known_regen_limit_w(evaluated[0]) if evaluated else None
        models = fit(route_of, recs, prior_of=signals if signal_prior else None,
                     regen_limit_w=regen)
        live = _live_traffic(built, route_of, out, h, recs)
        for i in np.flatnonzero((trips["traffic"] == level).to_numpy()):
            lm = models.lines.get(trips.iloc[i]["line_id"])
            if lm is not None and lm.driver is not None:  # what paper_fitted uses
                cols.put("fitted_accel_limit_mps2", i, lm.driver.accel_limit_mps2)
                cols.put("fitted_decel_limit_mps2", i, lm.driver.decel_limit_mps2)
                cols.put("known_regen_limit_kw", i, np.nan if regen is None else regen / 1e3)
        for run in trips.loc[trips["traffic"] == level, "run"].unique():
            _score_run(cols, trips, run, out, route_of, models, cold, live)
        for pre in INTERVAL_PREFIXES:
            cols.cols.setdefault(f"{pre}p90_covers_start", np.full(len(trips), np.nan))
        cols.put("n_calibration_trips", (trips["traffic"] == level).to_numpy(), models.n_calibration)
    # one concat, not one insert per column: the table has a few hundred scored columns
    added = pd.DataFrame(cols.cols, index=trips.index)
    return pd.concat([trips.drop(columns=added.columns, errors="ignore"), added], axis=1)


def _history_trips(out: Path, history: pd.DataFrame) -> list[TripSeries]:
    """The finished trips of the history runs in ``history``, each grouped by its run."""
    recs = []
    for run in history["run"].unique():
        path = out / "runs" / f"{run}.trace.parquet"
        if path.exists():
            trace = pd.read_parquet(path)
            done = set(history.loc[history["run"] == run, "trip_id"])
            recs += [TripSeries.from_trace(g, group=run)
                     for tid, g in trace.groupby("trip_id", sort=False) if tid in done]
    return recs


def _score_run(cols: _Columns, trips: pd.DataFrame, run: str, out: Path, route_of,
               models: Models, cold: dict, live) -> None:
    """Score every finished trip of one evaluated run (its trace and probe polls on disk)."""
    path = out / "runs" / f"{run}.trace.parquet"
    if not path.exists():
        return
    by_trip = dict(tuple(pd.read_parquet(path).groupby("trip_id", sort=False)))
    probe_path = out / "runs" / f"{run}.probe.parquet"
    replayed = (live.replay(pd.read_parquet(probe_path))
                if live is not None and probe_path.exists() else None)
    for i in np.flatnonzero(((trips["run"] == run) & trips["finished"]).to_numpy()):
        g = by_trip.get(trips.iloc[i]["trip_id"])
        if g is None or len(g) < 2:
            continue
        rec = TripSeries.from_trace(g, group=run)
        cols.put("aux_power_kw", i, rec.aux_power_w / 1e3)
        scored = _TripScore(cols, i, rec, route_of(rec.line_id),
                            g["distance_true_m"].to_numpy(), models)
        for ev in EVALUATED:
            model = (cold if ev.cold else models.lines).get(rec.line_id)
            mode = _runnable(ev, rec, model, replayed)
            if mode is not None:
                scored.add(ev, *mode.predict(model, rec.samples()))


def _runnable(ev: Evaluated, rec: TripSeries, model, replayed) -> PredictionMode | None:
    """The mode to run for ``ev`` on this trip, or None where the trip lacks what it reads
    (the adaptive ECP's columns, a line model, the run's probe polls)."""
    mode = ev.prediction_mode
    if mode.ecp_variant == "adaptive" and rec.energy_trip_adaptive_j is None:
        return None
    if mode.learns and model is None:
        return None
    if ev.live:
        if replayed is None:
            return None
        mode = with_step(mode, LiveDelay(lambda x: replayed.delay_series(x.line_id, x.distance_m,
                                                                         x.time_s)))
    return mode


class _TripScore:
    """One trip's scores into the columns: WAPE, PE at departure, interval coverage."""

    def __init__(self, cols: _Columns, i: int, rec: TripSeries, route, d_true_m, models: Models):
        self.cols, self.i, self.rec, self.models = cols, i, rec, models
        self.route = route
        self.points = route.distance_m - route.distance_m[0]
        self.d = d_true_m
        self.finals = {"traction": rec.final_traction_j, "battery": rec.final_battery_j}

    def add(self, ev: Evaluated, e: np.ndarray, t: np.ndarray) -> None:
        rec = self.rec
        for basis, pred in (("traction", e),
                            ("battery", battery_j(rec.elapsed_s, rec.aux_power_so_far_w, e, t))):
            tag = ev.name if basis == "traction" else f"battery_{ev.name}"
            final = self.finals[basis]
            if basis == "battery" or ev.traction_scored:
                self.cols.put(f"wape_{tag}_percent", self.i,
                              wape_at_points_percent(self.points, self.d, pred, final))
                self.cols.put(f"pe_start_{tag}_percent", self.i, 100 * abs(pred[0] - final) / final)
            if ev.interval:
                self._interval(ev, basis, pred, final)

    def _interval(self, ev: Evaluated, basis: str, pred: np.ndarray, final: float) -> None:
        progress = np.clip(self.rec.distance_m / self.route.length_m, 0.0, 1.0)
        iv = self.models.interval(ev.prediction_mode, basis, pred, progress)
        if iv is None:
            return
        lo, hi = iv
        pre, put, i, d, pts = ev.interval_prefix(basis), self.cols.put, self.i, self.d, self.points
        put(f"{pre}p90_start_kwh", i, hi[0] / J_PER_KWH)
        put(f"{pre}p90_covers_start", i, float(final <= hi[0]))
        put(f"{pre}interval_covers_start", i, float(lo[0] <= final <= hi[0]))
        k = np.minimum(np.searchsorted(np.maximum.accumulate(d), pts[pts <= d[-1]]), d.size - 1)
        put(f"{pre}p90_coverage_points", i, float(np.mean(final <= hi[k])))


def _live_traffic(built, route_of, out: Path, history: pd.DataFrame, recs):
    """The live-delay model of a level: usual probe speeds from its history runs' polls, usual
    bus times per edge from their trips; None without recorded polls."""

    polls = [pd.read_parquet(p) for run in history["run"].unique()
             if (p := out / "runs" / f"{run}.probe.parquet").exists()]
    if not polls:
        return None
    probe = pd.concat(polls, ignore_index=True)
    edges = tuple(dict.fromkeys(probe["edge_id"]))
    lines = line_edges_of(built, route_of, edges)
    usual_t = {}
    for ln, le in lines.items():
        mine = [(r.distance_m, r.time_s) for r in recs if r.line_id == ln]
        if mine:
            try:
                usual_t[ln] = usual_bus_times_s(le, mine)
            except InputError:
                pass
    return LiveTraffic(edges, lines, usual_speeds_mps(probe, edges), usual_t)


def _plots(out: Path, table: pd.DataFrame, examples: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    x = np.arange(len(table))
    for ax, basis, title in ((axes[0], "", "traction energy (the paper's E_trip)"),
                             (axes[1], "battery_", "battery energy (traction + auxiliaries)")):
        series = [(f"wape_{basis}{name}_mean_percent", f"wape_{basis}{name}_p95_percent",
                   f"ECP {name}") for name in MODES if f"wape_{basis}{name}_mean_percent" in table]
        if not basis:
            series.append(("baseline_wape_mean_percent", "baseline_wape_p95_percent",
                           "constant kWh/km (oracle)"))
        width = 0.8 / max(len(series), 1)
        for k, (mean, p95, label) in enumerate(series):
            pos = x - 0.4 + width * (k + 0.5)
            bars = ax.bar(pos, table[mean], width, label=f"{label}, mean")
            ax.plot(pos, table[p95], "v", color=bars.patches[0].get_facecolor(), ms=5)
        ax.plot([], [], "v", color="0.3", label="p95")
        ax.axhline(PAPER_WAPE_PERCENT, color="k", ls="--", lw=1, label="paper: 3.1 % (6 rural trips)")
        ax.set_xticks(x, table["traffic"])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("background traffic")
        ax.legend(fontsize=6)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("WAPE [%]")
    fig.tight_layout()
    fig.savefig(out / "wape_by_level.png", dpi=120)
    plt.close(fig)
    params = ecp.BusParams()
    for level, (trace, route, row) in examples.items():
        est = trace.rename(columns={"distance_true_m": "distance_m"})
        plot_energy(out / f"fig7_{level}.png", est, route,
                    title=f"{row['trip_id']} in {level} traffic: WAPE {row['wape_percent']:.1f} %")
        at = est.iloc[int(np.searchsorted(est["distance_m"].to_numpy(), 0.3 * route.length_m))]
        index = int(np.clip(np.searchsorted(route.distance_m, at["distance_ecp_m"]) - 1, 0,
                            route.n_points - 1))
        prof = ecp.predict_velocity(route, index, float(at["speed_mps"]), params)
        plot_velocity(out / f"fig6_{level}.png", est["distance_m"].to_numpy(),
                      est["speed_mps"].to_numpy(), prof, route)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m scenarios.evaluate`` (see the module docstring)."""

    ap = argparse.ArgumentParser(prog="python -m scenarios.evaluate", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter,
                                 epilog="exit status: 0 ok, 2 bad input or output location, "
                                        "3 some runs failed, 1 a bug")
    ap.add_argument("--network", default="adlershof", help="network of sumo_nets")
    ap.add_argument("--lines", default="X1,X2,X3", help="comma-separated lines of the network")
    ap.add_argument("--levels", default=",".join(LEVELS), help="comma-separated traffic levels")
    ap.add_argument("--seeds", type=int, default=3, help="evaluated runs per level (seeds 1..N)")
    ap.add_argument("--history-seeds", type=int, default=4,
                    help="runs per level (seeds 101, 102, ...) whose trips the modes beyond the "
                         "paper learn from; 0 evaluates the paper mode only")
    ap.add_argument("--start", default="07:00", metavar="HH:MM", help="first departure")
    ap.add_argument("--window-min", type=float, default=30.0, help="departures for this long [min]")
    ap.add_argument("--headway-min", type=float, default=10.0, help="between departures of a line [min]")
    ap.add_argument("--ambient-c", type=float, default=0.0,
                    help="ambient temperature [C] in [-50, 60]: sets the buses' HVAC power (0: winter)")
    ap.add_argument("--history-level", default=None, choices=LEVELS,
                    help="learn every level from history runs at this one level (an ordinary "
                         "day) instead of the level's own")
    ap.add_argument("--no-signal-prior", action="store_true",
                    help="learn the traffic-aware stops from the history trips alone, without the "
                         "signal programs as a prior")
    ap.add_argument("--ablate", default="",
                    help="switch sources of error off, comma-separated: signals, regen_limit, "
                         "driver, passengers, params, noise (see scenarios.plant.ablation)")
    ap.add_argument("--plant", default="testbed", metavar="MODEL",
                    help=f"the truth: {', '.join(PLANT_MODELS)} (scenarios.plant.external)")
    ap.add_argument("--history-ablate", default=None, metavar="NAMES",
                    help="the history runs' --ablate (default: the evaluated runs'); a changed day")
    ap.add_argument("--history-plant", default=None, metavar="MODEL",
                    help="the history runs' --plant (default: the evaluated runs'); a changed day")
    ap.add_argument("--ecp-loss-map", default="default", metavar="MAP",
                    help=f"the ECP's loss map: {', '.join(ECP_LOSS_MAPS)} (the evaluated truth's, "
                         "as a chassis dynamometer measures it; scenarios.loss_maps)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes")
    ap.add_argument("--out", type=Path, default=Path("out/evaluate"),
                    help="results directory (resumable: finished runs are kept)")
    return ap


def run_specs(args: argparse.Namespace) -> list[RunSpec]:
    """The evaluated and the history runs the parsed arguments ask for; InputError naming the
    flag on a bad value."""
    levels = tuple(x.strip() for x in args.levels.split(",") if x.strip())
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad or not levels:
        raise InputError(f"--levels: unknown level {(bad or [args.levels])[0]!r} (known: {', '.join(LEVELS)})")
    for flag, value, lo in (("--seeds", args.seeds, 1), ("--workers", args.workers, 1),
                            ("--history-seeds", args.history_seeds, 0)):
        if value < lo:
            raise InputError(f"{flag}: expected an integer >= {lo}, got {value}")
    for flag, value, hi in (("--window-min", args.window_min, 24 * 60.0),
                            ("--headway-min", args.headway_min, 24 * 60.0)):
        if not 0 < value <= hi:
            raise InputError(f"{flag}: expected a number in (0, {hi:g}], got {value:g}")
    start = _hhmm(args.start)
    if args.ecp_loss_map not in ECP_LOSS_MAPS:
        raise InputError(f"--ecp-loss-map: unknown loss map {args.ecp_loss_map!r} "
                         f"(known: {', '.join(ECP_LOSS_MAPS)})")
    if not -50.0 <= args.ambient_c <= 60.0:
        raise InputError(f"--ambient-c: must be in [-50, 60], got {args.ambient_c:g}")
    preflight_output_dir(args.out, "--out", require_replaceable=False)
    try:
        built = build_network(args.network)
    except InputError as exc:
        raise InputError(f"--network: {exc}") from None
    lines = tuple(x.strip() for x in args.lines.split(",") if x.strip())
    known = {ln.line_id for ln in built.lines}
    bad = [ln for ln in lines if ln not in known]
    if bad or not lines:
        raise InputError(f"--lines: line {(bad or [args.lines])[0]!r} not in network {args.network!r} "
                         f"(known: {', '.join(sorted(known))})")
    plant, history_plant = (_plant_model(flag, value) for flag, value in
                            (("--plant", args.plant),
                             ("--history-plant", args.history_plant or args.plant)))
    ablated = parse_ablations(args.ablate)
    history_ablated = (ablated if args.history_ablate is None
                       else _parsed("--history-ablate", args.history_ablate))
    window = (start, args.window_min * 60, args.headway_min * 60, args.out)
    specs = [RunSpec(args.network, lines, lv, s, *window, ambient_temperature_c=args.ambient_c,
                     ablate=ablated, plant_model=plant, ecp_loss_map=args.ecp_loss_map)
             for lv in levels for s in range(1, args.seeds + 1)]
    history_levels = [args.history_level] if args.history_level else levels
    specs += [RunSpec(args.network, lines, lv, 100 + s, *window, history=True,
                      ambient_temperature_c=args.ambient_c, ablate=history_ablated,
                      plant_model=history_plant, ecp_loss_map=args.ecp_loss_map)
              for lv in history_levels for s in range(1, args.history_seeds + 1)]
    return specs


def _plant_model(flag: str, value: str) -> str:
    if value not in PLANT_MODELS:
        raise InputError(f"{flag}: unknown plant model {value!r} "
                         f"(known: {', '.join(PLANT_MODELS)})")
    return value


def _parsed(flag: str, text: str) -> tuple[str, ...]:
    """:func:`parse_ablations` with the message naming ``flag``."""
    try:
        return parse_ablations(text)
    except InputError as exc:
        raise InputError(str(exc).replace("--ablate", flag, 1)) from None


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        rc = _run(run_specs(args), args)
        return EXIT_RUNS_FAILED if rc == 1 else rc  # _run's 1: some or all runs failed

    return run_cli(body)


def _run(specs, args) -> int:

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    todo = [s for s in specs if not (out / "runs" / f"{s.name}.parquet").exists()]
    results, failures = {}, []
    with ProcessPoolExecutor(max_workers=min(args.workers, max(len(todo), 1))) as pool:
        futs = {pool.submit(run_one, s): s for s in todo}
        bar = Progress(len(futs), "evaluate", "run")  # a bar on a terminal, else a line every 30 s
        for fut in as_completed(futs):
            spec = futs[fut]
            try:
                r = fut.result()
            except Exception as exc:  # a failed run is recorded, never stops the others
                failures.append(dict(run=spec.name, error=f"{type(exc).__name__}: {exc}",
                                     detail=traceback.format_exc(limit=3)))
                bar.update(failed=1)
                continue
            bar.update()
            results[spec] = r
            trips = r["trips"].copy()
            trips["run"] = spec.name
            trips["history_run"] = spec.history
            if not r["trace"].empty:
                keep = list(RECORDED_COLUMNS) + [c for c in ADAPTIVE_COLUMNS if c in r["trace"]]
                _save_atomic(r["trace"][keep], out / "runs" / f"{spec.name}.trace.parquet")
            if not r["probe"].empty:
                _save_atomic(r["probe"], out / "runs" / f"{spec.name}.probe.parquet")
            _save_atomic(trips, out / "runs" / f"{spec.name}.parquet")
            np.savez_compressed(out / "runs" / f"{spec.name}.samples.npz", **{
                f"{tid}|{k}": v for tid, smp in r["samples"].items() for k, v in smp.items()})
        bar.close()
    if failures:
        pd.DataFrame(failures).to_csv(out / "failures.csv", index=False)
    frames = [pd.read_parquet(out / "runs" / f"{s.name}.parquet") for s in specs
              if (out / "runs" / f"{s.name}.parquet").exists()]
    if not frames:
        print("error: no run finished; see failures.csv", file=sys.stderr)
        return 1
    trips = pd.concat(frames, ignore_index=True)
    history = trips[trips["history_run"]]
    trips = trips[~trips["history_run"]].reset_index(drop=True)
    if not (trips["finished"] & trips["wape_percent"].notna()).any():  # was a KeyError in _plots
        print(f"error: no trip of the {len(frames)} run(s) reached its last stop; nothing to evaluate "
              f"(see {out / 'runs'})", file=sys.stderr)
        return 2
    trips = _with_baseline(trips, specs, out)
    trips = _with_modes(trips, history, specs, out, signal_prior=not args.no_signal_prior,
                        history_level=args.history_level)
    _save_atomic(trips, out / "trips.parquet")
    table = summarize(trips)
    table.to_csv(out / "wape_by_level.csv", index=False)
    examples = {}
    for spec, r in results.items():
        level = spec.level
        if level in examples or r["trace"].empty or spec.history:
            continue
        row = r["trips"].sort_values("distance_km").iloc[-1]
        trace = r["trace"][r["trace"]["trip_id"] == row["trip_id"]]
        examples[level] = (trace, line_route_cached(args.network, row["line_id"]), row)
    _plots(out, table, examples)
    with pd.option_context("display.float_format", "{:.2f}".format, "display.width", 160):
        print(table.to_string(index=False))
    print(json.dumps({"out": str(out), "runs": len(frames), "failed": len(failures),
                      "trips": int(len(trips))}))
    return 0 if not failures else 1


def _with_baseline(trips: pd.DataFrame, specs, out: Path) -> pd.DataFrame:

    ok = trips["finished"] & trips["wape_percent"].notna()
    rates = trips[ok].groupby("line_id")["energy_per_km_kwh"].mean()
    network = specs[0].network
    values = np.full(len(trips), np.nan)
    cache = {}
    for i, row in enumerate(trips.itertuples()):
        if not ok.iloc[i]:
            continue
        if row.run not in cache:
            z = np.load(out / "runs" / f"{row.run}.samples.npz")
            cache = {row.run: {k: z[k] for k in z.files}}
        smp = {k.split("|")[1]: v for k, v in cache[row.run].items() if k.split("|")[0] == row.trip_id}
        route = line_route_cached(network, row.line_id)
        values[i] = baseline_wape(smp, route.distance_m - route.distance_m[0], rates[row.line_id])
    return trips.assign(baseline_wape_percent=values,
                        baseline_rate_kwh_per_km=trips["line_id"].map(rates))


if __name__ == "__main__":
    raise SystemExit(main())
