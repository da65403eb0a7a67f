"""A `fleetplan.step/2` carries the world's column blocks to the agent exactly, in the in-process run's form."""

import pytest

from fleetplan.bus import messages
from fleetplan.fleet.lockstep import blocks_of_rows, decode_step, encode_steps, rows_of, step_message


def _world(tmp_path):
    from fleetplan.dryrun import sim_config_for
    from fleetplan.plan import read_plan
    from sim_stub.config import load_sim_config
    from sim_stub.world import World
    from tests.fleet_fixtures import plan_small

    plan = read_plan(plan_small(tmp_path))
    return World.from_plan(plan, sim_config_for(plan, load_sim_config(None, {})), 0)


def _as_lists(taken):
    return [[stream, list(names), [list(c) for c in cols]] for stream, names, cols in taken]


def test_every_vehicles_columns_arrive_value_for_value_and_read_as_the_in_process_rows(tmp_path):
    """World._take's blocks, through step_message, encode_steps and decode_step, are the same
    blocks (JSON's lists for tuples; every float the same double); the rows read from them are
    readings_from's, in its order, tick after tick."""
    from sim_stub.world import readings_from

    world = _world(tmp_path)
    n_rows = 0
    for k in range(240):                      # a minute of sim time
        world.step(0.25)
        taken = {n: world._take(i) for i, n in enumerate(world.names)}
        steps = {n: step_message(n, world.t, cols, [], want_report=False, link=True, die=False)
                 for n, cols in taken.items()}
        payload = encode_steps(world.t, k, steps)
        for n, cols in taken.items():
            tick, msg = decode_step(payload, n)
            assert tick == k and msg["schema"] == "fleetplan.step/2" and msg["t"] == world.t
            assert msg["columns"] == _as_lists(cols)
            got = [[r.stream, r.row] for r in readings_from(msg["columns"])]
            assert got == [[r.stream, r.row] for r in readings_from(cols)]
            n_rows += len(got)
    assert n_rows > 1000


@pytest.mark.parametrize("block", [
    ["imu", ["t", "wz"], [[1.0, 2.0], [0.1]]],           # ragged columns
    ["imu", ["t", "wz"], [[1.0]]],                        # a name without its column
    ["imu", ["wz"], [[0.1]]],                             # no time to order it by
    ["imu", ["t", 3], [[1.0], [0.1]]],                    # a name that is no name
    ["imu", ["t"]],                                       # not [stream, names, columns]
    "imu",
])
def test_a_malformed_column_block_is_a_bad_message(block):
    step = step_message("auv1", 1.0, [block], [], want_report=False, link=True, die=False)
    with pytest.raises(messages.BadMessage):
        decode_step(encode_steps(1.0, 1, {"auv1": step}), "auv1")


def test_a_step1_rows_read_as_blocks_give_the_same_rows_in_the_same_order():
    taken = [("a", ("t", "x"), [[1.0, 3.0], [10, 30]]),
             ("b", ("t", "t_received", "y"), [[0.5, 2.5], [2.0, 3.0], [20, 40]])]
    rows = rows_of(taken)
    assert rows_of(blocks_of_rows(rows)) == rows


def test_the_queue_driver_hands_the_step_columns_over_once():
    from fleetplan.fleet.agent_node import QueueDriver

    taken = [["a", ["t", "x"], [[1.0, 3.0], [10, 30]]], ["b", ["t", "y"], [[2.0], [20]]]]
    d = QueueDriver("auv1")
    d.pending = taken
    assert d.take() == taken and d.take() == []
    d.pending = taken
    assert [[r.stream, r.row] for r in d.read()] == rows_of(taken) and d.read() == []
