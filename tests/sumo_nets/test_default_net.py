"""Built-in Adlershof network: deterministic cached build, CLI, error handling."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ecp.errors import InputError
from sumo_nets.build import build_network, known_networks, network_spec
from sumo_nets.lines import load_lines

REPO = Path(__file__).resolve().parents[2]
FILES = ("net.net.xml", "stops.add.xml", "lines.rou.xml", "lines.json", "manifest.json")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return build_network("adlershof", tmp_path_factory.mktemp("cache"))


def test_two_builds_give_identical_files(built, tmp_path):
    other = build_network("adlershof", tmp_path)
    assert other.directory != built.directory and not other.from_cache
    assert other.directory.name == built.directory.name  # same inputs -> same hash
    for name in FILES:
        assert (other.directory / name).read_bytes() == (built.directory / name).read_bytes(), name


def test_second_call_reuses_cache(built):
    mtimes = {n: (built.directory / n).stat().st_mtime_ns for n in FILES}
    again = build_network("adlershof", built.directory.parents[2])
    assert again.from_cache and again.directory == built.directory
    assert {n: (again.directory / n).stat().st_mtime_ns for n in FILES} == mtimes
    assert again.lines == built.lines


def test_cache_root_from_env(monkeypatch, tmp_path):
    monkeypatch.setenv("EBUS_CACHE", str(tmp_path))
    b = build_network("adlershof")
    assert b.directory.is_relative_to(tmp_path / "nets" / "adlershof")


def test_outputs_and_projection(built):
    assert built.net_file.stat().st_size > 1_000_000
    stops_xml = built.stops_file.read_text(encoding="utf-8")
    assert 'lines=""' not in stops_xml and stops_xml.count("<busStop") >= 20
    assert built.proj_parameter.startswith("+proj=utm +zone=33")
    assert built.net_offset_m == (-398790.46, -5809246.45)
    lon0, lat0, lon1, lat1 = built.orig_boundary_deg
    assert 13.4 < lon0 < lon1 < 13.6 and 52.4 < lat0 < lat1 < 52.5
    assert load_lines(built) == built.lines and len(built.lines) >= 3


def test_unknown_network_or_line_is_input_error(built):
    with pytest.raises(InputError, match=r"unknown network 'nope' \(known: adlershof"):
        build_network("nope")
    with pytest.raises(InputError, match=r"unknown network 'nope'"):
        network_spec("nope")
    with pytest.raises(InputError, match=r"unknown line 'Z9' \(known: X1, X2, X3\)"):
        built.line("Z9")


def test_cli_unknown_name_exits_2_with_one_line():
    r = subprocess.run([sys.executable, "-m", "sumo_nets", "build", "nope"], cwd=REPO,
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "known: adlershof" in r.stderr


def test_cli_build_and_list(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sumo_nets", "build", "adlershof", "--cache", str(tmp_path)],
                       cwd=REPO, capture_output=True, text=True, check=True)
    assert "built" in r.stdout and " km" in r.stdout
    r2 = subprocess.run([sys.executable, "-m", "sumo_nets", "build", "adlershof", "--cache", str(tmp_path)],
                        cwd=REPO, capture_output=True, text=True, check=True)
    assert "reused" in r2.stdout
    r3 = subprocess.run([sys.executable, "-m", "sumo_nets", "list"], cwd=REPO, capture_output=True,
                        text=True, check=True)
    assert known_networks()[0] == "adlershof"  # monaco follows where ../shared/data is present
    for lid in ("X1", "X2", "X3"):
        assert f"  {lid}:" in r3.stdout
