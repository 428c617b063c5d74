"""The battery-basis error at a trip's departure split into traction and auxiliaries, and the
predicted trip time against the driven one (docs/modes.md, "The battery basis at `congested`,
measured apart"). Reads finished evaluation runs only (no SUMO):

    python benchmarks/battery_basis_split.py RUNS_DIR HISTORY_LEVEL [EVALUATED_LEVEL]

with RUNS_DIR an evaluation's ``runs/`` (``<level>-h101..103`` history, ``<level>-s1..3``
evaluated; Adlershof, lines X1-X3). Prints one row per trip and the means [kWh, s].
"""
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ebus.glossary import J_PER_KWH
from ecp.prediction import CALIBRATED, DWELL_AUX, TRAFFIC_AWARE, TripSeries, battery_j, fit
from scenarios.cosim.engine import line_route_cached
from scenarios.modes import signal_prior_of
from sumo_nets.build import build_network


def finished_trips(runs: Path, run: str):
    """(TripSeries, trace rows, trip row) of each finished trip of one run."""
    trace = pd.read_parquet(runs / f"{run}.trace.parquet")
    rows = pd.read_parquet(runs / f"{run}.parquet").set_index("trip_id")
    done = set(rows.index[rows["finished"] & rows["wape_percent"].notna()])
    return [(TripSeries.from_trace(g, group=run), g, rows.loc[tid])
            for tid, g in trace.groupby("trip_id", sort=False) if tid in done]


def split(rec: TripSeries, g: pd.DataFrame, row, model, models, length_m: float) -> dict:
    """One trip's predicted and true parts at departure [kWh], times [s]."""
    x = rec.samples()
    e, t = CALIBRATED.predict(model, x)
    t_dwell = DWELL_AUX.predict(model, x)[1][0] - x.time_remaining_s[0]
    t_extra = TRAFFIC_AWARE.predict(model, x)[1][0] - x.time_remaining_s[0]
    b = battery_j(rec.elapsed_s, rec.aux_power_so_far_w, e, t)  # what the scorer predicts
    T = float(rec.elapsed_s[-1])
    aux = g["hv_power_true_w"].to_numpy() - g["traction_power_true_w"].to_numpy()
    _, hi = models.interval(CALIBRATED, "battery", b[:1], np.zeros(1))
    kwh = 1.0 / J_PER_KWH
    return dict(trip=g["trip_id"].iloc[0], T=T, t_pred0=t[0], t_ecp0=x.time_remaining_s[0],
                t_dwell0=t_dwell, t_extra0=t_extra, aux_kw=rec.aux_power_w / 1e3,
                aux_start_kw=rec.aux_power_so_far_w[0] / 1e3,
                aux_first60_kw=aux[:60].mean() / 1e3,
                trac_pred=e[0] * kwh, trac_true=rec.final_traction_j * kwh,
                aux_pred=rec.aux_power_so_far_w[0] * t[0] * kwh, aux_true=rec.aux_power_w * T * kwh,
                batt_pred=b[0] * kwh, batt_true=rec.final_battery_j * kwh,
                plant_terminal=row["energy_battery_true_kwh"], p90=hi[0] * kwh)


def main(argv) -> None:
    runs, hist_level = Path(argv[0]), argv[1]
    eval_level = argv[2] if len(argv) > 2 else "congested"
    route_of = lambda ln: line_route_cached("adlershof", ln)  # noqa: E731
    signals = signal_prior_of(build_network("adlershof"), route_of)
    hist = [r for s in (101, 102, 103) for r, _, _ in finished_trips(runs, f"{hist_level}-h{s}")]
    models = fit(route_of, hist, prior_of=signals)
    print("history", hist_level, "trips", len(hist),
          "mean duration [s]", round(float(np.mean([r.elapsed_s[-1] for r in hist]))))
    d = pd.DataFrame([split(rec, g, row, models.lines[rec.line_id], models,
                            route_of(rec.line_id).length_m)
                      for s in (1, 2, 3) for rec, g, row in finished_trips(runs, f"{eval_level}-s{s}")])
    for part in ("trac", "aux", "batt"):
        d[f"err_{part}"] = d[f"{part}_pred"] - d[f"{part}_true"]
    d["covered"] = d["batt_true"] <= d["p90"]
    pd.set_option("display.width", 250)
    print(d.round(2).to_string())
    print(d.drop(columns="trip").mean().round(3).to_string())
    print("mean abs error [kWh]: traction %.3f, auxiliaries %.3f, battery %.3f" % tuple(
        d[f"err_{p}"].abs().mean() for p in ("trac", "aux", "batt")))
    print("share of the signed battery error: traction %.2f, auxiliaries %.2f" % (
        d.err_trac.sum() / d.err_batt.sum(), d.err_aux.sum() / d.err_batt.sum()))


if __name__ == "__main__":
    main(sys.argv[1:])
