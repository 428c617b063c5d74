"""Every scenario key reaches the component it names (compared on the wired configurations),
and the physical ones change the simulation: a smaller pack loses SOC faster on the same trip."""
from __future__ import annotations

import copy
import dataclasses
import re
import typing

import numpy as np
import pytest

from ecp.errors import InputError
from scenarios.config import Scenario, _keys, default_scenario
from scenarios.instance import LineFacts, build_instance
from scenarios.wiring import Wiring, wire

FACTS = {"X1": LineFacts(5720.0, 820.0, 3.5e6 * 3.6), "X2": LineFacts(5273.0, 780.0, 3.2e6 * 3.6),
         "X3": LineFacts(9265.0, 1340.0, 5.7e6 * 3.6)}
COMPONENTS = tuple(f.name for f in dataclasses.fields(Wiring) if f.name != "source")

#: the component(s) each key configures: the longest matching prefix of its path wins
EXPECTED = {
    "meta.name": {"name"},
    "meta.network": {"network"},
    "meta.seed": {"sumo", "day"},
    "meta.traffic": {"sumo", "day"},
    "meta.service_start_s": {"timetable"},
    "meta.service_end_s": {"timetable"},
    "meta.step_length_s": {"sumo"},
    "meta.observe_interval_s": {"day"},
    "meta.prediction_mode": {"prediction"},
    "meta.signal_prior": {"prediction"},
    "meta.probe_speeds": {"prediction"},
    # the weather also sets the cabin rewarm energy the planner books for a parked bus ([parked])
    "meta.ambient_temperature_c": {"plant", "planner"},
    "lines": {"timetable"},
    "fleet": {"fleet"},
    "fleet.capacity_j": {"fleet", "plant"},     # the operator's capacity is the plant's pack
    "fleet.initial_soc": {"fleet", "plant"},    # the ledger's and the plant's start SOC
    "chargers": {"chargers"},
    "chargers.cv_threshold_soc": {"chargers", "plant"},  # the plant's CV threshold
    "tariff": {"tariff"},
    "planning": {"planner"},
    "planning.min_charge_s": {"planner", "static_dispatch"},
    "dynamic": {"dynamic"},
    "plant": {"plant"},
    # what a cold cabin costs to rewarm after parking with the auxiliaries off (planner's parked draw)
    "plant.fleet.aux_scale": {"plant", "planner"},
    "plant.fleet.cabin.heat_capacity_j_per_k": {"plant", "planner"},
    "plant.fleet.cabin.heat_set_c": {"plant", "planner"},
    "plant.fleet.cabin.heating": {"plant", "planner"},
    "parked": {"plant", "planner"},             # the executor applies it, the planner books it
    "outputs": {"outputs"},
    "outputs.trace_every_s": {"outputs", "sumo"},
}
#: keys that exist once but are read elsewhere under the same value: not walked
NOT_KEYS = {"plant.fleet.ambient_temperature_c"}  # set by [scenario] ambient_temperature_c


def _leaves(cls, obj, path=()):
    """(path, value, declared type) of every leaf key of a scenario, arrays at their last item."""
    hints = typing.get_type_hints(cls)
    for name, f in _keys(cls, si=True).items():
        tp, value = hints[name], getattr(obj, name)
        args = typing.get_args(tp)
        if dataclasses.is_dataclass(tp):
            yield from _leaves(tp, value, path + (name,))
        elif typing.get_origin(tp) is tuple and args and dataclasses.is_dataclass(args[0]):
            if value:  # the last item: the first tariff band must start at 00:00
                yield from _leaves(args[0], value[-1], path + (name, len(value) - 1))
        else:
            yield path + (name,), value, tp


def _candidates(value, tp):
    """Changed values to try, in order, until one validates."""
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, value - 1]
    if isinstance(value, float):
        return [value * 1.1, value * 0.9, value + 0.05, value - 0.05, value + 60.0, value - 60.0, 0.5]
    if isinstance(value, tuple) and value and all(isinstance(v, tuple) for v in value):
        # a table of pairs (e.g. a profile over the day): scale every number in it
        return [tuple(tuple(x * f if isinstance(x, float) else x for x in v) for v in value)
                for f in (1.05, 0.95)]
    if isinstance(value, tuple):
        return [tuple(type(v)(v * 1.05) if isinstance(v, float) else v + 1 for v in value),
                tuple(type(v)(v * 0.95) if isinstance(v, float) else v - 1 for v in value)]
    if isinstance(value, str):
        return ["p90", "heavy", "milp", "heuristic", "battery", "adaptive", "calibrated", "none", "X9", "x"]
    if value is None:
        return ["ADL", 1500.0, 3600.0, 12]  # 12: an optional count (planning.history_buses)
    if isinstance(value, dict):  # per-stop values
        return [{**value, "ADL": 0.5}]
    raise AssertionError(f"no candidate for {value!r}")


def _with(s: Scenario, path, new) -> Scenario:
    data = copy.deepcopy(s.to_dict())
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = list(new) if isinstance(new, tuple) else new
    return Scenario.from_dict(data, s.source)


def _choices(s: Scenario, path) -> list[str]:
    """The allowed strings of a key, read from the message a bad one gets ("one of a, b")."""
    try:
        _with(s, path, "?not-a-choice?")
    except InputError as exc:
        m = re.search(r"one of ([\w, ]+?)(?:, got|\)|$)", str(exc))
        return [c.strip() for c in m[1].split(",")] if m else []
    return []


def _changed(s: Scenario, path, value, tp):
    """A valid scenario with ``path`` set to another value, or None."""
    extra = _choices(s, path) if isinstance(value, str) else []
    for new in extra + _candidates(value, tp):
        if new == value:
            continue
        try:
            return _with(s, path, new)
        except (InputError, TypeError):
            continue
    return None


def _comparable(obj):
    """Nested plain values (dataclasses with eq=False, such as BatteryParams, by their fields)."""
    if dataclasses.is_dataclass(obj):
        return tuple((f.name, _comparable(getattr(obj, f.name))) for f in dataclasses.fields(obj) if f.init)
    if isinstance(obj, (tuple, list)):
        return tuple(_comparable(v) for v in obj)
    if isinstance(obj, np.ndarray):
        return tuple(obj.tolist())
    return obj


def _expected(path) -> set[str]:
    names = [p for p in path if not isinstance(p, int)]
    for k in range(len(names), 0, -1):
        if ".".join(names[:k]) in EXPECTED:
            return EXPECTED[".".join(names[:k])]
    raise AssertionError(f"no component named for key {'.'.join(names)}")


BASE = default_scenario()
LEAVES = [(p, v, t) for p, v, t in _leaves(Scenario, BASE)
          if ".".join(x for x in p if not isinstance(x, int)) not in NOT_KEYS]


def test_the_walk_covers_every_table():
    tables = {p[0] for p, _, _ in LEAVES}
    assert tables == {f.name for f in dataclasses.fields(Scenario) if f.name != "source"}
    assert len(LEAVES) > 60


@pytest.mark.parametrize("path, value, tp", LEAVES, ids=[".".join(map(str, p)) for p, _, _ in LEAVES])
def test_every_key_changes_the_component_it_names(path, value, tp):
    name = ".".join(x for x in path if not isinstance(x, int))
    if name == "meta.network":  # another network is another known network: the mapping is identity
        assert wire(BASE).network == BASE.meta.network
        return
    changed = _changed(BASE, path, value, tp)
    assert changed is not None, f"{name}: no other valid value found"
    a, b = wire(BASE), wire(changed)
    moved = {c for c in COMPONENTS if _comparable(getattr(a, c)) != _comparable(getattr(b, c))}
    assert moved == _expected(path), f"{name}: changed {sorted(moved)}"


def _soc_drop(built, tmp_path, battery_kwh: float) -> float:
    from scenarios.cosim.engine import Engine

    s = default_scenario().replace(fleet__battery_kwh=battery_kwh, traffic="none", fleet__initial_soc=0.9)
    w = wire(s)
    instance = build_instance(w, built, FACTS)
    setup = w.engine_setup(built, instance, tmp_path / f"pack{battery_kwh:g}")
    setup = dataclasses.replace(setup, begin_s=7 * 3600.0, end_s=7 * 3600.0 + 600.0, trace_every_s=0.0)
    with Engine(setup) as eng:
        assert eng.plant.battery.nominal_energy_j == battery_kwh * 3.6e6
        eng.start_trip(0, "X1", "X1.a")
        soc0 = float(eng.plant.soc[0])
        while eng.time_s < setup.end_s and eng.on_trip(0):
            eng.step()
        return soc0 - float(eng.plant.soc[0])


@pytest.mark.sumo
def test_a_150_kwh_pack_loses_soc_288_over_150_times_faster(adlershof, tmp_path):
    small, large = _soc_drop(adlershof, tmp_path, 150.0), _soc_drop(adlershof, tmp_path, 288.0)
    assert large > 0.01  # ten minutes of X1 with 11.5 kW of heating: a few percent of 288 kWh
    # the same SUMO trajectory and the same power draw; the small pack sits lower on its OCV
    # curve after the trip, so it needs a little more charge for the same energy
    assert small / large == pytest.approx(288.0 / 150.0, rel=0.03)
