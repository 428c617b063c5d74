"""Plant.step: hand-calculated powers, energy bookkeeping, properties, sensors, passengers."""
import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ecp.errors import InputError
from scenarios.plant import (BatteryParams, PassengerDemand, Plant, Powertrain, SensorParams,
                             SumoState, draw_fleet)
from scenarios.plant.fleet import nominal_bus as _nominal_bus
from scenarios.plant.powertrain import motor_loss_w
from scenarios.plant.reference import reference_step

G = 9.81
RHO_21C = 101_325.0 / (287.05 * (21.0 + 273.15))


def lonlat(x, y):
    """A local equirectangular projection around (13.5 E, 52.4 N), vectorised."""
    return 13.5 + x / (111_320.0 * np.cos(np.radians(52.4))), 52.4 + y / 110_574.0


def nominal_bus(index=0, **changes):
    """A bus at 21 C (inside the cabin's dead band: no HVAC power) with a 5 kW base load."""
    base = dict(aux_base_w=5000.0, ambient_temperature_c=21.0)
    base.update(changes)
    return _nominal_bus(index, **base)


def state(n, speed=0.0, accel=0.0, slope=0.0, x=0.0, y=0.0, at_stop=False, doors=False):
    f = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()  # noqa: E731
    b = lambda v: np.broadcast_to(np.asarray(v, dtype=bool), (n,)).copy()  # noqa: E731
    return SumoState(f(speed), f(accel), f(slope), f(x), f(y), b(at_stop), b(doors))


def test_constant_8_mps_on_flat_road_by_hand():
    plant = Plant([nominal_bus()], lonlat)
    _, truth = plant.step(1.0, state(1, speed=8.0))
    pt = Powertrain()
    # F = c_r0 (1 + v / 40) m g + 0.5 rho C_d A v^2 (no wind, no slope)
    force = 0.0057 * (1 + 8.0 / 40.0) * 13_000 * G + 0.5 * RHO_21C * 5.4 * 8.0**2
    omega = 6.2 * 8.0 / 0.486
    torque = force * 0.486 / (6.2 * 0.975) + 25.0 / 6.2
    n, tau = omega / (170e3 / 1500.0), torque / 1500.0  # below base speed: no field weakening
    loss = 170e3 * ((0.040 + 0.014) * tau**2 + (0.006 * n + 0.003 * n**2) + 0.0025 * n**2
                    + 0.014 * tau) + 250.0
    assert loss == pytest.approx(float(motor_loss_w(torque, omega, pt)), rel=1e-12)
    assert truth.wheel_force_n[0] == pytest.approx(force, rel=1e-12)
    assert truth.traction_power_w[0] == pytest.approx(torque * omega + loss, rel=1e-12)
    assert truth.hv_power_w[0] == pytest.approx(torque * omega + loss + 5000.0, rel=1e-9)
    assert truth.hv_power_w[0] == pytest.approx(16_375.0, abs=2.0)  # the numbers worked by hand


def test_standstill_draws_only_aux_power():
    plant = Plant([nominal_bus(), nominal_bus(1, aux_base_w=9000.0)], lonlat)
    ecp, truth = plant.step(1.0, state(2, at_stop=True, doors=True))
    np.testing.assert_allclose(truth.hv_power_w, [5000.0, 9000.0], rtol=1e-9)
    assert np.all(truth.traction_power_w == 0.0)
    assert np.all(ecp.standstill) and not np.any(ecp.accelerator_pressed)
    assert np.all(ecp.kneeling)
    assert np.all(ecp.speed_mps == 0.0)


def test_grade_adds_climbing_force():
    plant = Plant([nominal_bus(), nominal_bus(1)], lonlat)
    _, truth = plant.step(1.0, SumoState(np.full(2, 8.0), np.zeros(2), np.array([0.0, 2.0]),
                                         np.zeros(2), np.zeros(2), np.zeros(2, bool), np.zeros(2, bool)))
    theta = np.radians(2.0)
    c_r = 0.0057 * (1 + 8.0 / 40.0)
    extra = 13_000 * G * (np.sin(theta) + c_r * np.cos(theta) - c_r)
    assert truth.wheel_force_n[1] - truth.wheel_force_n[0] == pytest.approx(extra, rel=1e-9)


def test_hard_braking_regen_is_clipped_at_the_limit():
    plant = Plant([nominal_bus(powertrain=Powertrain(regen_limit_w=100e3))], lonlat)
    # 15 m/s, -2.5 m/s^2: about -550 kW at the wheels, far beyond the 100 kW limit.
    _, truth = plant.step(1.0, state(1, speed=15.0, accel=-2.5))
    assert truth.traction_power_w[0] == pytest.approx(-100e3, rel=1e-3)
    assert truth.hv_power_w[0] == pytest.approx(truth.traction_power_w[0] + 5000.0, rel=1e-9)
    assert truth.friction_brake_power_w[0] > 300e3
    assert truth.hv_current_a[0] < 0


def test_full_pack_sends_regeneration_to_friction_brakes():
    plant = Plant([nominal_bus()], lonlat, initial_soc=1.0)
    _, truth = plant.step(1.0, state(1, speed=10.0, accel=-1.0))
    assert truth.soc[0] == 1.0 and truth.battery_power_limited[0]
    assert truth.hv_power_w[0] == pytest.approx(0.0, abs=1e-6)
    # The aux load is then fed by regeneration; the rest is braked away.
    assert truth.traction_power_w[0] == pytest.approx(-5000.0, rel=1e-6)
    assert truth.friction_brake_power_w[0] > 0


def test_acceleration_energy_is_exact_kinetic_energy_without_resistances():
    # No resistances, no losses, no aux, no regen limit: traction energy = 1/2 (m + m_rot) v^2.
    ideal = Powertrain(gear_efficiency=1.0, gear_drag_nm=0.0, copper_fraction=0.0,
                       field_weakening_current=0.0, hysteresis_fraction=0.0, eddy_fraction=0.0,
                       friction_fraction=0.0, inverter_conduction_fraction=0.0,
                       inverter_switching_fraction=0.0, inverter_standby_w=0.0,
                       rotating_inertia_kg=480.0)
    bus = nominal_bus(rolling_coef=0.0, drag_area_m2=0.0, powertrain=ideal, aux_base_w=0.0)
    plant = Plant([bus], lonlat)
    work = 0.0
    for k in range(1, 21):  # 0 -> 10 m/s at 0.5 m/s^2, dt = 1 s, speeds as SUMO reports them
        _, truth = plant.step(1.0, state(1, speed=0.5 * k, accel=0.5))
        work += truth.traction_power_w[0]
    assert work == pytest.approx(0.5 * (13_000 + 480.0) * 10.0**2, rel=1e-12)


def drive_cycle(n_steps, dt=1.0, seed=0):
    """A synthetic stop-and-go speed trace as SUMO would report it (Euler: a = dv/dt)."""
    rng = np.random.default_rng(seed)
    v, speeds, accels = 0.0, [], []
    for _ in range(n_steps):
        target = rng.uniform(-1.2, 1.0)
        v_new = min(max(v + target * dt, 0.0), 15.0)
        accels.append((v_new - v) / dt)
        speeds.append(v_new)
        v = v_new
    return np.array(speeds), np.array(accels)


def run(plant, speeds, accels, dt=1.0):
    n = plant.n_buses
    truths = []
    for v, a in zip(speeds, accels):
        _, t = plant.step(dt, state(n, speed=v, accel=a, at_stop=v == 0, doors=v == 0))
        truths.append(t)
    return truths


def test_true_ui_energy_equals_battery_energy_change_plus_internal_losses():
    plant = Plant(draw_fleet(4, 11), lonlat, initial_soc=0.8, initial_passengers=40)
    speeds, accels = drive_cycle(1800)
    truths = run(plant, speeds, accels)
    ui = sum(t.hv_voltage_v * t.hv_current_a * 1.0 for t in truths)
    last = truths[-1]
    np.testing.assert_allclose(last.energy_j, ui, rtol=1e-12)
    pack = plant.battery
    drawn = pack.stored_energy_j(0.8) - pack.stored_energy_j(last.soc)
    np.testing.assert_allclose(last.energy_j + last.battery_loss_j, drawn, rtol=1e-6)
    assert np.all(last.energy_j > 1e6)  # a real trip's worth, not a trivially zero case


def test_vectorised_step_matches_per_bus_reference_loop():
    buses = draw_fleet(7, 3)
    rng = np.random.default_rng(1)
    plant = Plant(buses, lonlat, initial_soc=rng.uniform(0.3, 0.9, 7),
                  initial_passengers=rng.integers(0, 60, 7))
    soc, mass = plant.soc, plant.mass_kg
    v, a, slope = rng.uniform(0, 15, 7), rng.uniform(-2, 1.2, 7), rng.uniform(-3, 3, 7)
    _, truth = plant.step(0.5, SumoState(v, a, slope, np.zeros(7), np.zeros(7),
                                         np.zeros(7, bool), np.zeros(7, bool)))
    ref = reference_step(buses, soc, mass, v, a, slope, 0.5, truth.aux_power_w)
    for key in ("traction_power_w", "hv_power_w", "hv_current_a", "soc"):
        np.testing.assert_allclose(getattr(truth, key), ref[key], rtol=1e-12, atol=1e-9, err_msg=key)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), extra=st.integers(1, 40))
def test_more_passengers_more_mass_more_energy_on_the_same_trace(seed, extra):
    bus = draw_fleet(1, seed)[0]
    light, heavy = Plant([bus], lonlat, initial_passengers=10), \
        Plant([bus], lonlat, initial_passengers=min(10 + extra, bus.capacity_passengers))
    assert heavy.mass_kg[0] > light.mass_kg[0]
    speeds, accels = drive_cycle(300, seed=seed % 1000)
    e_light, e_heavy = run(light, speeds, accels)[-1].energy_j, run(heavy, speeds, accels)[-1].energy_j
    assert e_heavy[0] > e_light[0]


@settings(max_examples=40, deadline=None)
@given(v=st.floats(0.0, 20.0), a=st.floats(-3.0, 2.0), slope=st.floats(-6.0, 6.0),
       soc=st.floats(0.0, 1.0), dt=st.sampled_from([0.5, 1.0]))
def test_step_invariants(v, a, slope, soc, dt):
    plant = Plant(draw_fleet(3, 2), lonlat, initial_soc=soc)
    ecp, truth = plant.step(dt, state(3, speed=v, accel=a, slope=slope))
    assert np.all((truth.soc >= 0) & (truth.soc <= 1))
    assert np.all(np.isfinite(truth.hv_current_a)) and np.all(np.isfinite(ecp.hv_current_a))
    moving = truth.hv_power_w != 0
    assert np.all(np.sign(truth.hv_current_a[moving]) == np.sign(truth.hv_power_w[moving]))
    assert np.all(truth.friction_brake_power_w >= -1e-9)
    assert np.all(ecp.speed_mps >= 0)


def test_sensor_noise_is_seeded_and_independent_of_fleet_size():
    fleet = draw_fleet(5, 9)
    a_ecp, _ = Plant(fleet[:2], lonlat).step(1.0, state(2, speed=8.0, x=100.0, y=50.0))
    b_ecp, _ = Plant(fleet, lonlat).step(1.0, state(5, speed=8.0, x=100.0, y=50.0))
    c_ecp, _ = Plant(fleet, lonlat).step(1.0, state(5, speed=8.0, x=100.0, y=50.0))
    np.testing.assert_array_equal(a_ecp.gps_lon_deg, b_ecp.gps_lon_deg[:2])
    np.testing.assert_array_equal(a_ecp.hv_current_a, b_ecp.hv_current_a[:2])
    np.testing.assert_array_equal(b_ecp.ecas_weight_kg, c_ecp.ecas_weight_kg)


def test_gps_noise_and_outliers_flagged_in_truth_only():
    sensors = SensorParams(gps_std_m=3.0, gps_outlier_probability=0.05, gps_outlier_std_m=50.0)
    plant = Plant(draw_fleet(20, 4), lonlat, sensors=sensors)
    errs, outl = [], []
    for _ in range(300):
        ecp, truth = plant.step(1.0, state(20, speed=5.0, x=1000.0, y=-500.0))
        errs.append(truth.gps_error_m)
        outl.append(truth.gps_outlier)
        assert not hasattr(ecp, "gps_outlier")
    errs, outl = np.concatenate(errs), np.concatenate(outl)
    assert outl.mean() == pytest.approx(0.05, abs=0.01)
    # Rayleigh with sigma 3 m: mean error 3 sqrt(pi/2) = 3.76 m on normal fixes.
    assert errs[~outl].mean() == pytest.approx(3.0 * np.sqrt(np.pi / 2), rel=0.05)
    assert np.median(errs[outl]) > 20.0
    lon0, lat0 = lonlat(np.array(1000.0), np.array(-500.0))
    ecp, _ = plant.step(1.0, state(20, speed=5.0, x=1000.0, y=-500.0))
    assert np.all(np.abs(ecp.gps_lon_deg - lon0) < 1e-3) and np.all(np.abs(ecp.gps_lat_deg - lat0) < 1e-3)


def test_hv_sensor_noise_has_documented_std():
    plant = Plant(draw_fleet(10, 6), lonlat)
    du, di = [], []
    for _ in range(400):
        ecp, truth = plant.step(1.0, state(10, speed=10.0))
        du.append(ecp.hv_voltage_v - truth.hv_voltage_v)
        di.append(ecp.hv_current_a - truth.hv_current_a - plant._offset_a)
    assert np.std(du) == pytest.approx(1.0, rel=0.1)
    assert np.std(di) == pytest.approx(2.0, rel=0.1)


def test_traction_inverter_current_location_excludes_aux():
    plant = Plant([nominal_bus()], lonlat, sensors=SensorParams(current_location="traction_inverter",
                                                                current_noise_std_a=0.0,
                                                                voltage_noise_std_v=0.0))
    ecp, truth = plant.step(1.0, state(1, at_stop=True))
    assert ecp.hv_current_a[0] == 0.0 and truth.hv_current_a[0] > 0


def test_ecas_faults_look_like_fig5():
    """Raw ECAS deviates while accelerating and kneeling; the processed signal stays put while
    driving and changes only at stops; its bias is the configured ~1.9 %."""
    fleet = draw_fleet(40, 21)
    plant = Plant(fleet, lonlat, initial_passengers=40)
    true_mass = plant.mass_kg
    phases = ([dict(speed=0.0)] * 20 + [dict(speed=0.8 * k, accel=0.8) for k in range(1, 16)]
              + [dict(speed=12.0)] * 60 + [dict(speed=12.0 - 0.8 * k, accel=-0.8) for k in range(1, 16)]
              + [dict(speed=0.0, at_stop=True, doors=True)] * 10 + [dict(speed=0.0)] * 20)
    raw, proc = [], []
    for ph in phases:
        ecp, _ = plant.step(1.0, state(40, **ph))
        raw.append(ecp.ecas_weight_kg / true_mass - 1)
        proc.append(ecp.ecas_processed_weight_kg / true_mass - 1)
    raw, proc = np.array(raw), np.array(proc)
    rest, accel = raw[:20], raw[20:35]
    cruise, kneel = raw[35:95], raw[110:120]
    bias = np.array([b.ecas_bias_fraction for b in fleet])
    assert rest.mean() == pytest.approx(0.019, abs=0.003)
    # 20 readings of 0.4 % noise: the per-bus mean is within 4.4 sigma = 0.004 of its bias.
    np.testing.assert_allclose(rest.mean(axis=0), bias, atol=0.004)
    assert accel.mean() - cruise.mean() == pytest.approx(0.04 * 0.8, abs=0.003)
    assert kneel.mean() - rest.mean() == pytest.approx(-0.15, abs=0.005)
    # Processed: frozen from the last registration at rest through all driving (steps 20..108);
    # the step that ends at rest (109) registers, kneeling (110..119) does not.
    assert np.all(proc[20:109] == proc[19])
    assert np.all(proc[110:120] == proc[109])
    assert np.abs(proc[120:].mean() - 0.019) < 0.003
    assert not np.all(proc[-1] == proc[19])  # it re-registers once un-kneeled at rest


def test_passenger_exchange_dwell_and_mass():
    demand = PassengerDemand(boarding_mean=6.0, alighting_fraction=0.3)
    plant = Plant(draw_fleet(3, 8), lonlat, demand=demand, initial_passengers=20)
    dwells = []
    for k in range(40):
        for bus in range(3):
            before = plant.passengers[bus]
            d = plant.at_stop(bus, f"stop_{k}")
            dwells.append(d)
            assert plant.passengers[bus] <= plant.buses[bus].capacity_passengers
            assert plant.mass_kg[bus] == pytest.approx(
                plant.buses[bus].empty_mass_kg + 75.0 * plant.passengers[bus])
    log = plant.stop_log()
    assert len(log) == 120 and min(dwells) >= 11.0
    # stop time: 1 s doors closed, 7 s + service doors open, 3 s doors closed before pulling away
    np.testing.assert_allclose(log["dwell_s"], 1.0 + 7.0 + 3.0 + np.maximum(2.5 * log["boardings"],
                                                                         2.0 * log["alightings"]))
    # Steady state on board: boardings 6 = 0.3 x load -> about 20 passengers.
    assert log["on_board_after"].iloc[30:].mean() == pytest.approx(20.0, rel=0.3)
    # Same seed, same exchanges.
    again = Plant(draw_fleet(3, 8), lonlat, demand=demand, initial_passengers=20)
    assert [again.at_stop(0, "stop_0")] == [log["dwell_s"].iloc[0]]
    # Terminus empties the bus of everyone who was on board.
    plant.at_stop(0, "end", terminus=True)
    last = plant.stop_log().iloc[-1]
    assert last["alightings"] == last["on_board_before"]


def test_capacity_bounds_boardings():
    demand = PassengerDemand(boarding_mean=200.0, alighting_fraction=0.0)
    plant = Plant([nominal_bus(capacity_passengers=80)], lonlat, demand=demand)
    plant.at_stop(0, "a")
    row = plant.stop_log().iloc[0]
    assert row["on_board_after"] == 80 and row["denied"] > 50


def test_line_profile_gives_hump_shaped_load():
    stops = [f"s{k}" for k in range(12)]
    demand = PassengerDemand.line_profile(stops, boardings_per_trip=60.0)
    assert demand.stop_alighting_fraction["s11"] == 1.0 and demand.stop_boarding_mean["s11"] == 0.0
    assert sum(demand.stop_boarding_mean.values()) == pytest.approx(60.0)
    plant = Plant(draw_fleet(30, 2), lonlat, demand=demand)
    loads = np.array([[plant.at_stop(b, s) and plant.passengers[b] for s in stops] for b in range(30)])
    mean_load = loads.mean(axis=0)
    assert mean_load.argmax() not in (0, 11) and mean_load[-1] == 0


def test_bad_inputs_raise_one_line_errors():
    plant = Plant(draw_fleet(2, 1), lonlat)
    with pytest.raises(InputError, match="speed_mps"):
        state(2, speed=np.nan)
    with pytest.raises(InputError, match="has 3 buses"):
        plant.step(1.0, state(3))
    with pytest.raises(InputError, match="dt_s"):
        plant.step(0.0, state(2))
    with pytest.raises(InputError, match="at_stop"):
        SumoState(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2, bool))
    with pytest.raises(InputError, match="initial_passengers"):
        Plant(draw_fleet(1, 1), lonlat, initial_passengers=500)
    with pytest.raises(InputError, match="bus_index"):
        plant.at_stop(5, "x")
    with pytest.raises(InputError, match="xy_to_lonlat"):
        Plant(draw_fleet(2, 1), lambda x, y: (x[:1], y[:1])).step(1.0, state(2))
    with pytest.raises(InputError, match="current_location"):
        SensorParams(current_location="dc_link")
    with pytest.raises(InputError, match="unknown key 'gps_sigma'"):
        SensorParams.from_mapping({"gps_sigma": 3.0})


def test_the_engines_unchecked_state_is_the_checked_one_and_steps_alike():
    rng = np.random.default_rng(3)
    n = 5
    arrays = [rng.uniform(0, 10, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n),
              rng.uniform(0, 100, n), rng.uniform(0, 100, n), rng.random(n) < 0.5, rng.random(n) < 0.5]
    checked, unchecked = SumoState(*arrays), SumoState.unchecked(*arrays)
    for f in dataclasses.fields(SumoState):
        a, b = getattr(checked, f.name), getattr(unchecked, f.name)
        assert a.dtype == b.dtype and np.array_equal(a, b), f.name
    plants = [Plant([nominal_bus(k) for k in range(n)], lonlat) for _ in range(2)]
    out = [p.step(1.0, s)[1] for p, s in zip(plants, (checked, unchecked))]
    np.testing.assert_array_equal(out[0].step_energy_j, out[1].step_energy_j)
    with pytest.raises(InputError, match="must be >= 0"):  # the public constructor still checks
        SumoState(-arrays[0], *arrays[1:])
