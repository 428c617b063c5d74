"""Speed of the on-line ECP against a per-point Python loop, measured in the same run.

A 1,285-point, 8.725 km route with two intermediate stops and 30-60 km/h limits; 100 buses
at different positions along it, each with its own OnlineECP, stepped together as a
co-simulation steps them. Prints JSON: median microseconds per ``OnlineECP.update`` (map
matching included) and per ``predict_velocity`` + ``remaining_energy_j``, the median of the
straightforward loop of eqs. (5)-(13) on the same states, per state of
``remaining_energy_batch_j`` over all sampled states in one call, the ratios, the largest
relative difference between the four results, and the same buses stepped by one
:class:`ecp.fleet.FleetECP` (one compiled call per step for all of them): the median cost per
bus of that call, its speedup over ``OnlineECP.update`` and whether it gave the same bits.

    python benchmarks/ecp_update.py [--buses 100] [--steps 200] [--loop-samples 100]
"""
from __future__ import annotations

import argparse
import copy
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ecp  # noqa: E402
from ecp.reference import remaining_energy_loop_j  # noqa: E402
from ecp.synthetic import Slowdown, drive_trace, paper_like_route  # noqa: E402

TARGET_UPDATE_US = 10.0
TARGET_SPEEDUP = 100.0
#: issue 15: the full-profile API at least this many times the literal loop
TARGET_PREDICT_SPEEDUP = 50.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buses", type=int, default=100)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--loop-samples", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    route = paper_like_route()
    params = ecp.BusParams()

    traces, buses, buses_at_start = [], [], []
    for b in range(args.buses):
        slow = [Slowdown(float(s), float(s) + 80.0, float(rng.uniform(2.0, 6.0)))
                for s in rng.uniform(300.0, 8000.0, 2)]
        trace = drive_trace(route, params, mass_kg=float(rng.uniform(13000, 18000)),
                            slowdowns=slow, seed=int(rng.integers(1 << 31)))
        cols = trace[["time_s", "lon_deg", "lat_deg", "speed_mps", "voltage_v", "current_a",
                      "mass_ecas_kg", "standstill", "kneeling", "pedal_pressed"]]
        rows = [tuple(r) for r in cols.itertuples(index=False)]
        start = int(rng.integers(0, max(1, len(rows) - args.steps)))
        o = ecp.OnlineECP(route, params)
        for r in rows[:start]:  # bring each bus to its own position, untimed
            o.update(*r)
        traces.append(rows[start:start + args.steps])
        buses.append(o)
        buses_at_start.append(copy.deepcopy(o))  # the fleet run starts from the same states

    update_ns = []
    states = []
    for k in range(args.steps):
        for o, rows in zip(buses, traces):
            if k >= len(rows):
                continue
            r = rows[k]
            t0 = time.perf_counter_ns()
            est = o.update(*r)
            update_ns.append(time.perf_counter_ns() - t0)
            states.append((est.point_index, est.speed_mps, est.mass_kg, est.energy_remaining_j))

    fleet_ns, fleet_updates, fleet_equal = fleet_timing(route, params, traces, buses_at_start)
    pick = rng.choice(len(states), size=min(args.loop_samples, len(states)), replace=False)
    api_ns, loop_ns, rel = [], [], []
    for s in pick:
        index, speed, mass, fast = states[s]
        t0 = time.perf_counter_ns()
        api = ecp.remaining_energy_j(ecp.predict_velocity(route, index, speed, params), mass, params)
        api_ns.append(time.perf_counter_ns() - t0)
        t0 = time.perf_counter_ns()
        loop, _ = remaining_energy_loop_j(route, index, speed, mass, params)
        loop_ns.append(time.perf_counter_ns() - t0)
        scale = max(abs(loop), 1.0)
        rel.append(max(abs(api - loop), abs(fast - loop)) / scale)

    idx, spd, mas, _ = (np.array(c) for c in zip(*(states[s] for s in pick)))
    batch = ecp.remaining_energy_batch_j(route, idx, spd, mas, params)  # compiles, untimed
    batch_ns = []
    for _ in range(5):
        t0 = time.perf_counter_ns()
        batch = ecp.remaining_energy_batch_j(route, idx, spd, mas, params)
        batch_ns.append((time.perf_counter_ns() - t0) / idx.size)
    for b, s in zip(batch, pick):
        loop, _ = remaining_energy_loop_j(route, *states[s][:3], params)
        rel.append(abs(b - loop) / max(abs(loop), 1.0))

    upd = float(np.median(update_ns)) / 1e3
    api = float(np.median(api_ns)) / 1e3
    loop = float(np.median(loop_ns)) / 1e3
    out = {
        "benchmark": "ecp_update",
        "route_points": route.n_points, "route_length_m": round(route.length_m, 3),
        "buses": args.buses, "updates_timed": len(update_ns), "seed": args.seed,
        "update_median_us": round(upd, 2),
        "update_p90_us": round(float(np.percentile(update_ns, 90)) / 1e3, 2),
        "predict_plus_energy_median_us": round(api, 2),
        "loop_median_us": round(loop, 1),
        "speedup_update_vs_loop": round(loop / upd, 1),
        "speedup_predict_vs_loop": round(loop / api, 1),
        "batch_states": int(idx.size),
        "batch_per_state_us": round(float(np.median(batch_ns)) / 1e3, 2),
        "speedup_batch_vs_loop": round(loop / (float(np.median(batch_ns)) / 1e3), 1),
        "max_rel_diff_vs_loop": float(max(rel)),
        "fleet_updates_timed": fleet_updates,
        "fleet_update_per_bus_us": round(fleet_ns / 1e3, 2),
        "speedup_fleet_vs_update": round(upd / (fleet_ns / 1e3), 2),
        "fleet_equals_update_bit_for_bit": fleet_equal,
        "target_update_us": TARGET_UPDATE_US, "target_speedup": TARGET_SPEEDUP,
        "meets_update_target": upd <= TARGET_UPDATE_US,
        "meets_speedup_target": loop / upd >= TARGET_SPEEDUP,
        "target_predict_speedup": TARGET_PREDICT_SPEEDUP,
        "meets_predict_speedup_target": loop / api >= TARGET_PREDICT_SPEEDUP,
        "meets_equality_target": max(rel) <= 1e-9,
        "python": platform.python_version(), "numpy": np.__version__,
    }
    print(json.dumps(out, indent=2))
    return 0


def fleet_timing(route, params, traces, buses):
    """The same steps through one :class:`ecp.fleet.FleetECP` (all buses in one call per
    step, each step's time the first bus's): the median cost per bus of a call [ns], the
    updates timed, and whether every estimate equals its own update's bit for bit."""
    from ecp.fleet import FleetECP

    twins = [copy.deepcopy(o) for o in buses]
    fleet = FleetECP(capacity=len(buses))
    slots = np.array([fleet.attach(o) for o in buses])
    per_bus_ns, n, equal = [], 0, True
    for k in range(min(len(r) for r in traces)):
        t = traces[0][k][0]
        cols = [np.array([r[k][j] for r in traces]) for j in range(1, 10)]
        t0 = time.perf_counter_ns()
        fleet.update(slots, t, *cols)
        per_bus_ns.append((time.perf_counter_ns() - t0) / len(slots))
        n += len(slots)
        if k % 20 == 0:  # the reference, untimed: each twin's own update on the same signals
            for o, twin, r in zip(buses, twins, traces):
                equal &= tuple(twin.update(t, *r[k][1:])) == tuple(o.last)
        else:
            for twin, r in zip(twins, traces):
                twin.update(t, *r[k][1:])
    return float(np.median(per_bus_ns)), n, bool(equal)


if __name__ == "__main__":
    raise SystemExit(main())
