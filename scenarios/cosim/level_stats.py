"""Per traffic level: the buses' commercial speed, stops per km and energy per km.

    python -m scenarios.cosim.level_stats OUT [--network adlershof]

reads what ``python -m scenarios.evaluate --out OUT`` wrote (``trips.parquet``, or the runs
finished so far, and the runs' ``*.trace.parquet``), takes the trips that drove their whole route (no teleport), and writes
``OUT/level_stats.csv`` and prints it as a Markdown table: per level the trips, seeds,
commercial speed (route length over trip time, dwell included) [km/h], stops per km (every
standstill the bus came to, bus stops included), stops per km away from bus stops (the same
less the line's bus stops: signals and queues), traction and battery energy per km
[kWh/km], and SUMO's teleports per run; then where the traction energy goes
(:func:`road_work_terms`): the work the buses put into speeding up, against air and rolling
resistance, the traction drawn and the energy regenerated, per km; and the speed-up episodes
(:func:`speed_ups`) per km, their mean peak speed [km/h] and the kinetic energy per kg they
add per km [J/kg/km].
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ebus.glossary import J_PER_KWH, S_PER_H, TRAFFIC_LEVEL_NAMES
from ecp.errors import InputError
from scenarios.plant import FleetDistributions
from scenarios.plant.powertrain import G_MPS2, air_density_kgpm3
from sumo_nets.build import build_network

#: a bus is standing below this speed [m/s] and has driven off above the second
STILL_MPS, MOVING_MPS = 0.1, 1.0


def standstills(speed_mps: np.ndarray) -> int:
    """Number of times a speed series comes to a standstill after having driven (hysteresis
    between :data:`STILL_MPS` and :data:`MOVING_MPS`, so that creeping in a queue is one)."""
    count, moving = 0, False
    for v in np.asarray(speed_mps, dtype=float).tolist():
        if moving and v < STILL_MPS:
            count, moving = count + 1, False
        elif v > MOVING_MPS:
            moving = True
    return count


#: a speed-up episode starts when the speed rises by more than this in a step, and lasts
#: until it falls by more than this [m/s]
EPISODE_DV_MPS = 0.05


def speed_ups(speed_mps) -> tuple[int, float, float]:
    """Speed-up episodes of a speed series: (count, sum of their peak speeds [m/s], sum of their
    kinetic gains ``(v_peak^2 - v_start^2) / 2`` [J/kg]).

    An episode starts at a step where the speed rises by more than :data:`EPISODE_DV_MPS` and
    runs until it falls by more than that (a plateau at cruise belongs to the episode).
    """
    v = np.asarray(speed_mps, dtype=float)
    dv = np.diff(v)
    n, peaks, gain, i = 0, 0.0, 0.0, 0
    while i < len(dv):
        if dv[i] <= EPISODE_DV_MPS:
            i += 1
            continue
        j = i
        while j < len(dv) and dv[j] >= -EPISODE_DV_MPS:
            j += 1
        top = float(v[i:j + 1].max())
        n, peaks, gain, i = n + 1, peaks + top, gain + 0.5 * (top ** 2 - v[i] ** 2), j
    return n, peaks, gain


#: the columns of :func:`road_work_terms` [J], in the level table per km [kWh/km]
WORK_TERMS = ("inertial_positive", "aero", "rolling", "traction_drawn", "traction_regenerated")


def road_work_terms(time_s, speed_mps, mass_kg, traction_power_w, *, ambient_temperature_c: float = 0.0,
                    fleet: FleetDistributions = FleetDistributions()) -> dict[str, float]:
    r"""Where one trip's traction energy goes, from its trace [J].

    Parameters
    ----------
    time_s, speed_mps, mass_kg, traction_power_w : (n,) the trace at its steps (mass: the
        ECAS reading the ECP used; power: the truth's traction power at the inverter).
    ambient_temperature_c : sets the air density [C].
    fleet : the fleet's distributions; the centres of its ranges are used (the trace does not
        record each bus's drawn parameters, so the terms are those of the nominal bus).

    Notes
    -----
    With :math:`a = \Delta v / \Delta t` and :math:`\bar v` the mean speed of each step:

    .. math:: W_{inertial+} = \sum \max\big((m + m_{rot})\, a\, \bar v, 0\big) \Delta t,\quad
              W_{aero} = \sum \tfrac12 \rho C_d A\, \bar v^3 \Delta t,\quad
              W_{roll} = \sum m g c_{r0} (1 + \bar v / v_{cr})\, \bar v\, \Delta t

    and the drawn / regenerated traction energy the positive / negative parts of
    :math:`\sum P \Delta t`. Without wind and grade (Adlershof is flat).
    """
    t, v = np.asarray(time_s, float), np.asarray(speed_mps, float)
    m, p = np.asarray(mass_kg, float), np.asarray(traction_power_w, float)
    dt, vbar = np.diff(t), 0.5 * (v[1:] + v[:-1])
    a = np.diff(v) / np.where(dt > 0, dt, np.inf)
    centre = lambda r: 0.5 * (r[0] + r[1])  # noqa: E731
    m_rot, cd, cr = centre(fleet.rotating_inertia_kg), centre(fleet.drag_coef), centre(fleet.rolling_coef)
    rho = float(air_density_kgpm3(ambient_temperature_c))
    mm = 0.5 * (m[1:] + m[:-1])
    step_j = p[1:] * dt  # the power reported at the end of each step, over the step
    return dict(inertial_positive=float(np.sum(np.maximum((mm + m_rot) * a * vbar, 0.0) * dt)),
                aero=float(np.sum(0.5 * rho * cd * fleet.frontal_area_m2 * vbar ** 3 * dt)),
                rolling=float(np.sum(mm * G_MPS2 * cr * (1.0 + vbar / fleet.rolling_speed_mps) * vbar * dt)),
                traction_drawn=float(np.sum(np.maximum(step_j, 0.0))),
                traction_regenerated=float(-np.sum(np.minimum(step_j, 0.0))))


def _trace_terms(out: Path, ok: pd.DataFrame) -> tuple[dict, dict]:
    """Standstills, :func:`road_work_terms` and :func:`speed_ups` of every trip, from the runs' traces."""
    stops, terms, ups = {}, {}, {}
    cols = ["trip_id", "time_s", "speed_mps", "mass_ecp_kg", "traction_power_true_w"]
    for run in ok["run"].unique():
        tr = pd.read_parquet(Path(out) / "runs" / f"{run}.trace.parquet", columns=cols)
        for tid, g in tr.groupby("trip_id", sort=False):
            stops[(run, tid)] = standstills(g["speed_mps"].to_numpy())
            ups[(run, tid)] = speed_ups(g["speed_mps"].to_numpy())
            terms[(run, tid)] = road_work_terms(g["time_s"], g["speed_mps"], g["mass_ecp_kg"],
                                                g["traction_power_true_w"])
    return stops, terms, ups


def level_table(out: Path, network: str = "adlershof") -> pd.DataFrame:
    """The per-level table (see the module docstring)."""

    path = Path(out) / "trips.parquet"
    runs = sorted((Path(out) / "runs").glob("*-s*.parquet"))
    runs = [p for p in runs if not p.name.endswith((".trace.parquet", ".probe.parquet"))]
    if path.is_file():
        trips = pd.read_parquet(path)
    elif runs:  # an evaluation still running: the runs finished so far
        trips = pd.concat([pd.read_parquet(p) for p in runs], ignore_index=True)
    else:
        raise InputError(f"{path}: not found (run python -m scenarios.evaluate --out {out} first)")
    n_stops = {ln.line_id: len(ln.stops) for ln in build_network(network).lines}
    ok = trips[trips["finished"].astype(bool) & ~trips["teleported"].astype(bool)].copy()
    stops, terms, ups = _trace_terms(out, ok)
    keys = list(zip(ok["run"], ok["trip_id"]))
    ok["stops"] = [stops.get(k, np.nan) for k in keys]
    for i, name in enumerate(("speed_ups", "peak_sum_mps", "kinetic_gain_jpkg")):
        ok[name] = [ups[k][i] if k in ups else np.nan for k in keys]
    for name in WORK_TERMS:
        ok[name] = [terms[k][name] if k in terms else np.nan for k in keys]
    ok["other_stops"] = ok["stops"] - ok["line_id"].map(n_stops)
    rows = []
    for level in [lv for lv in TRAFFIC_LEVEL_NAMES if lv in set(ok["traffic"])]:
        g = ok[ok["traffic"] == level]
        km = g["distance_km"].sum()
        runs = trips[trips["traffic"] == level].groupby("run")["teleports_run"].first()
        rows.append(dict(
            traffic=level, trips=len(g), seeds=g["seed"].nunique(),
            commercial_speed_kmh=km / (g["duration_s"].sum() / S_PER_H),
            stops_per_km=g["stops"].sum() / km, stops_away_from_bus_stops_per_km=g["other_stops"].sum() / km,
            traction_kwh_per_km=g["energy_traction_true_kwh"].sum() / km,
            battery_kwh_per_km=g["energy_battery_true_kwh"].sum() / km,
            wape_paper_mean_percent=g["wape_percent"].mean(),
            teleports_per_run=runs.mean(), trips_not_finished=int((trips["traffic"] == level).sum() - len(g)),
            speed_ups_per_km=g["speed_ups"].sum() / km,
            speed_up_mean_peak_kmh=3.6 * g["peak_sum_mps"].sum() / g["speed_ups"].sum(),
            kinetic_gain_j_per_kg_per_km=g["kinetic_gain_jpkg"].sum() / km,
            **{f"{name}_kwh_per_km": g[name].sum() / J_PER_KWH / km for name in WORK_TERMS}))
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame) -> str:
    """A Markdown table, floats with two decimals."""
    cell = lambda v: f"{v:.2f}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = ["| " + " | ".join(table.columns) + " |", "|" + " --- |" * len(table.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.cosim.level_stats", description=__doc__.split("\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--network", default="adlershof")
    args = ap.parse_args(argv)
    try:
        table = level_table(args.out, args.network)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table.to_csv(args.out / "level_stats.csv", index=False)
    print(markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
