"""The battery-basis prediction reads the auxiliary power measured so far, not the trip's mean
(which is known only at its end); the truth stays the trip's own energy. Hand-checkable: a
900 s trip whose auxiliaries draw 8 kW for its first half and 10 kW for its second."""
import numpy as np
import pandas as pd
import pytest

from ecp.errors import InputError
from ecp.prediction import PAPER, TripSeries, calibration_rows

N, DT = 10, 100.0          # samples 0..9 at t = 0, 100, ..., 900 s
E_TRIP = 20e6              # the ECP's traction E_trip, the same at every sample [J]
TRACTION_W = 50e3
AUX_W = np.where(np.arange(N) < N // 2, 8e3, 10e3)  # 8 kW, then 10 kW from sample 5


def _trace() -> pd.DataFrame:
    t = DT * np.arange(N)
    left = t[-1] - t
    d = 5.0 * t
    return pd.DataFrame(dict(
        trip_id="T1", line_id="L", time_s=25200.0 + t, speed_mps=5.0, distance_true_m=d,
        distance_ecp_m=d, mass_ecp_kg=15000.0, energy_consumed_j=E_TRIP * t / t[-1],
        energy_trip_j=E_TRIP, time_remaining_s=left, hv_power_true_w=TRACTION_W + AUX_W,
        traction_power_true_w=TRACTION_W))


def test_the_aux_power_so_far_is_the_running_mean_of_the_measured_power():
    rec = TripSeries.from_trace(_trace())
    assert rec.aux_power_w == pytest.approx(9e3)  # the trip's mean: the truth's
    so_far = rec.aux_power_so_far_w
    assert so_far[:5] == pytest.approx([8e3] * 5)  # sample 0: the first sample's value
    assert so_far[5] == pytest.approx((5 * 8e3 + 10e3) / 6)
    assert so_far[-1] == pytest.approx(9e3)  # at the end: the trip's mean


def test_the_battery_prediction_uses_8_kw_at_departure_and_the_mean_at_the_end():
    """At departure 20 MJ + 8 kW x 900 s = 27.2 MJ; at the end 20 MJ + 9 kW x 900 s = 28.1 MJ,
    the trip's battery energy (the truth: 20 MJ + 9 kW x 900 s)."""
    rec = TripSeries.from_trace(_trace())
    traction, battery = calibration_rows(rec, None, PAPER, length_m=4500.0)
    assert traction[1] == pytest.approx([E_TRIP] * N)
    assert battery[1][0] == pytest.approx(27.2e6)
    assert battery[1][-1] == pytest.approx(28.1e6)
    assert battery[2] == rec.final_battery_j == pytest.approx(28.1e6)


def test_a_trip_without_per_sample_power_takes_its_one_value_everywhere():
    """What the on-line dispatcher builds (:meth:`TripSeries.from_samples`): one aux power."""
    g = _trace()
    s = dict(time_s=g["time_s"].to_numpy(), distance_ecp_m=g["distance_ecp_m"].to_numpy(),
             speed_mps=g["speed_mps"].to_numpy(), mass_kg=g["mass_ecp_kg"].to_numpy(),
             energy_consumed_j=g["energy_consumed_j"].to_numpy(),
             energy_trip_j=g["energy_trip_j"].to_numpy(),
             time_remaining_s=g["time_remaining_s"].to_numpy())
    rec = TripSeries.from_samples("L", s, 7e3)
    assert rec.aux_power_so_far_w == pytest.approx([7e3] * N)
    with pytest.raises(InputError, match="aux_power_so_far_w"):
        TripSeries("L", rec.time_s, rec.distance_m, rec.speed_mps, rec.mass_kg,
                   rec.energy_consumed_j, rec.energy_trip_j, rec.time_remaining_s, 7e3,
                   aux_power_so_far_w=np.full(N - 1, 7e3))
