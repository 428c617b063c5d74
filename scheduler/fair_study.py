"""The fair comparison on the pure replay executor: smallest reliable fleet per policy.

    python -m scheduler.fair_study [--seeds N] [--out DIR] [--dt S]

Day: :func:`study_instance`, an energy-tight synthetic day (two lines, 06:00-12:00 every 20 min,
40-min trips at 1.3 kWh/km, 120 kWh packs, one 150 kW terminal plug per line). Policies under the
same ledger rules (minimum turnaround, reserve, plugs, charge while waiting, all buses regular):
``static`` (competent baseline), ``static_as_planned`` (plan as it stands, no waiting charge),
``dynamic`` and ``dynamic_no_predictions``. For each traffic level (``free``, ``normal``,
``heavy`` of :mod:`scheduler.traffic`) and seed, the fleet grows from the plan's lower bound until
a day has no cancelled and no stranded trip (at most ``max_extra`` buses more): that fleet is the
policy's smallest reliable fleet. Writes ``days.csv`` (every replayed day) and ``fleets.csv``
(smallest fleet, and at the plan's own fleet size: late departures over 3 min and net charging
cost) into ``--out`` and prints paired differences against ``static`` with 95 % t-intervals.

This is the replay (planned values x seeded traffic factors, a noisy ECP stand-in), not SUMO:
it measures the policies, not the co-simulated truth.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
from scipy import stats

from ebus.glossary import J_PER_KWH
from scheduler.dynamic import DynamicConfig, DynamicDispatcher
from scheduler.ledger import LedgerRules
from scheduler.model import BatterySpec, Instance
from scheduler.plan import StaticPlanConfig
from scheduler.replay import ReplayConfig, replay
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance

POLICIES = ("static", "static_as_planned", "dynamic", "dynamic_no_predictions")
TRAFFIC = ("free", "normal", "heavy")


def study_instance(n_buses: int) -> Instance:
    return synthetic_instance(n_lines=2, start_s=6 * 3600, end_s=12 * 3600, headway_s=1200,
                              running_time_s=2400.0, n_buses=n_buses, n_spares=0,
                              battery=BatterySpec(capacity_j=120 * J_PER_KWH, reserve_soc=0.25,
                                                  initial_soc=0.9),
                              terminal_charger_w=150e3, terminal_points=1, seed=0)


def one_day(policy: str, n_buses: int, plan, traffic: str, seed: int, dt_s: float,
            instance_of: Callable[[int], Instance] = study_instance,
            dynamic: DynamicConfig = DynamicConfig()) -> dict:
    inst = instance_of(n_buses)
    rules = None
    if policy == "static":
        d = StaticDispatcher(plan, inst)
    elif policy == "static_as_planned":
        d, rules = StaticDispatcher(plan, inst, policy="as_planned"), LedgerRules.of(inst, False)
    else:
        d = DynamicDispatcher(inst, plan, replace(dynamic, use_predictions=policy == "dynamic"))
    s = replay(inst, d, seed=seed, traffic=traffic, config=ReplayConfig(dt_s=dt_s), rules=rules).summary
    return dict(policy=policy, traffic=traffic, seed=seed, buses=n_buses,
                **{k: s[k] for k in ("trips_planned", "trips_served", "trips_cancelled", "stranded_buses",
                                     "late_departures_3min", "layover_violations", "charging_cost_eur",
                                     "stored_energy_change_kwh", "net_charging_cost_eur")})


def fleet_search_start(plan) -> int:
    """The fleet the smallest-fleet search starts from: the plan's overlap and energy bounds.

    Not the chain bound (:func:`scheduler.bounds.chain_bound`): it holds for the planning model
    (safety margin, constant-power charging), and a replayed day, with other energies, may need
    fewer buses (on ``study_instance(40)`` it is 12 against an overlap bound of 10)."""
    return max(plan.lower_bound.overlap, plan.lower_bound.energy)


def smallest_fleet(policy, plan, lower, traffic, seed, dt_s, max_extra, days,
                   instance_of=study_instance, dynamic: DynamicConfig = DynamicConfig()) -> int | None:
    for n in range(lower, lower + max_extra + 1):
        row = one_day(policy, n, plan, traffic, seed, dt_s, instance_of, dynamic)
        days.append(row)
        if row["trips_cancelled"] == 0 and row["stranded_buses"] == 0 and row["trips_served"] == row["trips_planned"]:
            return n
    return None


def run_study(seeds, dt_s: float = 20.0, max_extra: int = 6, traffic_levels=TRAFFIC,
              out: Path | None = None, instance_of: Callable[[int], Instance] = study_instance,
              plan=None, dynamic: DynamicConfig = DynamicConfig()) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every day and the fleets table; with ``out`` both are rewritten after each seed.

    ``instance_of(n)``: the day with ``n`` buses (default :func:`study_instance`); ``plan``: its
    static plan (default: planned here on ``instance_of(40)``); ``dynamic``: the dynamic
    dispatcher's configuration (``use_predictions`` set per policy)."""
    if plan is None:
        plan = plan_static(instance_of(40), StaticPlanConfig(), "auto")
    lower = fleet_search_start(plan)
    days, fleets = [], []
    for seed in seeds:  # seeds outside: a cut-short study still has every traffic level
        for traffic in traffic_levels:
            for policy in POLICIES:
                n = smallest_fleet(policy, plan, lower, traffic, seed, dt_s, max_extra, days,
                                   instance_of, dynamic)
                at_plan = one_day(policy, plan.fleet_size, plan, traffic, seed, dt_s, instance_of, dynamic)
                fleets.append(dict(policy=policy, traffic=traffic, seed=seed, plan_fleet=plan.fleet_size,
                                   smallest_fleet=np.nan if n is None else n,
                                   late_3min_at_plan_fleet=at_plan["late_departures_3min"],
                                   net_cost_eur_at_plan_fleet=at_plan["net_charging_cost_eur"],
                                   cancelled_at_plan_fleet=at_plan["trips_cancelled"]))
            if out is not None:
                out.mkdir(parents=True, exist_ok=True)
                pd.DataFrame(days).to_csv(out / "days.csv", index=False)
                pd.DataFrame(fleets).to_csv(out / "fleets.csv", index=False)
    return pd.DataFrame(days), pd.DataFrame(fleets)


def paired(fleets: pd.DataFrame, column: str) -> pd.DataFrame:
    """Per traffic level and policy: mean of (policy - static) over seeds with a 95 % t-interval."""
    rows = []
    for (traffic, policy), g in fleets.groupby(["traffic", "policy"]):
        ref = fleets[(fleets.traffic == traffic) & (fleets.policy == "static")].set_index("seed")[column]
        d = (g.set_index("seed")[column] - ref).dropna()
        n = len(d)
        half = float(stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / np.sqrt(n)) if n > 1 else np.nan
        rows.append(dict(traffic=traffic, policy=policy, column=column, n=n,
                         mean=float(g[column].mean()), diff_vs_static=float(d.mean()) if n else np.nan,
                         ci95_half=half))
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scheduler.fair_study", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--dt", type=float, default=20.0, help="replay step [s]")
    ap.add_argument("--traffic", nargs="+", choices=TRAFFIC, default=list(TRAFFIC))
    ap.add_argument("--out", type=Path, default=Path("out/fair_study"))
    args = ap.parse_args(argv)
    if args.seeds < 2:
        print("error: --seeds: at least 2 for an interval", file=sys.stderr)
        return 2
    days, fleets = run_study(range(1, args.seeds + 1), args.dt, traffic_levels=args.traffic, out=args.out)
    print_paired_table(fleets, args.out)
    return 0


def print_paired_table(fleets: pd.DataFrame, out: Path) -> pd.DataFrame:
    """The paired differences of the study's three outcomes: written to ``out/paired.csv``
    and printed."""
    table = pd.concat([paired(fleets, c) for c in ("smallest_fleet", "late_3min_at_plan_fleet",
                                                     "net_cost_eur_at_plan_fleet")])
    table.to_csv(out / "paired.csv", index=False)
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(table.round(2).to_string(index=False))
    return table


if __name__ == "__main__":
    raise SystemExit(main())
