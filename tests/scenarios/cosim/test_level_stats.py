"""Counting the standstills of a bus's speed series (the stops per km of the level table)."""
import numpy as np

from scenarios.cosim.level_stats import markdown, standstills


def test_a_standstill_is_counted_once_after_driving():
    drive, stand = np.full(20, 8.0), np.zeros(10)
    creep = np.array([0.0, 0.5, 0.05, 0.6, 0.0])  # creeping in a queue: not a new stop
    v = np.concatenate([stand, drive, stand, creep, drive, stand, drive])
    assert standstills(v) == 2
    assert standstills(np.zeros(30)) == 0  # waiting at the terminal is no stop
    assert standstills(np.concatenate([drive, stand])) == 1


def test_markdown_table_has_a_header_rule_and_two_decimals():
    import pandas as pd

    text = markdown(pd.DataFrame({"traffic": ["none"], "speed_kmh": [16.744]}))
    assert text.splitlines() == ["| traffic | speed_kmh |", "| --- | --- |", "| none | 16.74 |"]


def test_road_work_terms_by_hand():
    from ebus.glossary import J_PER_KWH
    from scenarios.cosim.level_stats import road_work_terms
    from scenarios.plant import FleetDistributions
    from scenarios.plant.powertrain import air_density_kgpm3

    fleet = FleetDistributions()
    m, m_rot = 14_000.0, 480.0  # the centre of rotating_inertia_kg (420-540)
    # 10 s up to 10 m/s, 60 s cruising, 10 s braking to rest, 1 s steps
    v = np.concatenate([np.linspace(0, 10, 11), np.full(60, 10.0), np.linspace(10, 0, 11)])
    t = np.arange(len(v), dtype=float)
    p = np.where(np.diff(v, prepend=0.0) < 0, -50e3, 80e3)
    w = road_work_terms(t, v, np.full(len(v), m), p, ambient_temperature_c=0.0, fleet=fleet)
    assert w["inertial_positive"] == np.float64(0.5 * (m + m_rot) * 10.0 ** 2)  # once speeding up
    # cruise: 61 steps at 10 m/s (the ramps' ends are at 10 m/s too), plus the ramps' mean speeds cubed
    ramp = np.arange(0.5, 10, 1.0)
    cda = 0.5 * air_density_kgpm3(0.0) * 0.675 * 8.0
    assert np.isclose(w["aero"], cda * (61 * 1000.0 + 2 * np.sum(ramp ** 3)), rtol=1e-12)
    assert np.isclose(w["rolling"], m * 9.81 * 0.0057 * np.sum((1 + np.r_[ramp, np.full(61, 10.0), ramp] / 40) *
                                                                np.r_[ramp, np.full(61, 10.0), ramp]), rtol=1e-12)
    n_brake = int((np.diff(v) < 0).sum())
    assert w["traction_regenerated"] == 50e3 * n_brake and w["traction_drawn"] == 80e3 * (len(v) - 1 - n_brake)
    assert 0 < w["aero"] / J_PER_KWH < 1  # kWh for 0.6 km: the orders of magnitude of a bus


def test_speed_ups_count_episodes_their_peaks_and_gains():
    from scenarios.cosim.level_stats import speed_ups

    up = lambda a, b: np.linspace(a, b, 6)  # noqa: E731
    # rest -> 10 m/s, cruise, down to 4, up again to 8, brake to rest: two episodes
    v = np.concatenate([up(0, 10), np.full(5, 10.0), up(10, 4)[1:], up(4, 8)[1:], up(8, 0)[1:]])
    n, peaks, gain = speed_ups(v)
    assert n == 2 and peaks == 18.0
    assert np.isclose(gain, 0.5 * (10 ** 2 - 0) + 0.5 * (8 ** 2 - 4 ** 2))
    assert speed_ups(np.full(10, 7.0)) == (0, 0.0, 0.0) and speed_ups(up(9, 0)) == (0, 0.0, 0.0)
