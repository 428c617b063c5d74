"""GTFS reader: hand-written feeds with known counts, error messages, the real HSL feed."""

from __future__ import annotations

import csv
import io
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecp.errors import InputError
from sumo_nets.gtfs import parse_gtfs_time_s, read_gtfs
from sumo_nets.shared_data import shared_data_dir

REPO = Path(__file__).resolve().parents[2]

STOPS = "stop_id,stop_name,stop_lat,stop_lon\nA,Alpha,60.17,24.94\nB,Beta,60.18,24.95\nC,Gamma,60.19,24.96\n"
ROUTES = "route_id,route_short_name,route_type\nR1,1,3\nR2,2,3\n"
TRIPS = ("route_id,service_id,trip_id,direction_id\n"
         "R1,WK,T1,0\nR1,WK,T2,1\nR2,WK,LATE,0\n")
STOP_TIMES = (
    "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n"
    "T1,08:00:00,08:00:00,A,1\nT1,08:05:00,08:06:00,B,2\nT1,08:10:00,08:10:00,C,3\n"
    "T2,09:00:00,09:00:00,C,1\nT2,09:07:00,09:07:00,A,2\n"
    # Past midnight: GTFS times go beyond 24:00 on the same service day.
    "LATE,25:10:00,25:10:00,A,1\nLATE,25:20:30,25:20:30,B,2\n"
)
# T1: 06:00-07:00 every 600 s -> 6 trips; 07:00-07:30 every 900 s -> 2 trips. T2 is plain.
FREQ = ("trip_id,start_time,end_time,headway_secs,exact_times\n"
        "T1,06:00:00,07:00:00,600,1\nT1,07:00:00,07:30:00,900,1\n")
CAL = ("service_id,monday,tuesday,wednesday,thursday,friday,saturday,sunday,start_date,end_date\n"
       "WK,1,1,1,1,1,0,0,20220101,20221231\n")


def _feed(tmp_path: Path, drop: str | None = None, replace: dict[str, str] | None = None) -> Path:
    files = {"stops.txt": STOPS, "routes.txt": ROUTES, "trips.txt": TRIPS,
             "stop_times.txt": STOP_TIMES, "frequencies.txt": FREQ, "calendar.txt": CAL}
    files.update(replace or {})
    path = tmp_path / "feed.zip"
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            if name != drop:
                z.writestr(name, text)
    return path


def test_frequency_expansion_known_counts(tmp_path):
    feed = read_gtfs(_feed(tmp_path))
    trips = feed.trips.set_index("trip_id")
    t1 = trips[trips["template_trip_id"] == "T1"]
    assert len(t1) == 8 and t1["from_frequency"].all()
    expected = [6 * 3600 + k * 600 for k in range(6)] + [7 * 3600, 7 * 3600 + 900]
    assert sorted(t1["departure_time_s"]) == expected
    assert "T1" not in trips.index  # the template itself is not a trip
    # The template's 10 min run time is kept.
    assert np.allclose(t1["arrival_time_s"] - t1["departure_time_s"], 600.0)
    assert (t1["first_stop_id"] == "A").all() and (t1["last_stop_id"] == "C").all()
    assert (t1["n_stops"] == 3).all() and (t1["route_short_name"] == "1").all()
    assert len(feed.trips) == 8 + 2
    late = trips.loc["LATE"]
    assert late["departure_time_s"] == 25 * 3600 + 600 and late["arrival_time_s"] == 25 * 3600 + 20 * 60 + 30
    assert late["direction_id"] == 0 and not late["from_frequency"]
    seq = feed.stop_sequences[feed.stop_sequences["trip_id"] == "T1#21600"]
    assert list(seq["stop_id"]) == ["A", "B", "C"]
    assert list(seq["departure_time_s"]) == [21600.0, 21960.0, 22200.0]
    assert np.allclose(seq["stop_lon_deg"], [24.94, 24.95, 24.96])
    assert list(feed.calendar["service_id"]) == ["WK"]
    assert feed.calendar_dates.empty


@pytest.mark.parametrize("missing", ["stops.txt", "routes.txt", "trips.txt", "stop_times.txt"])
def test_missing_required_file(tmp_path, missing):
    with pytest.raises(InputError, match=f"feed.zip: GTFS feed lacks required file {missing}"):
        read_gtfs(_feed(tmp_path, drop=missing))


def test_missing_required_field(tmp_path):
    bad = STOP_TIMES.replace(",departure_time", "", 1)
    with pytest.raises(InputError, match="stop_times.txt lacks required field departure_time"):
        read_gtfs(_feed(tmp_path, replace={"stop_times.txt": bad}))
    with pytest.raises(InputError, match="stops.txt lacks required field stop_lat"):
        read_gtfs(_feed(tmp_path, replace={"stops.txt": STOPS.replace("stop_lat", "lat")}))


def test_bad_values(tmp_path):
    with pytest.raises(InputError, match=r"stop_times.txt arrival_time: invalid GTFS time '8h00'"):
        read_gtfs(_feed(tmp_path, replace={"stop_times.txt": STOP_TIMES.replace("08:00:00,08:00", "8h00,08:00", 1)}))
    with pytest.raises(InputError, match="headway_secs must be > 0"):
        read_gtfs(_feed(tmp_path, replace={"frequencies.txt": FREQ.replace(",600,", ",0,")}))
    with pytest.raises(InputError, match="stop_id 'Z' not in stops.txt"):
        read_gtfs(_feed(tmp_path, replace={"stop_times.txt": STOP_TIMES.replace(",C,3", ",Z,3")}))
    with pytest.raises(InputError, match="file not found"):
        read_gtfs(tmp_path / "none.zip")
    (tmp_path / "x.zip").write_text("no zip")
    with pytest.raises(InputError, match="not a zip file"):
        read_gtfs(tmp_path / "x.zip")


def test_time_parser_exact():
    got = parse_gtfs_time_s(pd.Series(["0:00:00", "07:05:09", "24:00:01", "", "27:59:59"]), where="t")
    assert got[0] == 0 and got[1] == 7 * 3600 + 309 and got[2] == 86401
    assert math.isnan(got[3]) and got[4] == 27 * 3600 + 59 * 60 + 59


def _hms(s: int) -> str:
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}"


@settings(max_examples=30, deadline=None)
@given(start=st.integers(0, 30 * 3600), dur=st.integers(1, 4 * 3600), headway=st.integers(60, 3600))
def test_expansion_count_property(tmp_path_factory, start, dur, headway):
    """Departures are start + k*h for every k with a departure strictly before end."""
    freq = f"trip_id,start_time,end_time,headway_secs\nT1,{_hms(start)},{_hms(start + dur)},{headway}\n"
    feed = read_gtfs(_feed(tmp_path_factory.mktemp("p"), replace={"frequencies.txt": freq}))
    deps = np.sort(feed.trips.loc[feed.trips["template_trip_id"] == "T1", "departure_time_s"].to_numpy())
    assert len(deps) == math.ceil(dur / headway)
    assert deps[0] == start and deps[-1] < start + dur
    assert np.all(np.diff(deps) == headway)


@pytest.mark.shared_data
def test_hsl_feed(tmp_path):
    shared = shared_data_dir()
    zip_path = None if shared is None else shared / "hsl" / "hsl_gtfs_2022-02.zip"
    if zip_path is None or not zip_path.is_file():
        pytest.skip("needs <repo>/../shared/data/hsl/hsl_gtfs_2022-02.zip (real HSL GTFS); absent here")
    feed = read_gtfs(zip_path)
    # Expected count computed independently with the csv module.
    with zipfile.ZipFile(zip_path) as z:
        trips = list(csv.DictReader(io.TextIOWrapper(z.open("trips.txt"), "utf-8-sig")))
        freq = list(csv.DictReader(io.TextIOWrapper(z.open("frequencies.txt"), "utf-8-sig")))
    def sec(t):
        h, m, s = map(int, t.split(":"))
        return h * 3600 + m * 60 + s
    templates = {f["trip_id"] for f in freq}
    starts = {(f["trip_id"], sec(f["start_time"]) + k * int(f["headway_secs"]))
              for f in freq
              for k in range(math.ceil((sec(f["end_time"]) - sec(f["start_time"])) / int(f["headway_secs"])))}
    expected = sum(t["trip_id"] not in templates for t in trips) + len(starts)
    assert len(feed.trips) == expected
    assert feed.trips["from_frequency"].sum() == len(starts) > 1000
    assert feed.trips["trip_id"].is_unique
    assert (feed.trips["arrival_time_s"] >= feed.trips["departure_time_s"]).all()
    assert feed.trips["departure_time_s"].max() > 24 * 3600  # night services after midnight
    assert len(feed.stops) == 1388 and feed.routes.shape[0] == 200
    assert feed.stop_sequences["stop_lat_deg"].between(59.5, 61.0).all()
    counts = feed.stop_sequences.groupby("trip_id").size()
    assert (counts.loc[feed.trips["trip_id"]].to_numpy() == feed.trips["n_stops"].to_numpy()).all()


def test_cli_gtfs(tmp_path):
    feed = _feed(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "sumo_nets.import_cli", "gtfs", str(feed), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO, check=False)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(out / "trips.csv")
    assert len(table) == 10 and "departure_time_s" in table.columns
    assert pd.read_parquet(out / "trips.parquet").shape == table.shape
    (tmp_path / "b").mkdir()
    bad = _feed(tmp_path / "b", drop="stops.txt")
    proc = subprocess.run([sys.executable, "-m", "sumo_nets.import_cli", "gtfs", str(bad), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO, check=False)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "stops.txt" in proc.stderr
