"""Which predictions the evaluation scores an interval for, and the columns they go to (no
SUMO: the table of evaluated predictions only)."""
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
