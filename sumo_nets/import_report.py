"""The import report a planner acts on: ``import_report.json``, ``import_report.md``, a printed summary.

One job: say, per route and pattern, how much of the feed reached the net (stops placed of
the trip's stops, built length against the GTFS shape length between the same stops), what
was dropped and why, which routes are in the starter scenario, and what netconvert did to the
signal programs.
"""

from __future__ import annotations

import math
from collections import Counter

__all__ = ["build_report", "report_markdown", "summary_text"]

#: Built length over shape length above this is flagged as a probable detour.
DETOUR_RATIO = 1.25


def _signals(net, options) -> dict:
    types, cycles = Counter(), []
    for tls in net.getTrafficLights():
        for prog in tls.getPrograms().values():
            types[prog.getType()] += 1
            cycles.append(sum(float(p.duration) for p in prog.getPhases()))
    long = sum(c > 120.0 for c in cycles)
    opt = list(options)
    adjusted = (f"netconvert {' '.join(opt)}: {types.get('actuated', 0)} of {sum(types.values())} programs are "
                f"actuated (they skip phases nobody requests)") if "--tls.default-type" in opt else \
        "none (netconvert's fixed-time programs as they are)"
    return {"programs": int(sum(types.values())), "by_type": dict(types),
            "max_cycle_s": round(max(cycles), 1) if cycles else None,
            "programs_cycle_over_120_s": int(long), "adjusted": adjusted}


def _num(x):
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


def _pattern_row(p) -> dict:
    built, shape = _num(p.built_length_m), _num(p.shape_length_m)
    ratio = round(built / shape, 3) if built and shape else None
    notes = []
    if ratio is not None and ratio > DETOUR_RATIO:
        notes.append(f"built route {ratio:.2f} x the shape: probable detour (check the stops' lanes and turns)")
    if p.matched is None:
        notes.append("not built: fewer than two stops could be routed")
    if p.shape_followed:
        notes.append("re-routed through the GTFS shape (the shortest path between its stops was off the shape)")
    return {"pattern_id": p.pattern_id, "direction_id": p.direction_id, "trips_day": len(p.trip_ids),
            "stops_placed": len(p.stop_ids), "stops_total": len(p.full_stop_ids),
            "built_length_m": built, "shape_followed": p.shape_followed, "shape_id": p.shape_id, "shape_length_m": shape, "built_over_shape": ratio,
            "dropped": p.dropped, "notes": notes}


def build_report(ctx: dict, scenario: dict) -> dict:
    """The report as plain data (what ``import_report.json`` holds)."""
    plan, stops = ctx["plan"], ctx["stops"]
    served = {s["gtfs_stop_id"] for s in plan.busstops.values()}
    by_route: dict[str, list] = {}
    for p in ctx["patterns"]:
        by_route.setdefault(p.route_id, []).append(_pattern_row(p))
    routes = []
    for r in plan.routes:
        routes.append({**r, "patterns_built": by_route.pop(r["route_id"], [])})
    for rid, rows in sorted(by_route.items()):  # routes whose every pattern failed to route
        routes.append({"line_id": "", "route_id": rid, "route_short_name": "", "patterns": [], "connections_m": [],
                       "status": "no pattern could be routed", "in_scenario": False, "patterns_built": rows,
                       "trips_day": sum(x["trips_day"] for x in rows)})
    names = ctx["routes"].set_index("route_id")["route_short_name"]
    for r in routes:
        r["route_short_name"] = r["route_short_name"] or str(names.get(r["route_id"], ""))
    outside = [{"route_id": u.route_id, "route_short_name": str(names.get(u.route_id, "")), "trips_day": int(u.n_trips),
                "reason": "no trip has two consecutive stops with a bus lane inside the extract"}
               for u in ctx["unclipped"].itertuples(index=False)
               if u.route_id not in {r["route_id"] for r in routes}]
    unplaced = stops[~stops["stop_id"].isin(served)]
    return {
        "inputs": {"osm": str(ctx["req"].osm), "gtfs": str(ctx["req"].gtfs),
                   "netconvert_options": list(ctx["options"])},
        "service_date": ctx["date"].isoformat(), "service_date_weekday": ctx["date"].strftime("%A"),
        "service_date_how": ctx["date_how"],
        "warnings": list(ctx["warnings"]),
        "counts": {"bus_routes_considered": int(ctx["routes"]["route_id"].nunique()),
                   "bus_trips_day": int(len(ctx["day_trips"])),
                   "routes_with_built_patterns": sum(1 for r in routes if r["patterns_built"]),
                   "patterns_built": sum(p.matched is not None for p in ctx["patterns"]),
                   "patterns_not_built": sum(p.matched is None for p in ctx["patterns"]),
                   "round_trip_lines": len(plan.lines), "scenario_lines": len(plan.scenario_lines),
                   "stops_inside": int(len(stops)), "stops_with_bus_lane": int(stops["placeable"].sum()),
                   "stops_placed": len(served), "busstops_written": len(plan.busstops)},
        "signals": _signals(ctx["net"], ctx["options"]),
        "terminal": {"busstop_id": plan.terminal, "name": plan.busstops[plan.terminal]["name"],
                     "gtfs_stop_id": plan.busstops[plan.terminal]["gtfs_stop_id"]},
        "scenario": scenario,
        "routes": routes,
        "routes_outside": outside,
        "stops_not_placed": [{"stop_id": s.stop_id, "stop_name": s.stop_name,
                              "reason": s.reason or "no trip of the day serves it within a built pattern"}
                             for s in unplaced.itertuples(index=False)],
    }


def report_markdown(rep: dict) -> str:
    """The report as Markdown (``import_report.md``)."""
    c, sig, sc = rep["counts"], rep["signals"], rep["scenario"]
    out = [f"# Import report: {rep['inputs']['osm']} + {rep['inputs']['gtfs']}", "",
           f"Service day **{rep['service_date']}** ({rep['service_date_weekday']}, {rep['service_date_how']}).", ""]
    out += [f"- warning: {w}" for w in rep["warnings"]]
    out += [f"- {c['bus_trips_day']} bus trips of {c['bus_routes_considered']} bus routes run that day; "
            f"{c['routes_with_built_patterns']} routes have built patterns ({c['patterns_built']} patterns built, "
            f"{c['patterns_not_built']} not).",
            f"- stops: {c['stops_inside']} inside the extract, {c['stops_with_bus_lane']} with a bus lane within "
            f"100 m, {c['stops_placed']} placed ({c['busstops_written']} busStops).",
            f"- round-trip lines: {c['round_trip_lines']}; in the starter scenario: {c['scenario_lines']} through the "
            f"terminal {rep['terminal']['busstop_id']} ({rep['terminal']['name']}).",
            f"- first departure {sc['first_departure']}; service {sc['service_start']}-{sc['service_end']}; "
            f"fleet {sc['buses']} + {sc['spares']} spare(s).",
            f"- signals: {sig['programs']} programs {sig['by_type']}, longest cycle {sig['max_cycle_s']} s, "
            f"{sig['programs_cycle_over_120_s']} over 120 s; adjusted: {sig['adjusted']}.", "",
            "## Routes and patterns", "",
            "| route | line | in scenario | pattern | dir | trips | stops placed/total | built m | shape m | built/shape |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rep["routes"]:
        for p in r["patterns_built"]:
            out.append(f"| {r['route_short_name']} ({r['route_id']}) | {r['line_id']} | "
                       f"{'yes' if r['in_scenario'] else 'no'} | {p['pattern_id']} | {p['direction_id']} | "
                       f"{p['trips_day']} | {p['stops_placed']}/{p['stops_total']} | {p['built_length_m']} | "
                       f"{p['shape_length_m']} | {p['built_over_shape']} |")
    out += ["", "## Why routes or lines are left out", ""]
    for r in rep["routes"]:
        if r["status"]:
            out.append(f"- {r['route_short_name']} ({r['route_id']}): {r['status']}")
        if r.get("trimmed_stops"):
            out.append(f"- {r['route_short_name']} ({r['route_id']}): left out of the round trip (no way back from "
                       f"them inside the extract, or not reachable from inside): {', '.join(r['trimmed_stops'])}")
        for p in r["patterns_built"]:
            for n in p["notes"]:
                out.append(f"- {r['route_short_name']} pattern {p['pattern_id']}: {n}")
    for r in rep["routes_outside"]:
        out.append(f"- {r['route_short_name']} ({r['route_id']}, {r['trips_day']} trips): {r['reason']}")
    out += ["", "## Stops dropped from the built patterns (by reason)", ""]
    reasons = Counter(d["reason"].split(" (")[0] for r in rep["routes"] for p in r["patterns_built"]
                      for d in p["dropped"])
    out += [f"- {n} x {why}" for why, n in reasons.most_common()]
    out += ["", "## Stops inside the extract that no built pattern serves", ""]
    out += [f"- {s['stop_id']} {s['stop_name']}: {s['reason']}" for s in rep["stops_not_placed"]]
    return "\n".join(out) + "\n"


def summary_text(rep: dict, folder) -> str:
    """The few lines the command prints."""
    c, sc = rep["counts"], rep["scenario"]
    lines = [f"warning: {w}" for w in rep["warnings"]]
    lines += [f"service day {rep['service_date']} ({rep['service_date_weekday']}; {rep['service_date_how']})",
              f"{c['stops_placed']}/{c['stops_inside']} stops inside the extract placed; {c['patterns_built']} patterns "
              f"built of {c['patterns_built'] + c['patterns_not_built']}; {c['round_trip_lines']} round-trip lines",
              (f"starter scenario: {c['scenario_lines']} lines through {rep['terminal']['busstop_id']} "
               f"({rep['terminal']['name']})" if len(sc["terminals"]) == 1 else
               f"starter scenario: {c['scenario_lines']} lines turning at {', '.join(sc['terminals'])}; depot "
               f"{sc['depot']} ({rep['terminal']['name']})") +
              f"; first departure {sc['first_departure']}; fleet {sc['buses']} + {sc['spares']}",
              f"signals: {rep['signals']['adjusted']}"]
    for r in rep["routes"]:
        if not r["in_scenario"]:
            continue
        pats = ", ".join(f"{p['pattern_id']} {p['stops_placed']}/{p['stops_total']} stops "
                         f"{p['built_length_m']:.0f} m" + (f" (shape {p['shape_length_m']:.0f} m)"
                                                          if p["shape_length_m"] else "")
                         for p in r["patterns_built"] if p["pattern_id"] in r["patterns"])
        lines.append(f"  line {r['line_id']}: {pats}")
    lines += [f"folder {folder}", f"report {folder}/import_report.md",
              f"run: python -m scheduler.run --scenario {folder}/scenario.toml --until {sc['until_one_hour_after']}"]
    return "\n".join(lines)
