"""The starter scenario of an imported city: ``scenario.toml`` for the chosen service day.

One job: turn the import's scenario lines into a scenario file that
``python -m scheduler.run --scenario DIR/scenario.toml`` runs as it is. Every value derived
from the feed says so in a comment; the rest are the project's defaults a planner should set
for their city (battery, charger power, tariff, temperature).

* headways: per clock hour, 60 min / the number of the line's GTFS trips leaving the shared
  terminal in that hour; equal neighbouring hours are merged into one band;
* ``running_time_min``: the GTFS scheduled time of the line's patterns plus its stop-less
  connections at :data:`sumo_nets.import_plan.CONNECTION_SPEED_MPS`, rounded up;
* fleet: per line ceil((running time + turnaround) / shortest headway), summed, and 10 %
  spares (at least one); the feed's ``block_id`` count is reported beside it where present.
"""

from __future__ import annotations

import math

import numpy as np
from ecp.errors import InputError



def format_hhmm(time_s: float) -> str:
    """Seconds after midnight -> ``"HH:MM"`` (the scenario format; whole minutes here)."""
    s = int(round(time_s))
    return f"{s // 3600:02d}:{s // 60 % 60:02d}" + (f":{s % 60:02d}" if s % 60 else "")

__all__ = ["headway_bands", "starter_scenario"]

_MAX_HOUR = 30  # the scenario format's latest time is 30:00
_TURNAROUND_MIN = 5


def headway_bands(departures_s: np.ndarray) -> list[tuple[float, float, float]]:
    """(start_s, end_s, headway_min) per run of clock hours with the same number of departures."""
    hours = np.floor(np.asarray(departures_s, dtype=float) / 3600.0).astype(int)
    hours = hours[(hours >= 0) & (hours < _MAX_HOUR)]
    bands: list[tuple[float, float, float]] = []
    for h, n in zip(*np.unique(hours, return_counts=True)):
        minutes = round(60.0 / n, 2)
        if bands and bands[-1][1] == h * 3600.0 and bands[-1][2] == minutes:
            bands[-1] = (bands[-1][0], (h + 1) * 3600.0, minutes)
        else:
            bands.append((h * 3600.0, (h + 1) * 3600.0, minutes))
    return bands


def _blocks(ctx: dict, route_ids: set[str]) -> int:
    ex = ctx["extras"]
    trips = ctx["day_trips"][ctx["day_trips"]["route_id"].isin(route_ids)]
    b = ex.loc[trips["trip_id"], "block_id"]
    return int(b[b != ""].nunique())


def starter_scenario(ctx: dict) -> tuple[str, dict]:
    """The scenario text and what it chose (first departure, buses, bands per line)."""
    plan, date = ctx["plan"], ctx["date"]
    lines, first, buses = [], math.inf, 0
    for lid in plan.scenario_lines:
        bands = headway_bands(plan.departures_s[lid])
        if not bands:
            continue
        run_min = max(1, math.ceil(plan.cycle_s[lid] / 60.0))
        buses += math.ceil((run_min + _TURNAROUND_MIN) / min(b[2] for b in bands))
        first = min(first, bands[0][0])
        lines.append((lid, run_min, bands))
    if not lines:

        raise InputError("nothing usable: no scenario line has a departure before 30:00")
    spares = max(1, math.ceil(0.1 * buses))
    start, end = min(b[0] for _, _, bs in lines for b in bs), max(b[1] for _, _, bs in lines for b in bs)
    route_ids = {r["route_id"] for r in plan.routes if r["line_id"] in {lid for lid, _, _ in lines}}
    n_blocks = _blocks(ctx, route_ids)
    term = plan.busstops[plan.terminal]
    terminals = sorted({plan.terminal_of.get(lid, plan.terminal) for lid, _, _ in lines})
    several = terminals != [plan.terminal]
    name = ctx["req"].osm.name.split(".")[0]
    out = [
        f"# Starter scenario made by `python -m sumo_nets import` from {ctx['req'].osm.name} and "
        f"{ctx['req'].gtfs.name}.",
        f"# Service day {date.isoformat()} ({date.strftime('%A')}, {ctx['date_how']}).",
        (f"# Lines: the {len(lines)} busiest round trips through the shared terminal {plan.terminal} "
         f"({term['name']}); see import_report.md for the others and why they are left out."
         if not several else
         f"# Lines: the {len(lines)} busiest round trips, turning at {len(terminals)} terminals; the depot and "
         f"the charger are at {plan.terminal} ({term['name']}), the stop most lines pass; deadheads join them."),
        "# Headways: GTFS departures at the terminal per clock hour; running_time_min: GTFS scheduled",
        "# time plus the stop-less connections at 18 km/h. Battery, charger, tariff and temperature are",
        "# the project's defaults: set your city's.",
        "", "[scenario]", f'name = "{name}-{date.isoformat()}"', 'network = "."   # this folder',
        "seed = 1", 'traffic = "light"', f'service_start = "{format_hhmm(start)}"',
        f'service_end = "{format_hhmm(end)}"', "step_length_s = 1.0", "observe_interval_s = 10.0",
        'prediction_mode = "paper"', "ambient_temperature_c = 10.0", "",
    ]
    for lid, run_min, bands in lines:
        ln = plan.lines[lid]
        at = f", from {plan.terminal_of[lid]}" if several else ""
        out += ["[[lines]]", f'id = "{lid}"   # {ln.description}{at}', f"running_time_min = {run_min}", "headways = ["]
        out += [f'    {{ from = "{format_hhmm(a)}", to = "{format_hhmm(b)}", minutes = {m:g} }},' for a, b, m in bands]
        out += ["]", ""]
    blocks = f"; the feed's blocks on these routes that day: {n_blocks}" if n_blocks else ""
    out += ["[fleet]", f"# per line ceil((running time + {_TURNAROUND_MIN} min) / shortest headway), summed{blocks}",
            f"buses = {buses}", f"spares = {spares}"]
    if several:
        out += [f'depot = "{plan.terminal}"   # {term["name"]}: pull-out, pull-in and charging deadheads from here']
    out += ["battery_kwh = 288.0", "soc_min = 0.10", "soc_max = 0.95",
            "reserve_soc = 0.20", "initial_soc = 0.90", f"min_turnaround_min = {_TURNAROUND_MIN}", "",
            "[[chargers]]", 'id = "T-1"', f'location = "{plan.terminal}"   # ' + ("the depot" if several else "the shared terminal"),
            "power_kw = 150.0", f"points = {min(4, len(lines))}", "",
            "[planning]",
            'energy_source = "history"   # plan on simulated ordinary days (3 extra SUMO days on the first run, cached)',
            "safety_margin = 1.15", 'method = "auto"', "milp_time_limit_s = 30.0", "",
            "[outputs]", "trace_every_s = 1.0", "plots = true", ""]
    info = {"first_departure": format_hhmm(first), "until_one_hour_after": format_hhmm(first + 3600.0),
            "service_start": format_hhmm(start), "service_end": format_hhmm(end), "buses": buses, "spares": spares,
            "gtfs_blocks": n_blocks, "depot": plan.terminal, "terminals": terminals, "lines": {lid: {"running_time_min": r, "bands": len(b),
                                                     "departures": int(len(plan.departures_s[lid]))}
                                               for lid, r, b in lines}}
    return "\n".join(out), info
