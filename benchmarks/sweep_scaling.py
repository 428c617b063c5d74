"""Sweep throughput on 1 and 2 local workers, same small sweep, measured in the same run.

    python benchmarks/sweep_scaling.py [--runs 4] [--until 06:20]

Runs a sweep of ``--runs`` grid points (charger power values) x 1 seed of the default
scenario cut at ``--until`` twice into fresh directories, with 1 and with 2 workers, through
the same :func:`scenarios.sweep.run_sweep` the command uses (cluster start-up included, as a
user sees it). Prints JSON: wall time and runs per minute for each, and the scaling
efficiency throughput_2 / (2 x throughput_1) (1.0: perfect; the 2-worker cluster also starts
one more process). Other load on the machine lowers both numbers.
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

from scenarios.sweep import load_sweep, run_sweep  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--until", default="06:20")
    args = ap.parse_args(argv)
    powers = [100.0 + 25.0 * k for k in range(args.runs)]
    with tempfile.TemporaryDirectory(prefix="sweep-scaling-") as tmp:
        f = Path(tmp) / "scaling.toml"
        f.write_text(f'[sweep]\nname = "scaling"\nseeds = [1]\nuntil = "{args.until}"\n'
                     f'[grid]\n"chargers.power_kw" = {powers}\n'
                     '[set]\n"outputs.trace_every_s" = 10.0\n')
        sweep = load_sweep(f)
        result = {"runs": len(sweep.runs), "until": args.until, "cpus": os.cpu_count(),
                  "load_avg_1min_before": os.getloadavg()[0]}
        for workers in (1, 2):
            t0 = time.perf_counter()
            counts = run_sweep(sweep, Path(tmp) / f"w{workers}", workers=workers, progress=False)
            wall = time.perf_counter() - t0
            if counts["finished"] != len(sweep.runs):
                print(json.dumps({"error": f"{counts['failed']} runs failed", **counts}))
                return 1
            result[f"wall_s_{workers}"] = round(wall, 1)
            result[f"runs_per_min_{workers}"] = round(60.0 * len(sweep.runs) / wall, 3)
        result["scaling_efficiency"] = round(result["runs_per_min_2"] / (2 * result["runs_per_min_1"]), 3)
        result["load_avg_1min_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
