"""The co-simulation on the real Adlershof net with real SUMO: one bus per line, light traffic."""
import numpy as np
import pytest

import ecp
from scenarios.cosim.coupling import SumoError, SumoSession
from scenarios.cosim.engine import Engine, EngineSetup
from sumo_nets.build import build_network

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    built = build_network("adlershof")
    setup = EngineSetup(built, 3, 7, "light", 7 * 3600.0, 7 * 3600.0 + 3000.0,
                        tmp_path_factory.mktemp("engine"))
    with Engine(setup) as eng:
        for k, line in enumerate(("X1", "X2", "X3")):
            eng.start_trip(k, line, f"{line}.a")
        ended = []
        while eng.time_s < setup.end_s and any(eng.on_trip(b) for b in range(3)):
            ended += eng.step()
        routes = {ln: eng.route(ln) for ln in ("X1", "X2", "X3")}
        res = eng.result()
    return res, ended, routes


def test_every_bus_finishes_its_trip_with_a_good_prediction(run):
    res, ended, routes = run
    assert len(ended) == 3
    # a bus SUMO teleported out of a jam did not drive its whole route: flagged, no WAPE
    jumped = res.trips[res.trips["teleported"]]
    assert (~jumped["finished"]).all() and jumped["wape_percent"].isna().all()
    assert res.teleports >= len(jumped)
    done = res.trips[~res.trips["teleported"]]
    assert len(done) >= 2 and done["finished"].all()
    for row in done.itertuples():
        assert row.distance_km == pytest.approx(routes[row.line_id].length_m / 1000)
        # the ECP measures the traction inverter's U I: equal to the plant's truth to noise
        assert row.energy_consumed_kwh == pytest.approx(row.energy_traction_true_kwh, rel=0.05)
        assert 0.3 < row.energy_per_km_kwh < 1.5  # plausible traction energy of a 12 m BEB
        assert 0.0 <= row.wape_percent < 25.0  # the paper mode in city traffic: a few %
        assert row.duration_s > row.predicted_duration_at_start_s  # stops and lights add time


def test_trip_energy_prediction_ends_at_the_measured_energy(run):
    res, _, _ = run
    for tid, smp in res.samples.items():
        assert smp["energy_trip_j"][-1] == pytest.approx(smp["energy_consumed_j"][-1], rel=1e-9)
        assert np.all(np.diff(smp["distance_m"]) >= -1e-6)  # the odometer never runs back


def test_trace_is_tidy_and_in_si_units(run):
    res, _, _ = run
    tr = res.trace
    for col in ("time_s", "speed_mps", "accel_mps2", "distance_true_m", "energy_trip_j", "soc"):
        assert col in tr.columns and tr[col].notna().all()
    assert tr["speed_mps"].max() < 60 / 3.6 + 1  # buses keep to the limits (50 km/h streets)
    assert (tr["soc"] <= 1).all() and (tr["soc"] >= 0).all()
    # the ECP's matched distance follows the odometer (GPS noise, route vs lane geometry)
    err = np.abs(tr["distance_ecp_m"] - tr["distance_true_m"])
    assert np.median(err) < 15.0


def test_passengers_set_the_dwell(run):
    res, _, _ = run
    assert len(res.stops) > 30 and (res.stops["dwell_s"] >= 7.0).all()


def test_sumo_errors_are_one_line(tmp_path):
    bad = tmp_path / "broken.net.xml"
    bad.write_text("<net><edge id='a'")
    with pytest.raises(SumoError, match="broken.net.xml"):
        SumoSession(bad, [], [], step_length_s=1.0, begin_s=0, end_s=10, seed=1)
    with pytest.raises(SumoError, match="not found"):
        SumoSession(tmp_path / "missing.net.xml", [], [], step_length_s=1.0, begin_s=0, end_s=10, seed=1)


def test_probe_is_skipped_only_for_the_same_contents(tmp_path, adlershof):
    """The subprocess probe runs once per input contents: the same files at another path
    are not probed again, a file changed in place is (and a broken one is still caught)."""
    import shutil

    from scenarios.cosim.coupling import _CHECKED, _check_inputs, _inputs_digest, sumo_binary

    a, b = tmp_path / "a.net.xml", tmp_path / "b.net.xml"
    shutil.copy(adlershof.net_file, a)
    shutil.copy(adlershof.net_file, b)
    args = lambda f: [str(sumo_binary()), "-n", str(f), "--begin", "0.0", "--end", "0.0",  # noqa: E731
                      "--log", str(tmp_path / f"{f.stem}.log")]
    assert _inputs_digest(args(a)) == _inputs_digest(args(b))
    _check_inputs(args(a), 0.0)
    assert _inputs_digest(args(a)) in _CHECKED
    a.write_text("<net><edge id='a'")
    assert _inputs_digest(args(a)) != _inputs_digest(args(b))
    with pytest.raises(SumoError, match="a.net.xml"):
        _check_inputs(args(a), 0.0)


def test_sumo_bus_drives_like_published_bus_driving(run):
    """SUMO's bus (the driver the testbed chooses) against the SORT test cycles' accelerations
    and a standing-passenger comfort level (scenarios/plant/data/published_driving.csv):
    accelerating like SORT in each speed band (within 0.4 m/s2 of its band value), braking near
    SORT's 0.8 m/s2 at the median but above it in most braking seconds (what the `driver`
    ablation switches off), and rarely beyond 0.15 g."""
    from importlib import resources

    import pandas as pd

    pub = pd.read_csv(resources.files("scenarios.plant") / "data" / "published_driving.csv").set_index("source_id")
    tr = run[0].trace  # 1 s samples of the three buses while driving
    v_kmh, a = tr["speed_mps"].to_numpy() * 3.6, tr["accel_mps2"].to_numpy()
    # the speed bands the README's medians were measured in
    for sid, (lo, hi) in {"sort_accel_20": (0, 20), "sort_accel_30": (20, 30), "sort_accel_40": (30, 40)}.items():
        row = pub.loc[sid]
        assert row["speed_to_kmh"] == hi
        band = (a > 0.1) & (v_kmh >= lo) & (v_kmh < hi)
        assert band.sum() > 100
        assert abs(np.median(a[band]) - row["value"]) < 0.4, sid
    braking = -a[a < -0.1]
    assert abs(np.median(braking) - pub.loc["sort_decel", "value"]) < 0.3
    assert (braking > pub.loc["sort_decel", "value"]).mean() > 0.5
    assert (braking > pub.loc["trrl_standing_015g", "value"]).mean() < 0.05

