"""A bus taken off the road before SUMO inserted it (a stranded bus still waiting for a free
lane) must not break the next step (libsumo keeps the subscription of a vehicle removed while
pending: "Vehicle ... is not known")."""
from scenarios.cosim.coupling import SumoSession, write_bus_vtype


def test_removing_a_pending_or_driving_bus_leaves_the_session_stepping(adlershof, tmp_path):
    vtype = write_bus_vtype(tmp_path / "ebus.rou.xml")
    line = adlershof.lines[0]
    with SumoSession(adlershof.net_file, [adlershof.stops_file], [vtype, adlershof.routes_file],
                     step_length_s=1.0, begin_s=0.0, end_s=600.0, seed=1, log_file=tmp_path / "log") as s:
        for case, steps_before in (("pending", 0), ("driving", 5)):
            vid = f"bus.{case}"
            s.add_bus(vid, f"line_{line.line_id}", depart_pos_m=line.depart_pos_m,
                      arrival_pos_m=line.arrival_pos_m)
            for _ in range(steps_before):
                s.step()
            s.remove_bus(vid)
            for _ in range(3):
                states, _ = s.step()
                assert vid not in states.vehicle_ids


def test_buses_waiting_to_be_inserted_are_read_from_their_first_step_on(adlershof, tmp_path):
    # six buses added at once to one line's first lane: SUMO lets them in one by one. A bus is
    # subscribed only once SUMO inserts it (a subscription costs SUMO every step, inserted or
    # not); each must still be read from the step SUMO inserts it, standing at its start
    vtype = write_bus_vtype(tmp_path / "ebus.rou.xml")
    line = adlershof.lines[0]
    with SumoSession(adlershof.net_file, [adlershof.stops_file], [vtype, adlershof.routes_file],
                     step_length_s=1.0, begin_s=0.0, end_s=900.0, seed=1, log_file=tmp_path / "log") as s:
        ids = [f"bus.{k}" for k in range(6)]
        for vid in ids:
            s.add_bus(vid, f"line_{line.line_id}", depart_pos_m=line.depart_pos_m,
                      arrival_pos_m=line.arrival_pos_m)
        first: dict = {}
        for step in range(300):
            states, _ = s.step()
            for k, vid in enumerate(states.vehicle_ids):
                if vid not in first:
                    first[vid] = (step, float(states.speed_mps[k]), float(states.odometer_m[k]))
            if len(first) == len(ids):
                break
        assert set(first) == set(ids) and len({f[0] for f in first.values()}) > 1  # let in one by one
        for step, speed, odometer in first.values():  # read at insertion: not yet moved
            assert speed == 0.0 and odometer == 0.0
