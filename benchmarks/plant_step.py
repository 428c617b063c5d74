"""Speed of Plant.step (the fleet's compiled step) against the numpy fleet step it replaced
and against per-bus Python loops, same run.

Prints JSON: median microseconds per step for each fleet size (24 and 200 buses by default) of
* ``vectorised``: one ``Plant.step`` for the whole fleet (one compiled call, issue 15 part 1);
* ``numpy_step``: the numpy fleet step it replaced, ``scenarios.plant.reference.NumpyPlant``,
  timed step by step interleaved with ``vectorised`` so that both see the same machine load;
* ``per_bus_loop``: the same work as one single-bus ``Plant.step`` per bus in a Python loop;
* ``reference_loop``: the physics-only scalar loop ``scenarios.plant.reference.reference_step``;
and the ratios against ``vectorised``. GPS conversion through pyproj (UTM 33N -> WGS84), as a
net projection would be; ``vectorised_linear_projection_us`` is the step with a linear
stand-in instead, the plant's own cost.

Run: ``python benchmarks/plant_step.py [--steps 400] [--buses 24 200]``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from pyproj import Transformer

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenarios.plant import Plant, SumoState, draw_fleet  # noqa: E402
from scenarios.plant.reference import NumpyPlant, reference_step  # noqa: E402

_TO_LONLAT = Transformer.from_crs("EPSG:32633", "EPSG:4326", always_xy=True)


def xy_to_lonlat(x, y):
    return _TO_LONLAT.transform(x + 400_000.0, y + 5_800_000.0)


def states(n, steps, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        v = rng.uniform(0, 15, n)
        v[rng.random(n) < 0.2] = 0.0
        stop = v == 0
        out.append(SumoState(v, rng.uniform(-1.5, 1.0, n), rng.uniform(-2, 2, n),
                             rng.uniform(0, 5000, n), rng.uniform(0, 5000, n), stop, stop))
    return out


def linear_lonlat(x, y):
    """A local equirectangular projection: the plant's cost without pyproj's."""
    return 13.5 + x / 67_900.0, 52.4 + y / 110_574.0


def interleaved_us(fn_a, fn_b, items) -> tuple[float, float]:
    """Median microseconds of ``fn_a`` and ``fn_b``, timed alternately on each item."""
    ta, tb = [], []
    for item in items:
        t0 = time.perf_counter()
        fn_a(item)
        t1 = time.perf_counter()
        fn_b(item)
        t2 = time.perf_counter()
        ta.append(t1 - t0)
        tb.append(t2 - t1)
    return float(np.median(ta) * 1e6), float(np.median(tb) * 1e6)


def split(state: SumoState, k: int) -> SumoState:
    return SumoState(*(getattr(state, f)[k:k + 1] for f in state.__dataclass_fields__))


def median_us(fn, items, means: dict | None = None, key: str = "") -> float:
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - t0)
    if means is not None:
        means[key] = round(float(np.mean(times) * 1e6), 1)
    return float(np.median(times) * 1e6)


def bench(n: int, steps: int) -> dict:
    buses = draw_fleet(n, 1)
    sts = states(n, steps)
    plant = Plant(buses, xy_to_lonlat, initial_passengers=30)
    # The mean includes the per-bus noise-block refills (one Python loop every 256 steps).
    means: dict = {}
    vec = median_us(lambda s: plant.step(1.0, s), sts, means, "vectorised_mean_us")
    new, old = Plant(buses, xy_to_lonlat, initial_passengers=30), NumpyPlant(buses, xy_to_lonlat, initial_passengers=30)
    vec_again, numpy_step = interleaved_us(lambda s: new.step(1.0, s), lambda s: old.step(1.0, s), sts)
    linear = Plant(buses, linear_lonlat, initial_passengers=30)
    vec_linear = median_us(lambda s: linear.step(1.0, s), sts)

    singles = [Plant([b], xy_to_lonlat, initial_passengers=30) for b in buses]
    per_bus_states = [[split(s, k) for k in range(n)] for s in sts]  # split outside the timing

    def loop(parts):
        for p, s in zip(singles, parts):
            p.step(1.0, s)
    per_bus = median_us(loop, per_bus_states)

    soc, mass = plant.soc, plant.mass_kg
    aux = plant.step(1.0, sts[0])[1].aux_power_w
    ref = median_us(lambda s: reference_step(buses, soc, mass, s.speed_mps, s.accel_mps2,
                                             s.slope_deg, 1.0, aux), sts)
    return {"n_buses": n, "steps": steps, "vectorised_us": round(vec, 1),
            "vectorised_interleaved_us": round(vec_again, 1), "numpy_step_us": round(numpy_step, 1),
            "numpy_step_ratio": round(numpy_step / vec_again, 2),
            "vectorised_linear_projection_us": round(vec_linear, 1),
            "per_bus_loop_us": round(per_bus, 1), "reference_loop_us": round(ref, 1),
            "per_bus_loop_ratio": round(per_bus / vec, 2),
            "reference_loop_ratio": round(ref / vec, 2),
            "vectorised_us_per_bus": round(vec / n, 2), **means}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--buses", type=int, nargs="+", default=[24, 200])
    args = ap.parse_args()
    print(json.dumps({"benchmark": "plant_step", "results": [bench(n, args.steps) for n in args.buses]},
                     indent=2))


if __name__ == "__main__":
    main()
