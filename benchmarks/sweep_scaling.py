"""Sweep throughput against the number of dask workers, through a scheduler address.

    python benchmarks/sweep_scaling.py [--runs 100] [--workers 1,2] [--until 06:10] [--modes static]
                                       [--no-warmup]

For each worker count W it starts a ``distributed.LocalCluster`` of W single-threaded worker
processes and submits the same sweep (``--runs`` seeds of the default scenario cut at
``--until``) to it by its address, exactly as ``python -m scenarios.sweep FILE --scheduler
tcp://HOST:PORT`` does on a real cluster; each worker count writes a fresh directory. Prints
JSON: wall time, runs per minute per worker count, and the efficiency
throughput_W / ((W / W_0) x throughput_W0) against the first count W_0 (1.0: perfect; null when
only one count is measured). Cluster start-up is outside the timing (a
real cluster is already up); result writing is inside. An untimed sweep of ``WARMUP_RUNS`` runs
on the largest worker count goes first (``--no-warmup`` leaves it out), so that the order of
the worker counts does not decide which pays the machine's warm-up. Other load on the machine lowers the
numbers; ``cpus`` and the load averages are printed with them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ecp.errors import InputError  # noqa: E402
from scenarios.sweep import load_sweep, run_sweep  # noqa: E402


def _workers(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of integers, got {text!r}") from None
    if not values or any(v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"expected worker counts >= 1, got {text!r}")
    return values


def _runs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 1 <= n <= 10000:
        raise argparse.ArgumentTypeError(f"expected 1 to 10000 runs, got {n}")
    return n


def sweep_file(folder: Path, runs: int, until: str, modes: list[str]) -> Path:
    """A sweep of ``runs`` seeds (one grid point) of the default scenario."""
    f = folder / "scaling.toml"
    f.write_text(f'[sweep]\nname = "scaling"\nseeds = {list(range(1, runs + 1))}\nuntil = "{until}"\n'
                 f"modes = {json.dumps(modes)}\n"
                 '[grid]\n"chargers.power_kw" = [300.0]\n'
                 '[set]\n"outputs.trace_every_s" = 30.0\n'
                 # planned on the ECP, as measured: the runs measure throughput, not a history
                 '"planning.energy_source" = "ecp"\n')
    return f


#: runs of the untimed sweep before the timed ones: the first sweep on a machine ran at half its
#: later rate for its first two minutes (24 Dec 2026: 1 then 2 workers gave an efficiency of
#: 1.26, 2 then 1 gave 0.98), so no worker count is timed on a cold machine
WARMUP_RUNS = 20


def _timed_sweep(distributed, sweep, workers: int, out: Path):
    """Run ``sweep`` on a fresh local cluster of ``workers``: (wall time [s], counts); the
    cluster's start and stop are outside the timing."""
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        t0 = time.perf_counter()
        counts = run_sweep(sweep, out, scheduler=cluster.scheduler_address, progress=False)
        return time.perf_counter() - t0, counts


def main(argv=None) -> int:
    import distributed

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=_runs, default=100, help="runs of the sweep (default: 100)")
    ap.add_argument("--workers", type=_workers, default=[1, 2], help="worker counts, e.g. 1,2,4 (default: 1,2)")
    ap.add_argument("--until", default="06:10", help="serve trips departing before HH:MM (default: 06:10)")
    ap.add_argument("--modes", default="static", help="static, dynamic or static,dynamic (default: static)")
    ap.add_argument("--no-warmup", action="store_true",
                    help="no untimed sweep first: the first worker count pays the machine's warm-up")
    args = ap.parse_args(argv)
    modes = args.modes.split(",")
    with tempfile.TemporaryDirectory(prefix="sweep-scaling-") as tmp:
        try:
            sweep = load_sweep(sweep_file(Path(tmp), args.runs, args.until, modes))
        except InputError as exc:  # a bad --until or --modes: one line, exit 2
            print(f"error: {exc}", file=sys.stderr)
            return 2
        result = {"runs": len(sweep.runs), "until": args.until, "modes": modes, "cpus": os.cpu_count(),
                  "load_avg_1min_before": round(os.getloadavg()[0], 2), "by_workers": []}
        if not args.no_warmup:
            warm = load_sweep(sweep_file(Path(tmp), min(args.runs, WARMUP_RUNS), args.until, modes))
            result["warmup_runs"] = len(warm.runs)
            _timed_sweep(distributed, warm, max(args.workers), Path(tmp) / "warmup")
        for w in args.workers:
            wall, counts = _timed_sweep(distributed, sweep, w, Path(tmp) / f"w{w}")
            if counts["finished"] != len(sweep.runs):
                print(json.dumps({"error": f"{counts['failed']} runs failed", "workers": w, **counts}))
                return 3
            result["by_workers"].append({"workers": w, "wall_s": round(wall, 1),
                                         "runs_per_min": round(60.0 * len(sweep.runs) / wall, 3)})
        base = result["by_workers"][0]
        for row in result["by_workers"]:
            # against the first worker count of this run; one count alone has no baseline
            row["efficiency"] = (None if len(result["by_workers"]) == 1 else
                                 round(row["runs_per_min"] / (row["workers"] / base["workers"] * base["runs_per_min"]), 3))
        result["load_avg_1min_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
