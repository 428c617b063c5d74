"""Every bad input of issue 14 and the validations that already held, in one table.

Command lines run as real subprocesses (``python -m ...``): each case gives its documented
exit code (scenarios/cli.py: 0 ok, 1 a bug, 2 bad input, 3 some runs failed) and, for the
project's own messages, exactly one line on stderr that names the input. argparse's own
errors (a choice not offered) print the usage first; for those only the last line is
checked. Library inputs (the ECP, the scenario parser, GTFS) are checked in-process.

The main job's cases rely on its output preflight and flag-named overrides
(``scenarios.outputs.preflight_output_dir``, ``scenarios.cli.apply_cli_overrides``).
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import ecp
from ecp.errors import InputError
from ecp.loss import DEFAULT_LOSS_MAP

REPO = Path(__file__).resolve().parents[1]

SWEEP = """[sweep]
name = "{name}"
seeds = [1]
{extra}
[grid]
traffic = ["light"]
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """The bad files and places the cases point at."""
    d = tmp_path_factory.mktemp("bad")
    (d / "afile").write_text("not a directory")
    (d / "latin1.toml").write_bytes("[scenario]\nname = \"M\xfcnchen\"\n".encode("latin-1"))
    default = (REPO / "scenarios" / "default.toml").read_text()
    assert "running_time_min = 22" in default
    (d / "long_run.toml").write_text(default.replace("running_time_min = 22", "running_time_min = 100000", 1))
    (d / "unknown_key.toml").write_text(default.replace("[fleet]", "[fleet]\nbusses = 3", 1))
    (d / "traversal.toml").write_text(SWEEP.format(name="../../../x", extra=""))
    (d / "absolute.toml").write_text(SWEEP.format(name="/tmp/x", extra=""))
    (d / "early.toml").write_text(SWEEP.format(name="early", extra='until = "05:00"'))
    (d / "ok.toml").write_text(SWEEP.format(name="ok", extra='until = "06:20"'))
    (d / "sweep_latin1.toml").write_bytes(SWEEP.format(name="M\xfcnchen", extra="").encode("latin-1"))
    (d / "not_toml.toml").write_text("[sweep\n")
    for name, content in (("zero", b""), ("corrupt", b'{"name": "x", "gr')):
        (d / name).mkdir()
        (d / name / "sweep.json").write_bytes(content)
    (d / "empty_sweep").mkdir()
    (d / "foreign").mkdir()
    (d / "foreign" / "notes.txt").write_text("mine")
    return {"dir": d}


def _ro_dir(base: Path) -> Path:
    """A directory no file can be created in: a read-only tmpfs for root, mode 555 otherwise."""
    ro = base / "ro"
    if ro.exists():
        return ro
    ro.mkdir()
    if os.geteuid() == 0:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                           capture_output=True, text=True)
        if r.returncode:
            pytest.skip(f"root but cannot mount a read-only tmpfs: {r.stderr.strip()}")
    else:
        ro.chmod(0o555)
    return ro


@pytest.fixture(scope="module", autouse=True)
def _unmount(files):
    yield
    ro = files["dir"] / "ro"
    if ro.exists() and os.geteuid() == 0:
        subprocess.run(["umount", str(ro)], capture_output=True)


#: id -> (module, args with {d} = the files directory and {ro} = a read-only dir, exit code,
#:        text the (last) stderr line must contain, argparse's own error)
CLI = {
    # scheduler.run (the main job): the validations that already held
    "run --traffic jam": ("scheduler.run", ["--traffic", "jam", "--out", "{d}/o"], 2, "traffic", False),
    "run --until 25:99": ("scheduler.run", ["--until", "25:99", "--out", "{d}/o"], 2, "--until", False),
    "run --until 7h": ("scheduler.run", ["--until", "7h", "--out", "{d}/o"], 2, "--until", False),
    "run --scenario missing": ("scheduler.run", ["--scenario", "{d}/nope.toml", "--out", "{d}/o"], 2,
                               "--scenario", False),
    "run --scenario unknown key": ("scheduler.run", ["--scenario", "{d}/unknown_key.toml", "--out", "{d}/o"],
                                   2, "busses", False),
    "run --mode fast": ("scheduler.run", ["--mode", "fast"], 2, "--mode", True),
    "run --seed x": ("scheduler.run", ["--seed", "x"], 2, "--seed", True),
    # scheduler.run: issue 14
    "run non-UTF-8 scenario": ("scheduler.run", ["--scenario", "{d}/latin1.toml", "--out", "{d}/o"], 2,
                               "latin1.toml: not a UTF-8 text file", False),
    "run running_time_min 100000": ("scheduler.run", ["--scenario", "{d}/long_run.toml", "--out", "{d}/o"],
                                    2, "running_time_min", False),
    "run --until before first departure": ("scheduler.run", ["--until", "05:00", "--out", "{d}/o"], 2,
                                           "first departure", False),
    "run --seed -1 names the flag": pytest.param(
        "scheduler.run", ["--seed", "-1", "--out", "{d}/o"], 2, "error: --seed: expected an integer >= 0",
        False),
    "run --traffic jam names the flag": pytest.param(
        "scheduler.run", ["--traffic", "jam", "--out", "{d}/o"], 2, "error: --traffic: expected one of",
        False),
    "run --out an existing file": pytest.param(
        "scheduler.run", ["--until", "06:10", "--mode", "static", "--out", "{d}/afile"], 2,
        "--out: ", False),
    "run --out a read-only dir": pytest.param(
        "scheduler.run", ["--until", "06:10", "--mode", "static", "--out", "{ro}/run"], 2,
        "not writable", False),
    "run --out a directory of other files": pytest.param(
        "scheduler.run", ["--until", "06:10", "--mode", "static", "--out", "{d}/foreign"], 2,
        "no .complete marker", False),
    # scenarios.sweep
    "sweep missing file": ("scenarios.sweep", ["{d}/nope.toml"], 2, "cannot read sweep file", False),
    "sweep not TOML": ("scenarios.sweep", ["{d}/not_toml.toml"], 2, "not valid TOML", False),
    "sweep non-UTF-8": ("scenarios.sweep", ["{d}/sweep_latin1.toml"], 2, "not a UTF-8 text file", False),
    "sweep --workers 0": ("scenarios.sweep", ["{d}/ok.toml", "--workers", "0"], 2, "--workers", False),
    "sweep --scheduler no scheme": ("scenarios.sweep", ["{d}/ok.toml", "--scheduler", "host:1"], 2,
                                    "--scheduler", False),
    "sweep name ../../../x": ("scenarios.sweep", ["{d}/traversal.toml"], 2, "plain directory name", False),
    "sweep absolute name": ("scenarios.sweep", ["{d}/absolute.toml"], 2, "'/tmp/x'", False),
    "sweep until before first departure": ("scenarios.sweep", ["{d}/early.toml", "--out", "{d}/so"], 2,
                                           "not after the first departure (06:00)", False),
    "sweep --out a read-only dir": ("scenarios.sweep", ["{d}/ok.toml", "--out", "{ro}/sw"], 2, "not writable", False),
    "sweep --out an existing file": ("scenarios.sweep", ["{d}/ok.toml", "--out", "{d}/afile"], 2,
                                     "afile: exists and is not a directory", False),
    # scenarios.report
    "report missing dir": ("scenarios.report", ["{d}/nope"], 2, "not a directory", False),
    "report no runs": ("scenarios.report", ["{d}/empty_sweep"], 2, "no finished runs", False),
    "report 0-byte sweep.json": ("scenarios.report", ["{d}/zero"], 2, "sweep.json: an empty file", False),
    "report corrupt sweep.json": ("scenarios.report", ["{d}/corrupt"], 2, "sweep.json: not valid JSON", False),
    "report --format pdf": ("scenarios.report", ["{d}/zero", "--format", "pdf"], 2, "--format", True),
    # scenarios.evaluate
    "evaluate --start 25:99": ("scenarios.evaluate", ["--start", "25:99", "--out", "{d}/eo"], 2,
                               "--start: expected HH:MM", False),
    "evaluate --start 7h": ("scenarios.evaluate", ["--start", "7h", "--out", "{d}/eo"], 2, "--start", False),
    "evaluate --levels jam": ("scenarios.evaluate", ["--levels", "jam", "--out", "{d}/eo"], 2, "--levels", False),
    "evaluate --seeds 0": ("scenarios.evaluate", ["--seeds", "0", "--out", "{d}/eo"], 2, "--seeds", False),
    "evaluate --ecp-loss-map dyno": ("scenarios.evaluate", ["--ecp-loss-map", "dyno", "--out", "{d}/eo"], 2,
                                     "--ecp-loss-map: unknown loss map 'dyno'", False),
    "evaluate --window-min 0": ("scenarios.evaluate", ["--window-min", "0", "--out", "{d}/eo"], 2,
                                "--window-min", False),
    "evaluate --ambient-c 99": ("scenarios.evaluate", ["--ambient-c", "99", "--out", "{d}/eo"], 2,
                                "--ambient-c", False),
    "evaluate --network atlantis": ("scenarios.evaluate", ["--network", "atlantis", "--out", "{d}/eo"], 2,
                                    "--network: unknown network 'atlantis'", False),
    "evaluate --out an existing file": ("scenarios.evaluate", ["--out", "{d}/afile"], 2,
                                        "--out: ", False),
    "evaluate --out a read-only dir": ("scenarios.evaluate", ["--out", "{ro}/ev"], 2, "not writable", False),
}


def _cases():
    for name, v in CLI.items():
        if hasattr(v, "marks"):  # a pytest.param already (a NamedTuple, so test this first)
            yield pytest.param(*v.values, marks=v.marks, id=name)
        else:
            yield pytest.param(*v, id=name)


@pytest.mark.parametrize("module, args, code, text, by_argparse", list(_cases()))
def test_cli_bad_input(files, module, args, code, text, by_argparse):
    d = files["dir"]
    ro = _ro_dir(d) if any("{ro}" in a for a in args) else None
    argv = [a.format(d=d, ro=ro) for a in args]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-m", module, *argv], cwd=d, env=env, capture_output=True,
                       text=True, timeout=600)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == code, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    if not by_argparse:
        assert len(lines) == 1, r.stderr
    assert lines and text in lines[-1], r.stderr
    assert not (d / "o").exists() and not (d / "so").exists()  # nothing written for bad input


# ------------------------------------------------------------------ library inputs
def _route():
    return ecp.Route([0.0, 10.0, 20.0, 30.0], [10.0] * 4, [0.0] * 4, [True, False, False, True])


def _online_mass_flags(mass) -> tuple[int, float]:
    o = ecp.OnlineECP(_route(), initial_mass_kg=15000.0)
    est = o.update(0.0, math.nan, math.nan, 0.0, 650.0, 0.0, mass, True)
    return est.flag_bits, est.mass_kg


LIB_RAISES = {
    "remaining_energy_j negative mass": (lambda: ecp.remaining_energy_j(
        ecp.predict_velocity(_route(), 0, 5.0), -15000.0), "mass_kg must be finite and in (0, 100000] kg"),
    "remaining_energy_j NaN mass": (lambda: ecp.remaining_energy_j(
        ecp.predict_velocity(_route(), 0, 5.0), math.nan), "got nan"),
    "segment_energy_j speed 1e6": (lambda: ecp.segment_energy_j(
        np.array([0.0, 10.0]), np.array([1e6, 0.0]), 15000.0, ecp.BusParams()), "speed_mps must be finite"),
    "predict_velocity speed 1e6": (lambda: ecp.predict_velocity(_route(), 0, 1e6), "[0, 60] m/s"),
    "loss map NaN force": (lambda: DEFAULT_LOSS_MAP(np.array([5.0]), np.array([math.nan])), "NaN"),
    "OnlineECP NaN initial mass": (lambda: ecp.OnlineECP(_route(), initial_mass_kg=math.nan),
                                   "OnlineECP.initial_mass_kg"),
    "OnlineECP.remaining NaN mass": (lambda: ecp.OnlineECP(_route()).remaining(0, 5.0, math.nan),
                                     "OnlineECP.remaining: mass_kg"),
    "OnlineECP.remaining speed 1e6": (lambda: ecp.OnlineECP(_route()).remaining(0, 1e6, 15000.0),
                                      "OnlineECP.remaining: speed_mps"),
    "OnlineECP no usable mass": (lambda: ecp.OnlineECP(_route()).update(
        0.0, math.nan, math.nan, 0.0, 650.0, 0.0, -5.0, True), "no usable mass yet"),
}


@pytest.mark.parametrize("case", list(LIB_RAISES))
def test_library_bad_input_raises_one_line(case):
    fn, text = LIB_RAISES[case]
    with pytest.raises(InputError) as exc:
        fn()
    assert text in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("mass", [math.nan, -15000.0, 0.0, 2e5])
def test_online_ecp_flags_bad_ecas_mass_and_holds_the_last(mass):
    flags, used = _online_mass_flags(mass)
    assert flags & ecp.ECPFlag.BAD_MASS and used == 15000.0
    ok_flags, ok_used = _online_mass_flags(14000.0)
    assert not ok_flags & ecp.ECPFlag.BAD_MASS and ok_used == 14000.0


def test_online_ecp_flags_unphysical_speed():
    o = ecp.OnlineECP(_route(), initial_mass_kg=15000.0)
    o.update(0.0, math.nan, math.nan, 3.0, 650.0, 0.0, 15000.0, False)
    est = o.update(1.0, math.nan, math.nan, 1e6, 650.0, 0.0, 15000.0, False)
    assert est.flag_bits & ecp.ECPFlag.BAD_SPEED and est.speed_mps == 3.0


def test_scenario_bounds_and_encoding(files):
    from scenarios.config import load_scenario

    with pytest.raises(InputError, match=r"running_time_min: expected a number in \(0, 300\]"):
        load_scenario(files["dir"] / "long_run.toml")
    with pytest.raises(InputError, match=r"^latin1.toml: not a UTF-8 text file$"):
        load_scenario(files["dir"] / "latin1.toml")


def test_cli_overrides_name_the_flag():
    from scenarios.cli import apply_cli_overrides
    from scenarios.config import default_scenario

    sc = default_scenario()
    with pytest.raises(InputError, match=r"^--seed: expected an integer >= 0, got -1$"):
        apply_cli_overrides(sc, {"--seed": -1})
    with pytest.raises(InputError, match=r"^--traffic: expected one of none, light, medium, heavy, congested, got 'jam'$"):
        apply_cli_overrides(sc, {"--seed": 3, "--traffic": "jam"})
    with pytest.raises(InputError, match=r"^--buses: expected an integer >= 1, got 0$"):
        apply_cli_overrides(sc, {"--buses": 0})
    got = apply_cli_overrides(sc, {"--seed": 4, "--traffic": "heavy", "--buses": None})
    assert (got.meta.seed, got.meta.traffic, got.fleet.buses) == (4, "heavy", sc.fleet.buses)


def test_gtfs_without_any_calendar(tmp_path):
    from sumo_nets.gtfs import read_gtfs

    path = tmp_path / "feed.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("stops.txt", "stop_id,stop_name,stop_lat,stop_lon\nA,a,52.4,13.5\nB,b,52.41,13.51\n")
        z.writestr("routes.txt", "route_id,route_short_name,route_type\nR,1,3\n")
        z.writestr("trips.txt", "route_id,service_id,trip_id\nR,WK,T1\n")
        z.writestr("stop_times.txt", "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n"
                                     "T1,08:00:00,08:00:00,A,1\nT1,08:05:00,08:05:00,B,2\n")
    with pytest.raises(InputError, match=r"feed.zip: neither calendar.txt nor calendar_dates.txt"):
        read_gtfs(path)
