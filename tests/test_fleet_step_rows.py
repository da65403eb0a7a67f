"""The simulator's readings for the lockstep are the in-process run's, row for row, in its order."""

import json
import math

from fleetplan.fleet.lockstep import decode_act, encode_act, rows_of


def _world(tmp_path):
    from fleetplan.dryrun import sim_config_for
    from fleetplan.plan import read_plan
    from sim_stub.config import load_sim_config
    from sim_stub.world import World
    from tests.fleet_fixtures import plan_small

    plan = read_plan(plan_small(tmp_path))
    return World.from_plan(plan, sim_config_for(plan, load_sim_config(None, {})), 0)


def test_step_rows_are_what_the_in_process_agents_read_in_the_same_order(tmp_path):
    """rows_of(World._take) gives exactly readings_from's rows (streams, values, column order,
    arrival order), tick after tick, for every vehicle."""
    from sim_stub.world import readings_from

    world = _world(tmp_path)
    n_rows = 0
    streams = set()
    for _ in range(240):                      # a minute of sim time
        world.step(0.25)
        for i in range(len(world.names)):
            taken = world._take(i)
            want = [[r.stream, r.row] for r in readings_from(taken)]
            got = rows_of(taken)
            assert got == want
            assert [list(row) for _, row in got] == [list(row) for _, row in want]
            n_rows += len(got)
            streams |= {s for s, _ in got}
    assert n_rows > 1000 and {"imu", "compass", "depth"} <= streams


def test_rows_of_two_streams_interleave_by_arrival_time_stably():
    taken = [("a", ("t", "x"), [[1.0, 3.0], [10, 30]]),
             ("b", ("t", "t_received", "y"), [[0.5, 2.5], [2.0, 3.0], [20, 40]])]
    assert rows_of(taken) == [["a", {"t": 1.0, "x": 10}], ["b", {"t": 0.5, "t_received": 2.0, "y": 20}],
                              ["a", {"t": 3.0, "x": 30}], ["b", {"t": 2.5, "t_received": 3.0, "y": 40}]]


def test_an_act_encodes_as_json_reads_and_a_non_finite_value_still_crosses():
    act = {"schema": "fleetplan.act/1", "vehicle": "auv1", "t": 1.25, "rpm": 1200.5, "rudder_rad": -0.1,
           "elevator_rad": 0.0, "done": False, "tick": 7, "report": {"t": 1.0, "north": 3.0}}
    assert json.loads(encode_act(act)) == act
    assert decode_act(encode_act(act)) == act
    dying = dict(act, final={"nav": {"north_m": [float("nan"), 1.0]}})
    got = decode_act(encode_act(dying))
    assert math.isnan(got["final"]["nav"]["north_m"][0]) and got["final"]["nav"]["north_m"][1] == 1.0
