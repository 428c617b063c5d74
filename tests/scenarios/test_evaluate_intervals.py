"""Which predictions the evaluation scores an interval for, and the columns they go to (no
SUMO: the table of evaluated predictions, and one hand-made trip scored)."""
import pytest

from ecp.prediction import CALIBRATED, CALIBRATED_PACED, INTERVAL_MODES
from scenarios.evaluate import EVALUATED, INTERVAL_PREFIXES


def test_the_live_variants_carry_their_modes_interval_under_their_own_names():
    by_name = {ev.name: ev for ev in EVALUATED}
    assert by_name["calibrated"].interval_prefix("traction") == ""  # the headline columns
    assert by_name["calibrated"].interval_prefix("battery") == "battery_"
    paced = by_name["calibrated_paced"]
    assert paced.interval and paced.prediction_mode is CALIBRATED_PACED
    assert paced.interval_prefix("battery") == "battery_calibrated_paced_"
    for name, mode in (("calibrated_live", CALIBRATED), ("calibrated_paced_live", CALIBRATED_PACED)):
        live = by_name[name]
        # the mode's interval (calibrated without the live delay, as on-line), own columns
        assert live.live and live.interval and live.prediction_mode is mode
        assert live.interval_prefix("battery") == f"battery_{name}_"
    assert len(set(INTERVAL_PREFIXES)) == len(INTERVAL_PREFIXES)
    assert all(m in [ev.prediction_mode for ev in EVALUATED if ev.interval] for m in INTERVAL_MODES)


def test_the_scorer_gives_the_battery_prediction_the_aux_power_measured_so_far():
    """The 8 kW -> 10 kW trip of tests/ecp/test_aux_so_far.py scored by the paper mode: at
    departure 20 MJ + 8 kW x 900 s = 27.2 MJ against the trip's 28.1 MJ (9 kW mean)."""
    from ecp.prediction import Models, TripSeries
    from ecp.synthetic import paper_like_route
    from scenarios.evaluate import _Columns, _TripScore
    from tests.ecp.test_aux_so_far import _trace

    rec = TripSeries.from_trace(_trace())
    paper = next(ev for ev in EVALUATED if ev.name == "paper")
    cols = _Columns(1)
    score = _TripScore(cols, 0, rec, paper_like_route(), rec.distance_m, Models({}))
    score.add(paper, *paper.prediction_mode.predict(None, rec.samples()))
    assert cols.cols["pe_start_battery_paper_percent"][0] == pytest.approx(100 * 0.9 / 28.1)
