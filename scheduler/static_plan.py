"""Static planning entry point: the exact MILP for small/medium days, large-neighbourhood search
(:mod:`scheduler.lns`) beyond."""

from __future__ import annotations

from ecp.errors import InputError
from scheduler.heuristic import solve_heuristic
from scheduler.lns import solve_lns
from scheduler.milp import solve_milp
from scheduler.model import Instance
from scheduler.plan import PLAN_METHODS, Plan, StaticPlanConfig


def plan_static(instance: Instance, config: StaticPlanConfig = StaticPlanConfig(), method: str | None = None) -> Plan:
    """Plan blocks and charging slots before the day.

    Parameters
    ----------
    method : "auto" (MILP up to ``config.milp_max_trips`` trips, else the large-neighbourhood
        search), "milp", "lns" or "heuristic"; None takes ``config.method``. The search returns
        the heuristic's plan where that has fewer buses. If the MILP returns no solution within
        its limits, the heuristic plan is returned; if it stopped at a limit with a worse
        incumbent (more buses) than the heuristic's, too.
    """
    method = config.method if method is None else method
    if method not in PLAN_METHODS:
        raise InputError(f"static plan method: unknown method {method!r} ({', '.join(PLAN_METHODS)})")
    use_milp = method == "milp" or (method == "auto" and len(instance.timetable) <= config.milp_max_trips)
    if use_milp:
        plan = solve_milp(instance, config)
        if plan is not None and plan.status == "optimal":
            return plan
        if plan is not None:  # node/time limit: HiGHS's incumbent can be far from the optimum
            heur = solve_heuristic(instance, config)
            return heur if heur.fleet_size < plan.fleet_size else plan
    if use_milp or method == "heuristic":
        return solve_heuristic(instance, config)
    return solve_lns(instance, config)
