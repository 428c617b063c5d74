"""Plant.step against the numpy fleet step it replaced (scenarios.plant.reference.NumpyPlant).

The same fleet, seed and synthetic profile drive both; every field of EcpInputs and PlantTruth
must be the same bits in every step (issue 15 part 1: the compiled step may not change a
run). The profile is varied on purpose: many buses, cold and hot weather (heat pump,
resistive heater, cooling), hard and soft braking at full and empty packs (refused
regeneration), chargers, parked buses with auxiliaries off, stop door cycles, trip starts,
hills, wind, teleport jumps, varying step lengths.
"""
import copy
import dataclasses
import pickle

import numpy as np
import pytest

from scenarios.plant import (IDEAL_BRAKING, CabinParams, FleetDistributions, Plant, PlantTruth,
                             SensorParams, SumoState, draw_fleet)
from scenarios.plant.reference import NumpyPlant

N_BUSES, N_STEPS = 40, 300
AMBIENT_C = (-20.0, -12.0, -5.0, 0.0, 8.0, 21.0, 30.0, 38.0)


def lonlat(x, y):
    """A local equirectangular projection around (13.5 E, 52.4 N), vectorised."""
    return 13.5 + x / (111_320.0 * np.cos(np.radians(52.4))), 52.4 + y / 110_574.0


def fleet(seed: int, cabin: CabinParams):
    """A fleet drawn at -10 C whose buses then drive in weather from -20 C to 38 C."""
    buses = draw_fleet(N_BUSES, seed, FleetDistributions(ambient_temperature_c=-10.0, cabin=cabin))
    return [dataclasses.replace(b, ambient_temperature_c=AMBIENT_C[k % len(AMBIENT_C)])
            for k, b in enumerate(buses)]


class Profile:
    """A synthetic day of SUMO states: each bus cycles through driving phases at random."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        n = N_BUSES
        self.v = self.rng.uniform(0.0, 12.0, n)
        self.v[: n // 4] = 0.0
        self.heading = self.rng.uniform(0, 2 * np.pi, n)
        self.xy = self.rng.uniform(0, 3000, (n, 2))
        self.phase = self.rng.integers(0, 5, n)
        self.slope = self.rng.uniform(-6.0, 6.0, n)

    def next(self, dt: float):
        rng, n = self.rng, N_BUSES
        change = rng.random(n) < 0.08
        self.phase[change] = rng.integers(0, 5, int(change.sum()))
        # 0 accelerate, 1 cruise, 2 brake gently, 3 brake hard, 4 stand at a stop
        accel = np.select([self.phase == 0, self.phase == 1, self.phase == 2, self.phase == 3],
                          [rng.uniform(0.3, 1.6, n), rng.normal(0, 0.1, n),
                           rng.uniform(-1.4, -0.3, n), rng.uniform(-4.0, -1.5, n)], 0.0)
        v_new = np.clip(self.v + accel * dt, 0.0, 22.0)
        v_new[self.phase == 4] = 0.0
        accel = (v_new - self.v) / dt
        self.v = v_new
        self.heading += rng.normal(0, 0.05, n)
        self.xy += (v_new * dt)[:, None] * np.column_stack([np.cos(self.heading), np.sin(self.heading)])
        jump = rng.random(n) < 0.004  # a new trip placed elsewhere
        self.xy[jump] += rng.uniform(500, 2000, (int(jump.sum()), 2))
        self.slope = np.clip(self.slope + rng.normal(0, 0.3, n), -8.0, 8.0)
        at_stop = (self.phase == 4) & (v_new == 0.0)
        return SumoState(v_new.copy(), accel, self.slope.copy(), self.xy[:, 0].copy(),
                         self.xy[:, 1].copy(), at_stop, at_stop.copy())


def drive(plant: Plant, seed: int):
    """All outputs of ``N_STEPS`` steps of the profile, with stops, trips and chargers."""
    prof, rng = Profile(seed), np.random.default_rng(seed + 1)
    was_at_stop = np.zeros(N_BUSES, dtype=bool)
    out = []
    for step in range(N_STEPS):
        dt = (1.0, 1.0, 1.0, 0.5, 2.0)[step % 5]
        st = prof.next(dt)
        for k in np.flatnonzero(st.at_stop & ~was_at_stop):
            if k % 7 == 0:
                plant.start_trip(int(k))
            elif k % 3:  # the others stop without an exchange: SUMO's door flag rules
                plant.at_stop(int(k), f"stop{int(k) % 4}", terminus=k % 5 == 0)
        was_at_stop = st.at_stop
        charger = np.where(st.at_stop & (np.arange(N_BUSES) % 2 == 0), rng.uniform(5e4, 4e5, N_BUSES), 0.0)
        aux_off = st.at_stop & (np.arange(N_BUSES) % 4 == 1) if step % 2 else None
        out.append(plant.step(dt, st, charger if step % 3 else None, aux_off, standby_w=800.0))
    return out


def differences(runs_a, runs_b):
    """(fields whose bits differ, as (step, name); largest relative difference [-])."""
    differing, worst = [], 0.0
    for step, ((ea, ta), (eb, tb)) in enumerate(zip(runs_a, runs_b)):
        for x, y in ((ea, eb), (ta, tb)):
            for f in dataclasses.fields(x):
                a, b = np.asarray(getattr(x, f.name)), np.asarray(getattr(y, f.name))
                if a.dtype != b.dtype or a.shape != b.shape:
                    differing.append((step, f.name))
                elif a.dtype == np.float64 and not np.array_equal(a.view(np.int64), b.view(np.int64)):
                    differing.append((step, f.name))
                    rel = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
                    worst = max(worst, float(np.max(rel)))
                elif a.dtype != np.float64 and not np.array_equal(a, b):
                    differing.append((step, f.name))
                    worst = np.inf
    return differing, worst


#: each case also varies the cabin: heat pump with a preconditioned cabin, or a resistive
#: heater and a cabin that starts at ambient
CASES = {
    "default": dict(cabin=CabinParams()),
    "cold_full_and_empty_packs": dict(
        cabin=CabinParams(), initial_soc=np.tile([0.0, 0.02, 0.5, 0.85, 0.97, 1.0], 7)[:N_BUSES]),
    "inverter_current_ideal_brakes_resistive_heater": dict(
        cabin=CabinParams(heating="resistive", preconditioned=False), initial_passengers=20,
        sensors=SensorParams(current_location="traction_inverter"), braking=IDEAL_BRAKING),
}


def run_case(plant_class, case: str):
    options = dict(CASES[case])
    buses = fleet(3, options.pop("cabin"))
    return drive(plant_class(buses, lonlat, **options), seed=11)


@pytest.mark.parametrize("case", CASES)
def test_plant_step_is_bit_equal_to_the_numpy_step(case):
    differing, worst = differences(run_case(Plant, case), run_case(NumpyPlant, case))
    assert not differing, f"{len(differing)} fields differ, first {differing[:5]}, largest relative {worst:.3g}"


def test_the_profile_exercises_every_regime():
    # the comparison above means little unless the profile reaches each branch of the physics
    runs = run_case(NumpyPlant, "cold_full_and_empty_packs")
    truth = [t for _, t in runs]
    stack = lambda name: np.stack([getattr(t, name) for t in truth])  # noqa: E731
    aux, trac = stack("aux_power_w"), stack("traction_power_w")
    assert (trac < -1e4).any() and (trac > 1e5).any()  # regeneration and hard motoring
    assert (stack("charger_power_w") > 0).any() and stack("battery_power_limited").any()
    assert (stack("friction_brake_power_w") > 0).any() and stack("over_motor_power").any()
    assert (aux > 2e4).any() and stack("doors_open").any()  # heating in the cold, door cycles
    assert stack("gps_outlier").any()
    soc = stack("soc")
    assert (soc == 0.0).any() and (soc == 1.0).any()
    ecp = [e for e, _ in runs]
    assert np.stack([e.kneeling for e in ecp]).any() and np.stack([e.standstill for e in ecp]).any()


def test_the_comparison_sees_one_ulp_and_a_flipped_flag():
    # the oracle is only as good as its comparison: one ulp or one boolean must show
    truth = lambda: dataclasses.replace(  # noqa: E731
        PlantTruth(time_s=0.0, **{f.name: np.zeros(3) for f in dataclasses.fields(PlantTruth)
                                  if f.name != "time_s"}), gps_outlier=np.zeros(3, dtype=bool))
    a, b, c = truth(), truth(), truth()
    b.hv_power_w[1] = np.nextafter(0.0, 1.0)
    c.gps_outlier[2] = True
    assert differences([(a, a)], [(a, b)])[0] == [(0, "hv_power_w")]
    assert differences([(a, a)], [(a, c)])[0] == [(0, "gps_outlier")]
    assert differences([(a, a)], [(a, a)]) == ([], 0.0)


@pytest.mark.parametrize("clone", [copy.deepcopy, lambda p: pickle.loads(pickle.dumps(p))])
def test_a_copied_plant_steps_on_its_own_state(clone):
    # the state attributes are views of the kernel's state rows; a copy must keep them linked
    plant = Plant(fleet(3, CabinParams())[:6], lonlat, initial_soc=0.6)
    prof = Profile(5)
    for _ in range(5):
        plant.step(1.0, _first(prof.next(1.0), 6))
    twin = clone(plant)
    twin.at_stop(0, "stop1")  # writes the twin's mass through its attribute
    st = _first(prof.next(1.0), 6)
    _, t_twin = twin.step(1.0, st)
    _, t_plant = plant.step(1.0, st)
    assert np.array_equal(t_twin.mass_kg, twin.mass_kg) and np.array_equal(t_plant.mass_kg, plant.mass_kg)
    assert np.array_equal(t_twin.soc, twin.soc) and not np.shares_memory(twin._state, plant._state)


def _first(st: SumoState, n: int) -> SumoState:
    return SumoState(*(getattr(st, f.name)[:n] for f in dataclasses.fields(st)))
