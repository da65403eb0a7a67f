"""Commands act one control period after the readings they answer (`World.latency_s`), so the
world can step to the next tick while the agents compute: a command stamped with the time of its
readings acts at the same moment whether it reaches the world before or after that step."""

from __future__ import annotations

import numpy as np

from fleetplan.vehicle_io import Actuators
from sim_stub.config import load_sim_config
from sim_stub.world import World

CALM = {"water": {"current_ne_mps": [0.0, 0.0], "tidal_amplitude_mps": 0.0}}
TICK_S = 0.25
GO = Actuators(rpm=1500.0, rudder_rad=0.1)


def world(latency_s: float = TICK_S) -> World:
    w = World.single(config=load_sim_config(overrides=CALM), seed=5, depth_m=5.0, speed_mps=1.0)
    w.latency_s = latency_s
    return w


def test_a_command_acts_from_the_first_dynamics_step_one_latency_after_its_readings():
    w = world()
    cruise_rpm = w.fleet.rpm[0]              # placed at 1 m/s
    w.drivers()["auv1"].command(GO)          # readings up to t = 0
    w.step(TICK_S)                           # dynamics steps at 0.0 and 0.1 (0.2 reached)
    assert w.fleet.rpm[0] == cruise_rpm != GO.rpm
    w.step(TICK_S)                           # steps at 0.2, 0.3, 0.4: acts from 0.3 (>= 0.25)
    assert w.fleet.rpm[0] == 1500.0


def test_without_latency_a_command_acts_from_the_next_dynamics_step():
    w = world(0.0)
    w.drivers()["auv1"].command(GO)
    w.step(0.1)
    assert w.fleet.rpm[0] == 1500.0


def test_a_command_stamped_with_its_readings_time_acts_the_same_when_it_arrives_after_the_step():
    before, after = world(), world()
    for _ in range(40):                      # 10 s: a turn under way
        t = before.t
        before.drivers()["auv1"].command(GO)  # in one process: the agents, then the world's step
        before.step(TICK_S)
        after.step(TICK_S)                   # pipelined: the world's step first ...
        after.drivers()["auv1"].command(GO, t)   # ... the answer to the readings of t after it
    a, b = before.stream("auv1", "truth"), after.stream("auv1", "truth")
    assert len(a["t"]) > 50
    for col in ("north_m", "east_m", "heading_deg"):
        assert np.array_equal(a[col], b[col]), col


def test_a_vehicle_lost_before_its_held_command_acts_stays_stopped():
    w = world()
    w.step(TICK_S)
    w.drivers()["auv1"].command(GO)          # held until 0.45
    w.lose("auv1")                           # lost at 0.2
    for _ in range(4):
        w.step(TICK_S)
    assert w.fleet.rpm[0] == 0.0
