"""The filter fed column blocks (`OnboardFilter.process_columns`, the simulator's route) ends
bit for bit where it ends fed one SensorReading at a time (`process`, every other route)."""

import math

import pytest

pytest.importorskip("sim_stub.world")

from fleetplan.agent.agent import Agent, AgentConfig  # noqa: E402
from fleetplan.nav.onboard import OnboardConfig, OnboardFilter  # noqa: E402
from fleetplan.vehicle_io import Actuators, arrival_order  # noqa: E402
from sim_stub.config import load_sim_config  # noqa: E402
from sim_stub.world import World, readings_from  # noqa: E402


def _same(a: OnboardFilter, b: OnboardFilter) -> bool:
    if (a.state is None) != (b.state is None):
        return False
    if a.state is not None and (a.state.t != b.state.t or a.state.x.tobytes() != b.state.x.tobytes()
                                or a.state.P.tobytes() != b.state.P.tobytes()):
        return False
    return (a._dpsi, a._gyro_t, a._gyro_rate, a.fixed, a.stats) == \
        (b._dpsi, b._gyro_t, b._gyro_rate, b.fixed, b.stats)


def test_a_simulated_run_through_the_columns_matches_reading_by_reading_bit_for_bit():
    beacons = [{"id": "A", "north_m": 150.0, "east_m": -50.0, "depth_m": 20.0},
               {"id": "B", "north_m": -100.0, "east_m": 200.0, "depth_m": 18.0},
               {"id": "C", "north_m": 300.0, "east_m": 250.0, "depth_m": 22.0}]
    config = load_sim_config(None, {"ranging": {"interval_s": 2.0, "beacons": beacons}})
    world = World.single(config=config, seed=5, heading_deg=30.0, speed_mps=1.5)
    driver = world.drivers()["auv1"]
    cfg = OnboardConfig(declination_deg=world.declination_deg, sound_speed_mps=world.c_assumed)
    by_columns, by_rows = OnboardFilter(cfg, origin=world.origin), OnboardFilter(cfg, origin=world.origin)
    streams = set()
    for k in range(1200):               # 5 minutes of 0.25 s ticks, turning after the first two
        driver.command(Actuators(rpm=1200.0, rudder_rad=0.05 if k > 480 else 0.0))
        world.step(0.25)
        blocks = world._take(0)
        streams.update(b[0] for b in blocks)
        by_columns.process_columns(blocks)
        for reading in readings_from(blocks):
            by_rows.process(reading)
        assert _same(by_columns, by_rows), f"diverged at t = {world.t}"
    assert {"imu", "compass", "attitude", "depth", "speed", "ranges"} <= streams
    assert by_columns.stats["range_used"] > 0


def _blocks():
    """Two ticks' worth of blocks as the world hands them over: sensors sharing time stamps,
    the gyro between them, a ship report and its transponders arriving late (t_received),
    and a block with a column the filter does not know."""
    imu_t = [10.0, 10.05, 10.1, 10.15, 10.2, 10.25, 10.3]
    return [
        ("compass", ("t", "heading_deg"), [[10.0, 10.25], [31.0, 31.4]]),
        ("attitude", ("t", "roll_deg", "pitch_deg"), [[10.0, 10.25], [1.0, -2.0], [3.0, 2.5]]),
        ("depth", ("t", "depth_m"), [[10.0, 10.25], [4.0, 4.1]]),
        ("speed", ("t", "speed_mps"), [[10.0, 10.25], [1.5, 1.6]]),
        ("imu", ("t", "ax", "ay", "az", "wx", "wy", "wz"),
         [imu_t, *[[0.0] * 7] * 4, [0.001 * i for i in range(7)], [0.01 - 0.002 * i for i in range(7)]]),
        ("ship", ("t", "north_m", "east_m", "heading_deg", "speed_mps", "t_received"),
         [[9.0], [50.0], [60.0], [90.0], [2.0], [10.12]]),
        ("beacons", ("beacon", "t", "north_m", "east_m", "depth_m", "t_received"),
         [["bow", "A"], [9.0, 9.0], [55.0, 0.0], [60.0, 100.0], [2.0, 20.0], [10.12, 10.12]]),
        ("weather", ("t", "wind_mps"), [[10.1], [7.0]]),
    ]


def test_arrival_order_is_a_stable_sort_on_arrival_time():
    blocks = _blocks()
    order, owner, first = arrival_order(blocks)
    keys = [row for _, names, cols in blocks
            for row in cols[names.index("t_received") if "t_received" in names else names.index("t")]]
    assert [keys[k] for k in order] == sorted(keys)
    ties = [k for k in order if keys[k] == 10.0]
    assert ties == sorted(ties)                      # same time: in the blocks' order
    assert [owner[k] for k in order][:5] == [0, 1, 2, 3, 4]
    assert first[4] == 8 and owner[first[4]] == 4


class _Driver:
    def __init__(self, blocks, columns: bool) -> None:
        self.blocks = blocks
        if columns:
            self.take = lambda: self.blocks

    def read(self):
        return readings_from(self.blocks)


def test_the_agent_reads_columns_as_it_reads_readings():
    cfg = OnboardConfig(initial_north_m=0.0, initial_east_m=0.0)
    acfg = AgentConfig(ship_transponders=(("bow", 30.0, 0.0, 2.0),))
    agents = [Agent("auv1", None, _Driver(_blocks(), columns), None, nav=cfg, config=acfg)
              for columns in (True, False)]
    for ag in agents:
        ag.filter.set_beacon("A", 0.0, 100.0, 20.0, fixed=True)
        ag._read()
    a, b = agents
    assert _same(a.filter, b.filter)
    assert (a._yaw_rate, a._depth_m, a._pitch) == (b._yaw_rate, b._depth_m, b._pitch)
    assert a._pitch == pytest.approx(math.radians(2.5)) and a._depth_m == 4.1
    assert a.ship.rows == b.ship.rows and len(a.ship.rows) == 1
    # the agent places its own ship transponder itself: the world's "bow" is left out
    assert "bow" not in a.filter._beacons and a.filter.stats["ignored_weather"] == 1
