"""The engine's one compiled ECP call for all buses equals each bus's own update, bit for bit,
in real SUMO (issue 15: results of the batched path equal the unbatched on the same seed)."""
import numpy as np
import pandas as pd
import pytest

from scenarios.cosim import engine
from scenarios.cosim.engine import Engine, EngineSetup

pytestmark = pytest.mark.sumo


def _day(built, work, batched: bool):
    """Four buses, medium traffic: three trips start at once, a fourth bus later, and the
    first bus to arrive takes another trip, so that slots are freed and taken again."""
    engine.BATCHED_ECP = batched
    try:
        setup = EngineSetup(built, 4, 3, "medium", 7 * 3600.0, 7 * 3600.0 + 1500.0, work)
        with Engine(setup) as eng:
            for k, line in enumerate(("X1", "X2", "X3")):
                eng.start_trip(k, line, f"{line}.a")
            ended, slots, again = [], [], False
            while eng.time_s < setup.end_s:
                if eng.time_s == setup.begin_s + 120.0:
                    eng.start_trip(3, "X2", "X2.b")
                done = eng.step()
                ended += done
                if done and not again:
                    eng.start_trip(int(done[0]["bus_id"][-1]), "X1", "X1.again")
                    again = True
                slots.append(eng._slot.copy())
            return eng.result(), ended, np.array(slots)
    finally:
        engine.BATCHED_ECP = True


def test_the_fleet_call_gives_the_bits_of_each_bus_updating_on_its_own(adlershof, tmp_path):
    fleet, ended_f, slots = _day(adlershof, tmp_path / "fleet", True)
    alone, ended_a, no_slots = _day(adlershof, tmp_path / "alone", False)
    assert (no_slots == -1).all()
    assert (slots >= 0).any(axis=0).all()  # every bus was stepped by the fleet at some point
    assert len(ended_f) >= 2 and [r["trip_id"] for r in ended_f] == [r["trip_id"] for r in ended_a]
    pd.testing.assert_frame_equal(fleet.trace, alone.trace, check_exact=True)
    pd.testing.assert_frame_equal(fleet.trips, alone.trips, check_exact=True)
    assert fleet.samples.keys() == alone.samples.keys()
    for tid, smp in fleet.samples.items():
        for col, values in smp.items():
            np.testing.assert_array_equal(values, alone.samples[tid][col], err_msg=f"{tid} {col}")
    assert len(fleet.trace) > 1000 and fleet.trace["ecp_flag_bits"].notna().all()
