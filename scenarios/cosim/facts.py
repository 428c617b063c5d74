"""What an operator plans a line with: the ECP's empty-road prediction of its round trip.

The static schedule is planned before the day from each line's distance, its scheduled running
time and a planned trip energy: the on-line ECP's prediction at the trip start on an empty road
(eqs. 2-13 from rest at the terminal, nominal Table I parameters) for a typically loaded bus,
plus the auxiliary (HVAC) energy the operator expects for the weather over the running time.
"""
from __future__ import annotations

import numpy as np

import ecp
from scenarios.instance import LineFacts
from scenarios.plant import FleetDistributions, steady_aux_power_w
from scheduler.model import DeadheadLeg
from sumo_nets.build import BuiltNetwork
from sumo_nets.deadheads import deadhead_paths, deadhead_route
from sumo_nets.lines import line_route

#: Passengers on board of a typical trip, for the planning mass.
PLANNING_PASSENGERS = 20
#: Scheduled dwell per intermediate stop on top of the empty-road driving time [s].
PLANNED_DWELL_S = 20.0
#: Planned deadhead time = the ECP's empty-road time x this + :data:`DEADHEAD_EXTRA_S`: the
#: testbed's choice, an allowance for the signals, turns and traffic that the empty-road
#: profile does not see (a deadhead has no stop dwell to absorb them). Measured on Adlershof
#: (S12 -> ADL, light traffic, seed 1): 173-199 s driven by a bus alone against 95 s empty-road.
#: ``deadheads_<mode>.parquet`` records planned against driven times.
DEADHEAD_TIME_ALLOWANCE = 1.5
#: Fixed part of the planned deadhead time [s]: pulling out into traffic.
DEADHEAD_EXTRA_S = 60.0


def planning_mass_kg(fleet: FleetDistributions) -> float:
    """Mean empty mass plus a typical load [kg]."""
    return float(np.mean(fleet.empty_mass_kg)) + PLANNING_PASSENGERS * fleet.passenger_mass_kg


def planned_aux_power_w(fleet: FleetDistributions) -> float:
    """The HVAC and auxiliary power the operator expects at the scenario's temperature [W]."""
    return steady_aux_power_w(fleet, passengers=PLANNING_PASSENGERS)


def line_facts(built: BuiltNetwork, line_id: str, fleet: FleetDistributions,
               params: ecp.BusParams = ecp.BusParams()) -> LineFacts:
    """Distance, running time and planned energy of one line's round trip.

    Running time: the ECP's empty-road time (eq. 8) plus :data:`PLANNED_DWELL_S` per stop (a
    scenario's ``running_time_min`` overrides it). Energy: the ECP's E_remaining from rest at
    the terminal at :func:`planning_mass_kg`, plus :func:`planned_aux_power_w` over the
    running time. No safety margin: the planner applies it.
    """
    route = line_route(built, line_id)
    prof = ecp.predict_velocity(route, 0, 0.0, params)
    n_stops = int(route.is_stop[1:-1].sum())
    running = float(prof.time_s[-1]) + PLANNED_DWELL_S * n_stops
    traction = ecp.remaining_energy_j(prof, planning_mass_kg(fleet), params)
    return LineFacts(route.length_m, running, traction + planned_aux_power_w(fleet) * running)


def deadhead_legs(built: BuiltNetwork, places, fleet: FleetDistributions,
                  params: ecp.BusParams = ecp.BusParams()) -> dict[tuple[str, str], DeadheadLeg]:
    """Planned time, distance and energy of every deadhead between ``places`` (bus stop ids).

    Along each leg's bus path (:func:`sumo_nets.deadheads.deadhead_paths`): time = the ECP's
    empty-road time from rest to rest times :data:`DEADHEAD_TIME_ALLOWANCE` plus
    :data:`DEADHEAD_EXTRA_S`; energy = the
    ECP's traction energy for an empty bus (mean empty mass) plus the auxiliary power of an
    empty bus over the planned time. No safety margin: the planner applies its own.
    """
    mass = float(np.mean(fleet.empty_mass_kg))
    aux_w = steady_aux_power_w(fleet, passengers=0, door_open_fraction=0.0)  # doors shut
    legs = {}
    for path in deadhead_paths(built, places):
        route = deadhead_route(built, path)
        prof = ecp.predict_velocity(route, 0, 0.0, params)
        time_s = float(prof.time_s[-1]) * DEADHEAD_TIME_ALLOWANCE + DEADHEAD_EXTRA_S
        legs[(path.src, path.dest)] = DeadheadLeg(time_s, route.length_m,
                                                  ecp.remaining_energy_j(prof, mass, params) + aux_w * time_s)
    return legs
