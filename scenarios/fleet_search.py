"""The smallest reliable fleet per policy in SUMO: an adaptive search over ``fleet.buses``.

    python -m scenarios.fleet_search SWEEP.toml [SWEEP.toml ...] [--start-buses B]
        [--max-extra K] [--confirm-below K] [--max-late-3min N] [--traffic LEVEL ...] [--seeds SEED ...]
        [--workers N]
        [--scheduler tcp://HOST:PORT] [--reuse DIR ...] [--out DIR]

Each sweep file (the format of :mod:`scenarios.sweep`, without ``"fleet.buses"`` in its grid or
``[set]``) gives the day, the policies (its ``modes``; ``"dynamic.use_predictions" = false``
names the dynamic dispatcher without the on-trip predictions; ``[sweep] policy`` names a one-mode
file's policy, such as an ablation of the dispatcher) and the seeds. For every grid
point x seed a *chain* runs the same day (same plan, same seed) with ``fleet.buses`` = B first
(spares as in the scenario), then, per policy: if the day at B was reliable (no trip cancelled,
no bus stranded; a trip SUMO teleported is counted, not held against the day) one bus fewer
until it is not; otherwise one bus more until it is, at most B + K. The policy's smallest
reliable fleet is the first fleet of that walk that is reliable next to one that is not; it
counts the spares. Every mode of a sweep file runs in
each run, so a run serves every policy of its chain that still needs that fleet.

The search assumes what it cannot check cheaply: that one more bus does not make a reliable day
unreliable. The fleets it did not visit are not claimed either way. That assumption does not
always hold (docs/fair.md round 9: on the two-plug heavy day the dispatcher strands a single bus
at a fleet above one where it was reliable on 5 of 10 seeds), so read the walk's result with the
runs it visited. ``--confirm-below K`` (default 1: the walk above) asks more before a walk ends:
the K fleets below its smallest reliable fleet must all have been run and be unreliable; a
reliable one among them becomes the new smallest and the check goes on below it. With K = 2 a
single unreliable fleet between reliable ones (a bus stranded by chance at one fleet) no longer
ends the walk, for about one run more per walk (a walk that is not reliable up to its top fleet
stays not reached: the fleets below its start are not tried).

``--max-late-3min N`` bounds the lateness too: a day is reliable only when, besides, at most N
of its departures left more than 3 min late. Without it a dispatcher that holds a trip rather
than cancel it (``dynamic.hold_to_charge``) can turn cancellations into late departures and walk
below a fleet that is as reliable in an operator's terms (docs/fair.md round 21). The bound is
a column of ``fleets.csv`` (``max_late_3min``, empty when none) and the plot's title.

Runs are ordinary sweep runs: ``<out>/<sweep name>/runs/<run_id>.parquet`` with the run ids a
sweep with ``"fleet.buses"`` as its last grid axis would give them, so a restarted search
reuses every finished run and ``python -m scenarios.report`` reads the directories. Written at
the end into ``<out>``: ``fleets.csv`` (per policy, traffic level and seed: the smallest
reliable fleet (no trip cancelled, no bus stranded), and at that fleet the late departures over
3 min, the net charging cost and the trips not served for another reason (SUMO teleported the bus);
at the start fleet the same and the cancellations and strandings) and ``paired.csv`` (per
traffic level and policy, the mean paired difference against ``static`` with its 95 %
t-interval), both printed; ``fleets.png`` (each seed's smallest fleet per policy) and
``blocking_trips.csv`` (where a search did not end: the trips cancelled or stranded on the
largest fleet it ran) and ``fleet_comparison.csv`` (per policy, on how many seeds it needs
fewer, as many or more buses than static, every dynamic policy than dynamic without
predictions, and a named ablation than dynamic; a search not reached counting as above its
top fleet; with a sign test).

Exit status (:mod:`scenarios.cli`): 0 every chain finished, 2 bad input (one line on stderr),
3 some runs failed (their chains stop there; the rest finished), 1 a bug.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ecp.errors import InputError
from scenarios.cli import EXIT_OK, EXIT_RUNS_FAILED, HelpFormatter, run_cli
from scenarios.config import Scenario
from scenarios.outputs import OutputError, atomic_write, is_output_oserror, preflight_output_dir
from scenarios.sweep import (RunSpec, Sweep, _client, _collect, add_cluster_arguments, apply_overrides,
                             check_cluster_arguments, execute_run, load_sweep, read_run, run_file_problem,
                             run_id_of, write_failure, write_run)
from scheduler.fair_study import paired

__all__ = ["Chain", "next_fleet", "reliable", "chains_of", "run_search", "fleets_table", "main"]

FLEET_KEY = "fleet.buses"
#: grid axes the tables know how to pair (a policy is its mode and dynamic.use_predictions)
_AXES = ("traffic", "dynamic.use_predictions")
DEFAULT_OUT = Path("out/fleet_search")


def reliable(summary: dict, max_late_3min: int | None = None) -> bool:
    """A day is reliable when no trip was cancelled and no bus stranded (issue 12's definition),
    and, with ``max_late_3min`` = N, at most N departures left more than 3 min late.

    A trip that started but was not served for another reason is not held against the day: in
    the SUMO studies every such trip was one SUMO teleported (a bus stuck for longer than
    SUMO's time-to-teleport), a simulator artefact that repeats on the same trip at every fleet
    of a seed; ``fleets.csv`` counts them at the smallest fleet (``not_served_at_smallest``).
    """
    punctual = max_late_3min is None or summary["late_departures_3min"] <= max_late_3min
    return summary["trips_cancelled"] == 0 and summary["stranded_buses"] == 0 and punctual


def next_fleet(known: dict[int, bool], start: int, lowest: int, highest: int,
               confirm_below: int = 1) -> tuple[int | None, bool]:
    """One policy's walk: ``(fleet to run next, False)`` or ``(smallest reliable fleet, True)``.

    ``known`` maps a fleet (``fleet.buses``) to whether its day was reliable. From ``start``
    the walk goes down while reliable and up while not; it ends on the first reliable fleet next
    to an unreliable one, at ``lowest`` when even that is reliable, and with ``None`` when
    ``highest`` is not reliable. With ``confirm_below`` = K > 1 a found fleet r stands only when
    r - 1, ..., r - K (those >= ``lowest``) were all run and unreliable: the first of them not
    run is run next, and a reliable one becomes r (so the walk goes on below it). K = 1 is the
    plain walk (its r - 1 is always run and unreliable).
    """
    found, done = _plain_walk(known, start, lowest, highest)
    if not done or found is None:
        return found, done
    r, k = found, 1
    while k <= confirm_below and r - k >= lowest:
        below = r - k
        if below not in known:
            return below, False
        if known[below]:  # reliable below an unreliable fleet: the reliability is not monotone here
            r, k = below, 1
        else:
            k += 1
    return r, True


def _plain_walk(known: dict[int, bool], start: int, lowest: int, highest: int) -> tuple[int | None, bool]:
    if start not in known:
        return start, False
    step = -1 if known[start] else +1
    b = start
    while lowest <= b + step <= highest and (b + step) in known and known[b + step] == known[start]:
        b += step
    nxt = b + step
    if not lowest <= nxt <= highest:
        return (b if known[start] else None), True
    if nxt in known:  # the walk crossed: the reliable one of the two
        return (b if known[start] else nxt), True
    return nxt, False


def policy_of(mode: str, scenario: dict, sweep: Sweep | None = None) -> str:
    """The policy a mode of a run stands for: the sweep file's ``policy`` when it names one,
    else the mode, the dynamic one without predictions set apart."""
    if sweep is not None and sweep.policy is not None:
        return sweep.policy
    if mode == "dynamic" and not scenario["dynamic"]["use_predictions"]:
        return "dynamic_no_predictions"
    return mode


@dataclass
class Chain:
    """One grid point x seed of one sweep file: its runs by fleet and its policies' walks.

    Mutable on purpose: :func:`run_search` adds each finished run to ``results``."""

    sweep: Sweep
    base: RunSpec                      # the grid point x seed, fleet as in the scenario
    start: int
    lowest: int
    highest: int
    confirm_below: int = 1             # see next_fleet
    max_late_3min: int | None = None   # see reliable
    results: dict[int, list[dict]] = field(default_factory=dict)   # fleet.buses -> summaries
    files: dict[int, Path] = field(default_factory=dict)           # fleet.buses -> its run file
    failed: str | None = None

    def known(self, mode: str) -> dict[int, bool]:
        return {b: reliable(next(s for s in ss if s["mode"] == mode), self.max_late_3min)
                for b, ss in self.results.items()}

    def walk(self, mode: str) -> tuple[int | None, bool]:
        return next_fleet(self.known(mode), self.start, self.lowest, self.highest, self.confirm_below)

    def next_buses(self) -> int | None:
        """The fleet to run next (the smallest any unfinished policy needs), or None: done."""
        if self.failed is not None:
            return None
        needs = [b for b, done in (self.walk(m) for m in self.sweep.modes) if not done]
        return min(needs) if needs else None

    def spec(self, buses: int) -> RunSpec:
        """The run of this chain's day with ``fleet.buses`` = ``buses``."""
        b = self.base
        sc = apply_overrides(Scenario.from_dict(b.scenario, f"run {b.run_id}"), {FLEET_KEY: buses})
        d = sc.to_dict()
        point = b.point + ((FLEET_KEY, buses),)
        return RunSpec(run_id_of(d, b.until, b.modes, point, b.seed), point, b.seed, d, b.until, b.modes)

    @property
    def spares(self) -> int:
        return int(self.base.scenario["fleet"]["spares"])


def chains_of(sweep, start: int | None, max_extra: int, lowest: int = 1,
              confirm_below: int = 1, max_late_3min: int | None = None) -> list[Chain]:
    """A chain per run of ``sweep``; ``start`` defaults to the scenario's ``fleet.buses``."""
    src = sweep.source
    for key in (FLEET_KEY,):
        if key in sweep.axes or key in dict(sweep.fixed):
            raise InputError(f"{src}: {key}: the fleet search sets it; remove it from [grid] and [set]")
    other = [a for a in sweep.axes if a not in _AXES]
    if other:
        raise InputError(f"{src}: [grid] {other[0]}: the fleet search pairs only over "
                         f"{' and '.join(_AXES)}; run one file per value of {other[0]}")
    chains = []
    for run in sweep.runs:
        b0 = int(run.scenario["fleet"]["buses"]) if start is None else start
        if b0 < lowest:
            raise InputError(f"--start-buses: expected an integer >= {lowest}, got {b0}")
        chains.append(Chain(sweep, run, b0, lowest, b0 + max_extra, confirm_below, max_late_3min=max_late_3min))
    return chains


def _out_dir(root: Path, chain: Chain) -> Path:
    return root / chain.sweep.name


def _reuse(root: Path, chain: Chain, spec, reuse: tuple[Path, ...] = ()) -> bool:
    """Take a finished, trustworthy run file of ``spec``: its own, or one in a ``reuse``
    directory (``runs/`` of a sweep) whose run id ends in the same hash, i.e. the same
    resolved scenario (seed included), ``until`` and modes under another grid slug."""
    digest = spec.run_id.rsplit("-", 1)[1]
    paths = [_out_dir(root, chain) / "runs" / f"{spec.run_id}.parquet"]
    paths += sorted(p for d in reuse for p in (Path(d) / "runs").glob(f"*-{digest}.parquet"))
    for path in paths:
        if path.is_file() and run_file_problem(path) is None:
            rec, _ = read_run(path)
            same = json.loads(json.dumps(spec.scenario, default=str))  # as the record holds it
            if rec["scenario"] == same and rec["until"] == spec.until:
                b = dict(spec.point)[FLEET_KEY]
                chain.results[b], chain.files[b] = rec["summaries"], path
                return True
    return False


def _write(write, out: Path, spec) -> None:
    """A run's file, or a one-line OutputError when the disk refuses it (the finished runs stay)."""
    try:
        write()
    except OSError as exc:
        if not is_output_oserror(exc):
            raise
        raise OutputError(f"{out}: cannot write run {spec.run_id} ({exc.strerror or exc}); the finished "
                          f"runs on disk are kept, run the search again when there is space") from exc


def run_search(chains: list[Chain], root: Path, workers: int = 1, scheduler: str | None = None,
               log=print, reuse: tuple[Path, ...] = ()) -> dict:
    """Run every chain to its end on a dask cluster (local by default); returns counts.

    Runs are written here as they finish (:func:`scenarios.sweep.write_run`), so a killed search
    keeps every finished run and a restart goes on from them. ``reuse``: sweep directories whose
    runs of the same day count as run (see :func:`_reuse`); they are read, not copied."""
    import distributed

    counts = {"chains": len(chains), "runs": 0, "reused": 0, "failed": 0}
    client = cluster = None
    pending: dict = {}
    done = None  # as_completed needs a client: made with the first run that is not reused

    def advance(chain: Chain, priority: int) -> None:
        nonlocal client, cluster, done
        while (b := chain.next_buses()) is not None:
            spec = chain.spec(b)
            if _reuse(root, chain, spec, reuse):
                counts["reused"] += 1
                log(f"{spec.run_id}: {b} + {chain.spares} buses: taken from a finished run")
                continue
            if client is None:
                client, cluster = _client(scheduler, workers)
                done = distributed.as_completed()
            fut = client.submit(execute_run, spec, key=f"run-{spec.run_id}", pure=False, priority=priority)
            pending[fut] = (chain, spec, priority)
            done.add(fut)
            return

    try:
        for k, chain in enumerate(chains):
            advance(chain, -k)  # earlier chains first: a cut-short search has whole seeds
        for fut in (done if done is not None else ()):
            chain, spec, priority = pending.pop(fut)
            out = _out_dir(root, chain)
            try:
                res = fut.result()
            except Exception as exc:  # the worker died
                res = {"ok": False, "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
                       "traceback": traceback.format_exc(), "wall_s": float("nan")}
            b = dict(spec.point)[FLEET_KEY]
            if res["ok"]:
                _write(lambda: write_run(out, chain.sweep, spec, res), out, spec)
                chain.results[b] = res["summaries"]
                chain.files[b] = out / "runs" / f"{spec.run_id}.parquet"
                counts["runs"] += 1
                verdicts = ", ".join(f"{policy_of(s['mode'], spec.scenario, chain.sweep)} "
                                     f"{'reliable' if reliable(s, chain.max_late_3min) else 'not'}"
                                     for s in res["summaries"])
                log(f"{spec.run_id}: {b} + {chain.spares} buses: {verdicts} ({res['wall_s']:.0f} s)")
            else:
                _write(lambda: write_failure(out, chain.sweep, spec, res["error"], res["traceback"],
                                             res["wall_s"]), out, spec)
                chain.failed = res["error"]
                counts["failed"] += 1
                log(f"{spec.run_id} failed: {res['error']}")
            advance(chain, priority)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    for out in {_out_dir(root, c) for c in chains}:
        if (out / "runs").is_dir():
            _collect(out)
    return counts


def _at(chain: Chain, buses, mode: str) -> dict:
    if buses is None or buses not in chain.results:
        return {}
    return next(s for s in chain.results[buses] if s["mode"] == mode)


def fleets_table(chains: list[Chain]) -> pd.DataFrame:
    """One row per chain and policy: ``search`` (found, not reached, unfinished, failed), the
    smallest reliable fleet (spares included; NaN unless found) and the outcomes at it and at
    the start fleet."""
    rows = []
    for ch in chains:
        for mode in ch.sweep.modes:
            smallest, done = ch.walk(mode)
            search = ("failed" if ch.failed is not None else "unfinished" if not done
                      else "not reached" if smallest is None else "found")
            smallest = smallest if search == "found" else None
            at, first = _at(ch, smallest, mode), _at(ch, ch.start, mode)
            rows.append(dict(
                policy=policy_of(mode, ch.base.scenario, ch.sweep), traffic=ch.base.scenario["meta"]["traffic"],
                seed=ch.base.seed, start_fleet=ch.start + ch.spares, top_fleet=ch.highest + ch.spares,
                confirm_below=ch.confirm_below, max_late_3min=ch.max_late_3min,
                search=search, smallest_fleet=float("nan") if smallest is None else smallest + ch.spares,
                fleets_run=" ".join(str(b + ch.spares) for b in sorted(ch.results)),
                late_3min_at_smallest=at.get("late_departures_3min", float("nan")),
                # a reliable day cancels and strands nothing: a trip it did not serve ended early
                # for another reason (in the SUMO studies always a teleport)
                not_served_at_smallest=(at["trips_planned"] - at["trips_served"]) if at else float("nan"),
                net_cost_eur_at_smallest=at.get("net_charging_cost_eur", float("nan")),
                late_3min_at_start=first.get("late_departures_3min", float("nan")),
                cancelled_at_start=first.get("trips_cancelled", float("nan")),
                stranded_at_start=first.get("stranded_buses", float("nan")),
                net_cost_eur_at_start=first.get("net_charging_cost_eur", float("nan")),
                failed=ch.failed or ""))
    return pd.DataFrame(rows)


def fleet_comparison(fleets: pd.DataFrame, against: str = "static") -> pd.DataFrame:
    """Per traffic level and policy: on how many seeds it needs fewer, as many or more buses than
    ``against``, a search that was not reached counting as more than its top fleet (so two such
    searches, or an unfinished one, leave the seed undecided), with the two-sided sign test's p
    over the decided seeds that differ. Unlike a mean over the found fleets this keeps the seeds
    where a policy never became reliable."""
    from scipy import stats

    rows = []
    for (traffic, policy), g in fleets[fleets["policy"] != against].groupby(["traffic", "policy"]):
        ref = fleets[(fleets["traffic"] == traffic) & (fleets["policy"] == against)].set_index("seed")
        counts = dict(fewer=0, same=0, more=0, undecided=0)
        for r in g.itertuples():
            if r.seed not in ref.index:
                continue
            a = _censored(r.search, r.smallest_fleet, r.top_fleet)
            b = _censored(ref.at[r.seed, "search"], ref.at[r.seed, "smallest_fleet"], ref.at[r.seed, "top_fleet"])
            if a is None or b is None or (math.isinf(a) and math.isinf(b)):
                counts["undecided"] += 1
            else:
                counts["fewer" if a < b else "more" if a > b else "same"] += 1
        differ = counts["fewer"] + counts["more"]
        p = stats.binomtest(counts["fewer"], differ).pvalue if differ else float("nan")
        rows.append(dict(traffic=traffic, policy=policy, against=against,
                         n_seeds=sum(counts.values()), **counts, sign_test_p=p))
    return pd.DataFrame(rows, columns=["traffic", "policy", "against", "n_seeds", "fewer", "same", "more",
                                       "undecided", "sign_test_p"])


def _censored(search: str, smallest: float, top: float) -> float | None:
    """A policy's fleet for comparing: the one found, +inf above the top when not reached, else None."""
    return float(smallest) if search == "found" else math.inf if search == "not reached" else None


def blocking_trips(chains: list[Chain], fleets: pd.DataFrame) -> pd.DataFrame:
    """The trips that kept each policy's search from ending: for every chain and policy whose
    smallest reliable fleet was not found, the trips cancelled or stranded on the largest fleet
    it ran (one row each, with the SOC it departed at and its planned energy); with a lateness
    bound (``--max-late-3min``) also the departures more than 3 min late there (status ``late``)."""
    rows = []
    for ch, (_, f) in zip([c for c in chains for _ in c.sweep.modes], fleets.iterrows()):
        if f["search"] == "found" or not ch.files:
            continue
        top = max(ch.files)
        _, trips = read_run(ch.files[top])
        mode = next(m for m in ch.sweep.modes if policy_of(m, ch.base.scenario, ch.sweep) == f["policy"])
        for t in _in_the_way(trips, mode, ch.max_late_3min).itertuples():
            rows.append(dict(policy=f["policy"], traffic=f["traffic"], seed=f["seed"], fleet=top + ch.spares,
                             trip_id=t.trip_id, line_id=t.line_id, status=t.status,
                             planned_departure_s=t.planned_departure_s, soc_at_departure=t.soc_at_departure,
                             planned_energy_kwh=t.planned_energy_kwh, cancel_reason=t.cancel_reason))
    return pd.DataFrame(rows, columns=["policy", "traffic", "seed", "fleet", "trip_id", "line_id", "status",
                                       "planned_departure_s", "soc_at_departure", "planned_energy_kwh",
                                       "cancel_reason"])


def _in_the_way(trips: pd.DataFrame, mode: str, max_late_3min: int | None) -> pd.DataFrame:
    """A day's trips of ``mode`` that keep it unreliable: cancelled or stranded, and with a
    lateness bound also the served ones that departed more than 3 min late (status ``late``)."""
    bad = trips["status"].isin(["cancelled", "stranded"])
    if max_late_3min is not None:
        late = (trips["status"] == "served") & (trips["departure_delay_s"] > 180.0)
        trips = trips.assign(status=trips["status"].where(~late, "late"))
        bad |= late
    return trips[(trips["mode"] == mode) & bad]


_POLICY_STYLE = {"static": ("tab:blue", "s", -0.2), "dynamic": ("tab:orange", "o", 0.0),
                 "dynamic_no_predictions": ("tab:green", "^", 0.2)}
#: policies named by a sweep file (``[sweep] policy``), in the order of their names
_NAMED_STYLES = (("tab:purple", "D", 0.1), ("tab:brown", "v", -0.1), ("tab:pink", "P", 0.3),
                 ("tab:olive", "X", -0.3))


def plot_fleets(fleets: pd.DataFrame, path: Path) -> list[str]:
    """``fleets.png``: per traffic level, each seed's smallest reliable fleet per policy; a
    hollow marker above the level's top fleet where it was not reached (an unfinished or
    failed search has no marker), labelled with the policy's own top fleet (joined searches may
    stop at different fleets). Returns the legend labels."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    named = sorted(p for p in fleets["policy"].unique() if p not in _POLICY_STYLE)
    style = {**_POLICY_STYLE, **{p: _NAMED_STYLES[k % len(_NAMED_STYLES)] for k, p in enumerate(named)}}
    levels = sorted(fleets["traffic"].unique())
    fig, axs = plt.subplots(1, len(levels), figsize=(6.5 * len(levels), 5.0), squeeze=False)
    for ax, level in zip(axs.flat, levels):
        f = fleets[fleets["traffic"] == level]
        top = int(f["top_fleet"].max())
        for policy, g in f.groupby("policy"):
            color, marker, dx = style[policy]
            hit, miss = g["search"] == "found", g["search"] == "not reached"
            if hit.any():
                ax.scatter(g.loc[hit, "seed"] + dx, g.loc[hit, "smallest_fleet"], color=color, marker=marker,
                           label=f"{policy} (mean {g.loc[hit, 'smallest_fleet'].mean():.1f} over "
                                 f"{int(hit.sum())} of {len(g)} seeds)", zorder=3)
            if miss.any():
                ax.scatter(g.loc[miss, "seed"] + dx, np.full(int(miss.sum()), top + 1), facecolors="none",
                           edgecolors=color, marker=marker, zorder=3,
                           label=f"{policy}: not reliable up to {int(g.loc[miss, 'top_fleet'].max())} buses")
        seeds = sorted(f["seed"].unique())
        ax.set_xticks(seeds)
        ax.yaxis.set_major_locator(matplotlib.ticker.MultipleLocator(1))
        # the row of searches not reached is not a fleet: label it "> top", set it apart
        ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(
            lambda y, _: f"> {top}" if round(y) == top + 1 else f"{y:.0f}" if y <= top else ""))
        if (f["search"] == "not reached").any():  # else the empty row would only stretch the axis
            ax.axhline(top + 0.5, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel("seed")
        ax.set_ylabel("smallest reliable fleet [buses, spares included]")
        ax.set_title(f"{level} traffic: no trip cancelled, no bus stranded{_late_rule(f)}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)  # off the data
    fig.tight_layout()
    # "tight": the legend below the axes grows with the policies' names and is not clipped
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png", bbox_inches="tight"))
    labels = [t.get_text() for ax in axs.flat for t in ax.get_legend().get_texts()]
    plt.close(fig)
    return labels


def _late_rule(fleets: pd.DataFrame) -> str:
    """The lateness bound of a level's searches for the plot's title ('' when none)."""
    bounds = fleets["max_late_3min"].dropna().unique() if "max_late_3min" in fleets else []
    if len(bounds) == 0:
        return ""
    if list(bounds) == [0]:
        return ", no departure > 3 min late"
    return ", at most " + " / ".join(f"{int(b)}" for b in sorted(bounds)) + " departures > 3 min late"


def write_tables(fleets: pd.DataFrame, root: Path, blocking: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every table and the plot into ``root``; returns the paired table."""
    cols = ("smallest_fleet", "late_3min_at_smallest", "net_cost_eur_at_smallest",
            "late_3min_at_start", "net_cost_eur_at_start")
    table = pd.concat([paired(fleets, c) for c in cols], ignore_index=True)
    root.mkdir(parents=True, exist_ok=True)
    atomic_write(root / "fleets.csv", lambda tmp: fleets.to_csv(tmp, index=False))
    atomic_write(root / "paired.csv", lambda tmp: table.to_csv(tmp, index=False))
    comparison = pd.concat([fleet_comparison(fleets, "static"),
                            fleet_comparison(fleets[fleets["policy"] != "static"], "dynamic_no_predictions"),
                            # an ablation of the dispatcher against the dispatcher it varies
                            fleet_comparison(fleets[~fleets["policy"].isin(["static", "dynamic_no_predictions"])],
                                             "dynamic")],
                           ignore_index=True)
    atomic_write(root / "fleet_comparison.csv", lambda tmp: comparison.to_csv(tmp, index=False))
    if blocking is not None:
        atomic_write(root / "blocking_trips.csv", lambda tmp: blocking.to_csv(tmp, index=False))
    if fleets["search"].isin(["found", "not reached"]).any():
        plot_fleets(fleets, root / "fleets.png")
    return table


def _only(chains: list[Chain], flag: str, wanted, key) -> list[Chain]:
    """The chains whose ``key`` is one of ``wanted`` (None: all); a value no file has is bad input."""
    if wanted is None:
        return chains
    have = {key(c) for c in chains}
    missing = [w for w in wanted if w not in have]
    if missing:
        raise InputError(f"{flag}: {missing[0]!r} is in none of the sweep files "
                         f"(they have: {', '.join(map(str, sorted(have)))})")
    return [c for c in chains if key(c) in wanted]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m scenarios.fleet_search", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter,
                                 epilog="exit status: 0 done, 2 bad input, 3 some runs failed, 1 a bug")
    ap.add_argument("files", type=Path, nargs="+", help="sweep files (TOML), one set of policies each")
    ap.add_argument("--start-buses", type=int, default=None,
                    help="fleet.buses of every chain's first day (default: the scenario's)")
    ap.add_argument("--max-extra", type=int, default=5, help="at most this many buses above the start")
    ap.add_argument("--confirm-below", type=int, default=1, metavar="K",
                    help="a walk ends only when the K fleets below its smallest reliable fleet were "
                         "run and unreliable (1: the plain walk)")
    ap.add_argument("--max-late-3min", type=int, default=None, metavar="N",
                    help="a reliable day also has at most N departures more than 3 min late "
                         "(default: lateness not counted)")
    add_cluster_arguments(ap)
    ap.add_argument("--traffic", nargs="+", default=None, metavar="LEVEL",
                    help="only the chains of these traffic levels (default: every level of the files)")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                    help="only the chains of these seeds (default: every seed of the files)")
    ap.add_argument("--reuse", type=Path, nargs="*", default=[], metavar="DIR",
                    help="sweep directories whose finished runs of the same day are taken, not run again")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help="results root: one run directory per sweep file, the tables beside them")
    return ap


def _check_policies_distinct(sweeps: list[Sweep], files: list) -> None:
    """Two files whose modes go by the same policy name would mix their days in one table row."""
    seen: dict[str, str] = {}
    for sweep, f in zip(sweeps, files):
        scenario = sweep.runs[0].scenario
        for mode in sweep.modes:
            name = policy_of(mode, scenario, sweep)
            if name in seen:
                raise InputError(f"{f}: policy {name!r} is also {seen[name]}'s; name one of them "
                                 f"with [sweep] policy")
            seen[name] = str(f)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        check_cluster_arguments(args)
        if args.max_extra < 0:
            raise InputError(f"--max-extra: expected an integer >= 0, got {args.max_extra}")
        if args.confirm_below < 1:
            raise InputError(f"--confirm-below: expected an integer >= 1, got {args.confirm_below}")
        if args.max_late_3min is not None and args.max_late_3min < 0:
            raise InputError(f"--max-late-3min: expected an integer >= 0, got {args.max_late_3min}")
        sweeps = [load_sweep(f) for f in args.files]
        names = [s.name for s in sweeps]
        if len(set(names)) != len(names):
            raise InputError(f"{args.files[names.index(names[-1])]}: [sweep] name {names[-1]!r} used by two files")
        _check_policies_distinct(sweeps, args.files)
        for d in args.reuse:
            if not (d / "runs").is_dir():
                raise InputError(f"--reuse: {d}: not a sweep directory (no runs/ in it)")
        # seed by seed across the files: a cut-short search has every policy of its seeds
        chains = sorted((c for s in sweeps for c in chains_of(s, args.start_buses, args.max_extra,
                                                                 confirm_below=args.confirm_below,
                                                                 max_late_3min=args.max_late_3min)),
                        key=lambda c: c.base.seed)
        chains = _only(chains, "--traffic", args.traffic, lambda c: c.base.scenario["meta"]["traffic"])
        chains = _only(chains, "--seeds", args.seeds, lambda c: c.base.seed)
        preflight_output_dir(args.out, "--out", require_replaceable=False)
        t0 = time.perf_counter()
        counts = run_search(chains, args.out, args.workers, args.scheduler,
                            log=lambda m: print(m, file=sys.stderr, flush=True), reuse=tuple(args.reuse))
        fleets = fleets_table(chains)
        table = write_tables(fleets, args.out, blocking_trips(chains, fleets))
        with pd.option_context("display.width", 180, "display.max_rows", 200):
            print(fleets.drop(columns="failed").to_string(index=False))
            print(table.round(2).to_string(index=False))
            print(pd.read_csv(args.out / "fleet_comparison.csv").round(3).to_string(index=False))
        counts.update(out=str(args.out), wall_s=round(time.perf_counter() - t0, 1))
        print(json.dumps(counts))
        return EXIT_RUNS_FAILED if counts["failed"] else EXIT_OK

    return run_cli(body)


if __name__ == "__main__":
    # run as scenarios.fleet_search, not __main__, so workers unpickle execute_run by name
    from scenarios.fleet_search import main as _main

    raise SystemExit(_main())
