"""The battery-basis error at a trip's departure split into traction and auxiliaries, and the
predicted trip time against the driven one (docs/modes.md, "The battery basis at `congested`,
measured apart"). Reads finished evaluation runs only (no SUMO):

    python benchmarks/battery_basis_split.py RUNS_DIR HISTORY_LEVEL [EVALUATED_LEVEL]

with RUNS_DIR an evaluation's ``runs/`` (``<level>-h101..103`` history, ``<level>-s1..3``
evaluated; Adlershof, lines X1-X3). Prints one row per trip and the means [kWh, s].
"""
import sys
import numpy as np, pandas as pd
from pathlib import Path
from ebus.glossary import J_PER_KWH
from ecp.prediction import (fit, TripSeries, CALIBRATED, CALIBRATED_UNSCALED, DWELL_AUX, TRAFFIC_AWARE, PAPER,
                            battery_j)
from scenarios.cosim.engine import line_route_cached
from scenarios.modes import signal_prior_of
from sumo_nets.build import build_network

RUNS = Path(sys.argv[1])
hist_level = sys.argv[2]
eval_level = sys.argv[3] if len(sys.argv) > 3 else "congested"
mode = CALIBRATED
route_of = lambda ln: line_route_cached("adlershof", ln)
signals = signal_prior_of(build_network("adlershof"), route_of)

def recs(run):
    tr = pd.read_parquet(RUNS / f"{run}.trace.parquet")
    rows = pd.read_parquet(RUNS / f"{run}.parquet")
    done = set(rows.loc[rows["finished"] & rows["wape_percent"].notna(), "trip_id"])
    return [(TripSeries.from_trace(g, group=run), g, rows.set_index("trip_id").loc[tid])
            for tid, g in tr.groupby("trip_id", sort=False) if tid in done]

hist = [r for s in (101, 102, 103) for r, _, _ in recs(f"{hist_level}-h{s}")]
models = fit(route_of, hist, prior_of=signals)
print("history", hist_level, "trips", len(hist), "mean duration", np.mean([r.elapsed_s[-1] for r in hist]).round(0),
      "mean aux kW", (np.mean([r.aux_power_w for r in hist]) / 1e3).round(2))
out = []
for s in (1, 2, 3):
    for rec, g, row in recs(f"{eval_level}-s{s}"):
        m = models.lines[rec.line_id]
        x = rec.samples()
        e, t = mode.predict(m, x)
        _, t_dw = DWELL_AUX.predict(m, x)
        _, t_ta = TRAFFIC_AWARE.predict(m, x)
        b = battery_j(rec.elapsed_s, rec.aux_power_w, e, t)
        T = rec.elapsed_s[-1]
        aux_inst = g["hv_power_true_w"].to_numpy() - g["traction_power_true_w"].to_numpy()
        q = models.interval(mode, "battery", b, np.clip(rec.distance_m / route_of(rec.line_id).length_m, 0, 1))
        out.append(dict(trip=rec.line_id + "/" + g["trip_id"].iloc[0], T=T, t_pred0=t[0], t_ecp0=rec.time_remaining_s[0],
                        t_dwell0=t_dw[0] - rec.time_remaining_s[0], t_extra0=t_ta[0] - rec.time_remaining_s[0],
                        aux_kw=rec.aux_power_w / 1e3, aux_first60_kw=aux_inst[:60].mean() / 1e3,
                        trac_pred=e[0] / J_PER_KWH, trac_true=rec.final_traction_j / J_PER_KWH,
                        aux_pred=rec.aux_power_w * t[0] / J_PER_KWH, aux_true=rec.aux_power_w * T / J_PER_KWH,
                        aux_true_integral=np.sum(aux_inst[1:] * np.diff(g["time_s"].to_numpy())) / J_PER_KWH,
                        batt_pred=b[0] / J_PER_KWH, batt_true=rec.final_battery_j / J_PER_KWH,
                        plant_terminal=row["energy_battery_true_kwh"], plant_traction=row["energy_traction_true_kwh"],
                        p90=q[1][0] / J_PER_KWH))
d = pd.DataFrame(out)
d["err_trac"] = d.trac_pred - d.trac_true
d["err_aux"] = d.aux_pred - d.aux_true
d["err_batt"] = d.batt_pred - d.batt_true
d["covered"] = d.batt_true <= d.p90
pd.set_option("display.width", 250)
print(d.round(2).to_string())
mean = d.drop(columns="trip").mean()
print(mean.round(3).to_string())
print("mean |err| kWh: trac %.3f aux %.3f batt %.3f; signed: trac %.3f aux %.3f batt %.3f" % (
    d.err_trac.abs().mean(), d.err_aux.abs().mean(), d.err_batt.abs().mean(), d.err_trac.mean(), d.err_aux.mean(), d.err_batt.mean()))
print("start PE batt %% (sum|err|/sum true) %.2f, trac share of signed err %.2f, aux share %.2f" % (
    100 * d.err_batt.abs().sum() / d.batt_true.sum(), d.err_trac.sum() / d.err_batt.sum(), d.err_aux.sum() / d.err_batt.sum()))
