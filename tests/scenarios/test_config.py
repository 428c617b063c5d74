"""Scenario files: shipped files load, every kind of bad input gives its one-line message."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecp.errors import InputError
from scenarios.config import (DEFAULT_PATH, Scenario, default_scenario, format_hhmm,
                              load_scenario, parse_hhmm)
from scheduler.dynamic import DynamicConfig
from scheduler.parked import ParkedAuxRule
from scheduler.plan import StaticPlanConfig
from sumo_nets.build import known_networks

SHIPPED = sorted(DEFAULT_PATH.parent.glob("*.toml"))

MINIMAL = """
[scenario]
name = "t"
network = "adlershof"
seed = 0
traffic = "none"
service_start = "06:00"
service_end = "07:00"

[[lines]]
id = "X1"
headways = [{ from = "06:00", to = "07:00", minutes = 20 }]

[fleet]
buses = 2
"""


def _write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_shipped_files_are_found():
    assert {p.name for p in SHIPPED} >= {"default.toml", "monaco.toml"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    text = path.read_text(encoding="utf-8")
    network = next(line.split('"')[1] for line in text.splitlines() if line.startswith("network"))
    if network in known_networks():
        s = load_scenario(path)
        assert s.source == path.name and s.meta.network == network
    else:  # e.g. monaco before sumo_nets.build registers it: the documented message
        with pytest.raises(InputError, match=rf"^{path.name}: \[scenario\] network: '{network}' .*see README"):
            load_scenario(path)


def test_default_scenario_values():
    s = default_scenario()
    m, f = s.meta, s.fleet
    assert (m.network, m.seed, m.traffic, m.ambient_temperature_c) == ("adlershof", 1, "light", 0.0)
    assert (m.service_start_s, m.service_end_s) == (6 * 3600.0, 9.5 * 3600.0)
    assert [ln.line_id for ln in s.lines] == ["X1", "X2", "X3"]
    assert s.lines[2].running_time_s == 35 * 60.0
    assert [b.headway_s for b in s.lines[0].headways] == [900.0, 600.0, 900.0]
    assert (f.buses, f.spares, f.capacity_j, f.initial_soc) == (9, 1, 288 * 3.6e6, 0.40)
    (c,) = s.chargers
    assert (c.location, c.power_w, c.points) == ("ADL", 150e3, 2)
    assert [(b.start_s / 3600, b.eur_per_kwh) for b in s.tariff.bands][:3] == [(0, 0.18), (6, 0.24), (7, 0.32)]
    assert s.planning.safety_margin == 1.15 and s.planning.min_charge_s == 300.0
    # the plant's buses feel the scenario's weather
    assert s.plant.fleet.ambient_temperature_c == 0.0 and s.plant.fleet.cabin.heating == "resistive"
    assert s.planning == StaticPlanConfig(safety_margin=1.15, arrival_buffer_soc=0.03, min_charge_s=300.0,
                                          milp_time_limit_s=60.0, milp_node_limit=300, method="auto",
                                          parked_power_w=17e3)
    assert s.parked == ParkedAuxRule("operator", keep_warm_s=600.0, standby_w=300.0)


def test_text_and_file_give_the_same_scenario(tmp_path):
    assert load_scenario(MINIMAL) == load_scenario(_write(tmp_path, MINIMAL))
    s = load_scenario(MINIMAL)
    assert s.fleet.capacity_j == 288 * 3.6e6 and s.meta.step_length_s == 1.0 and s.meta.observe_interval_s == 10.0
    assert s.chargers == () and s.dynamic == DynamicConfig()


def test_planning_table_is_the_static_plan_config(tmp_path):
    # every StaticPlanConfig field is a [planning] key (min_charge_s as min_charge_min): a new
    # field of the planner becomes a key without editing the file layer
    s = load_scenario(MINIMAL)
    assert s.planning == StaticPlanConfig()
    # keys in file units are mapped separately; None (a default meaning "derive it") has no TOML form
    in_file_units = {"min_charge_s", "parked_power_w"}
    body = "".join(f"{f.name} = {getattr(StaticPlanConfig(), f.name)!r}\n".replace("'", '"')
                   for f in dataclasses.fields(StaticPlanConfig)
                   if f.name not in in_file_units and getattr(StaticPlanConfig(), f.name) is not None
                   and not f.metadata.get("internal"))  # set by the wiring from [parked], not keys
    s = load_scenario(_write(tmp_path, MINIMAL + "[planning]\n" + body
                             + "min_charge_min = 4\nparked_power_kw = 1.5\n"))
    assert s.planning == StaticPlanConfig(min_charge_s=240.0, parked_power_w=1500.0)


def test_dynamic_table_maps_every_field(tmp_path):
    values = {f.name: (7 if f.name != "weights" else None) for f in dataclasses.fields(DynamicConfig)}
    values.update(energy_margin=1.2, buffer_soc=0.05, ema_alpha=0.5, plan_on="p90", use_predictions=False,
                  margin_rule="spread", spread_z=2.0, energy_cv=0.2, min_energy_ratio=1.0, hold_to_charge=True,
                  on_trip_predictions="arrival", arrival_remaining_factor=0.5)
    del values["weights"]
    body = "\n".join(f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {str(v).lower()}"
                     if isinstance(v, bool) else f"{k} = {float(v)}" for k, v in values.items())
    s = load_scenario(_write(tmp_path, MINIMAL + "[dynamic]\n" + body + "\n[dynamic.weights]\nswap = 5.0\nstrand = 100.0\n"))
    for k, v in values.items():
        assert getattr(s.dynamic, k) == v, k
    assert s.dynamic.weights.swap == 5.0 and s.dynamic.weights.strand == 100.0


# (edit applied to MINIMAL, expected message, a regular expression matched from the start)
BAD = {
    "unknown key": (("buses = 2", "buses = 2\nbussess = 3"),
                    r"x\.toml: \[fleet\] unknown key 'bussess' \(known: buses, spares, battery_kwh, "),
    "unknown table": (("[fleet]", "[flet]\nbuses = 1\n[fleet]"), r"x\.toml: unknown key 'flet' \(known: scenario, lines,"),
    "wrong type": (("seed = 0", "seed = 'a'"), r"x\.toml: \[scenario\] seed: expected an integer >= 0, got 'a'$"),
    "bool is not an int": (("seed = 0", "seed = true"), r"x\.toml: \[scenario\] seed: expected an integer >= 0, got True$"),
    "negative seed": (("seed = 0", "seed = -1"), r"x\.toml: \[scenario\] seed: expected an integer >= 0, got -1$"),
    "step out of range": (("seed = 0", "seed = 0\nstep_length_s = 7"),
                          r"x\.toml: \[scenario\] step_length_s: expected a number in \[0\.1, 5\], got 7$"),
    "bad enum": (("traffic = \"none\"", "traffic = \"jam\""),
                 r"x\.toml: \[scenario\] traffic: expected one of none, light, medium, heavy, congested, got 'jam'$"),
    "bad prediction mode": (("seed = 0", "seed = 0\nprediction_mode = \"oracle\""),
                            r"x\.toml: \[scenario\] prediction_mode: expected one of paper, traffic_aware, adaptive, "
                            r"dwell_aux, calibrated, paper_fitted, got 'oracle'$"),
    "bad plan_on": (("buses = 2", "buses = 2\n[dynamic]\nplan_on = \"p95\""),
                    r"x\.toml: \[dynamic\] plan_on: expected one of point, p90, got 'p95'$"),
    "bad HH:MM": (("service_end = \"07:00\"", "service_end = \"7h00\""),
                  r"x\.toml: \[scenario\] service_end: expected a time \"HH:MM\", got '7h00'$"),
    "HH:MM after 30:00": (("service_end = \"07:00\"", "service_end = \"30:30\""),
                          r"x\.toml: \[scenario\] service_end: expected a time \"HH:MM\" up to 30:00, got '30:30'$"),
    "minutes 60": (("service_end = \"07:00\"", "service_end = \"06:60\""),
                   r"x\.toml: \[scenario\] service_end: expected a time \"HH:MM\", got '06:60'$"),
    "end before start": (("service_end = \"07:00\"", "service_end = \"05:00\""),
                         r"x\.toml: \[scenario\] service_end: must be after service_start, got 05:00 <= 06:00$"),
    "unknown network": (("network = \"adlershof\"", "network = \"atlantis\""),
                        r"x\.toml: \[scenario\] network: 'atlantis' unknown network \(known: adlershof"),
    "missing key": (("buses = 2", "spares = 1"), r"x\.toml: \[fleet\] missing key 'buses'$"),
    "soc order": (("buses = 2", "buses = 2\nreserve_soc = 0.05"),
                  r"x\.toml: \[fleet\] battery reserve_soc: must lie in \[soc_min, soc_max\)$"),
    "headway <= 0": (("minutes = 20", "minutes = 0"),
                     r"x\.toml: \[lines\[0\]\.headways\[0\]\] minutes: expected a number in \(0, 1440\], got 0$"),
    "headway band reversed": (("to = \"07:00\", minutes", "to = \"05:30\", minutes"),
                              r"x\.toml: \[lines\[0\]\.headways\[0\]\] to: must be after from"),
    "duplicate line": (("[fleet]", "[[lines]]\nid = \"X1\"\nheadways = [{ from = \"06:00\", to = \"07:00\", minutes = 30 }]\n[fleet]"),
                       r"x\.toml: \[lines\[1\]\] id: duplicate 'X1'$"),
    "lines not an array": (("[[lines]]\nid = \"X1\"", "[lines]\nid = \"X1\""),
                           r"x\.toml: \[lines\] expected an array of tables"),
    "nan": (("buses = 2", "buses = 2\nbattery_kwh = nan"),
            r"x\.toml: \[fleet\] battery_kwh: expected a number in \[1, 2000\], got nan$"),
    "charger power": (("[fleet]", "[[chargers]]\nid = \"c\"\nlocation = \"ADL\"\npower_kw = -5\n[fleet]"),
                      r"x\.toml: \[chargers\[0\]\] power_kw: expected a number in \(0, 1000\], got -5$"),
    "tariff not from midnight": (("buses = 2", "buses = 2\n[tariff]\nbands = [{ from = \"06:00\", eur_per_kwh = 0.2 }]"),
                                 r"x\.toml: \[tariff\] bands: the first band must start at 00:00$"),
    "planning margin below 1": (("buses = 2", "buses = 2\n[planning]\nsafety_margin = 0.9"),
                                r"x\.toml: \[planning\] safety_margin: must be in \[1, 3\], got 0\.9$"),
    "planning method": (("buses = 2", "buses = 2\n[planning]\nmethod = \"magic\""),
                        r"x\.toml: \[planning\] method: expected one of auto, milp, lns, heuristic, got 'magic'$"),
    "charger CV thresholds differ": (("[fleet]", "[[chargers]]\nid = \"a\"\nlocation = \"ADL\"\npower_kw = 50\n"
                                      "[[chargers]]\nid = \"b\"\nlocation = \"B\"\npower_kw = 50\n"
                                      "cv_threshold_soc = 0.7\n[fleet]"),
                                     r"x\.toml: \[chargers\[1\]\] cv_threshold_soc: 0\.7 differs from chargers\[0\]'s 0\.8"),
    "dynamic unknown key": (("buses = 2", "buses = 2\n[dynamic]\nhorizon_min = 90"),
                            r"x\.toml: \[dynamic\] unknown key 'horizon_min' \(known: horizon_s, "),
    "dynamic range": (("buses = 2", "buses = 2\n[dynamic]\nema_alpha = 2.0"),
                      r"x\.toml: \[dynamic\] ema_alpha: expected a number in \[0, 1\], got 2\.0$"),
    "plant sub-table key": (("buses = 2", "buses = 2\n[plant.sensors]\ngps_sd_m = 3.0"),
                            r"x\.toml: \[plant\.sensors\] SensorParams: unknown key 'gps_sd_m'"),
    "plant key": (("buses = 2", "buses = 2\n[plant]\nbuses = 3"),
                  r"x\.toml: \[plant\] unknown key 'buses' \(known: model, fleet, battery, sensors, passengers\)$"),
    "plant ambient twice": (("buses = 2", "buses = 2\n[plant.fleet]\nambient_temperature_c = 3.0"),
                            r"x\.toml: \[plant\.fleet\] ambient_temperature_c: set it in \[scenario\]"),
    "outputs plots type": (("buses = 2", "buses = 2\n[outputs]\nplots = \"yes\""),
                           r"x\.toml: \[outputs\] plots: expected true or false, got 'yes'$"),
    "not TOML": (("buses = 2", "buses = = 2"), r"x\.toml: not valid TOML \("),
}


@pytest.mark.parametrize("case", sorted(BAD), ids=str)
def test_bad_input_gives_one_line_message(tmp_path, case):
    (old, new), pattern = BAD[case]
    assert old in MINIMAL
    path = _write(tmp_path, MINIMAL.replace(old, new, 1))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert __import__("re").match(pattern, msg), msg


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(InputError, match=r"nope\.toml: cannot read scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_replace_changes_and_revalidates():
    s = default_scenario()
    r = s.replace(traffic="heavy", seed=3, service_end="10:30", fleet__battery_kwh=300.0,
                  **{"planning.min_charge_min": 2, "plant.fleet.loss_scale": [0.9, 1.1]})
    assert (r.meta.traffic, r.meta.seed, r.meta.service_end_s) == ("heavy", 3, 10.5 * 3600)
    assert r.fleet.capacity_j == 300 * 3.6e6 and r.planning.min_charge_s == 120.0
    assert r.plant.fleet.loss_scale == (0.9, 1.1)
    assert r.lines == s.lines and s.meta.traffic == "light"  # the original is untouched
    assert s.replace(service_end_s=36000.0).meta.service_end_s == 36000.0  # field names take SI
    for bad, pattern in [({"traffic": "jam"}, r"\[meta\] traffic: expected one of"),
                         ({"seed": -2}, r"\[meta\] seed: expected an integer >= 0"),
                         ({"service_end": "05:00"}, r"\[meta\] service_end: must be after service_start"),
                         ({"fleet__bussess": 3}, r"\[fleet\] unknown key 'bussess'"),
                         ({"nope__x": 1}, r"replace 'nope__x': no table 'nope'")]:
        with pytest.raises(InputError, match=pattern):
            s.replace(**bad)


def test_to_dict_round_trips_through_json():
    for s in (default_scenario(), default_scenario().replace(seed=9, service_end="26:15")):
        text = json.dumps(s.to_dict())
        back = Scenario.from_dict(json.loads(text))
        assert back == s
        assert back.plant == s.plant and back.dynamic == s.dynamic
        assert json.loads(json.dumps(back.to_dict())) == json.loads(text)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 30 * 3600))
def test_hhmm_round_trips(seconds):
    assert parse_hhmm(format_hhmm(seconds)) == seconds
