"""AUV dynamics: surge from rpm, yaw from rudder, depth from elevator, with the sign
conventions of fleetplan.vehicle_io (rudder > 0 to starboard, elevator > 0 dives)."""

from __future__ import annotations

import numpy as np

from fleetplan.vehicle_io import Actuators
from sim_stub.config import load_sim_config
from sim_stub.world import World

CALM = {"water": {"current_ne_mps": [0.0, 0.0], "tidal_amplitude_mps": 0.0}}


def run(act: Actuators, seconds: float, depth=5.0, speed=0.0, config=None) -> World:
    w = World.single(config=load_sim_config(overrides=config or CALM), seed=1, depth_m=depth, speed_mps=speed)
    w.drivers()["auv1"].command(act)
    w.run_until(seconds)
    return w


def test_steady_speed_follows_rpm_linearly():
    for rpm in (1000.0, 1500.0):
        w = run(Actuators(rpm=rpm), 20.0)
        assert abs(w.truth("auv1")["surge_mps"] - rpm * 0.001) < 0.02


def test_surge_responds_as_a_first_order_lag():
    w = run(Actuators(rpm=1500.0), 1.5)
    u = w.truth("auv1")["surge_mps"]
    assert 0.5 < u < 1.2          # partway there after about one time constant


def test_positive_rudder_turns_to_starboard_on_the_turning_radius():
    w = run(Actuators(rpm=1500.0, rudder_rad=0.35), 60.0, speed=1.5)
    tr = w.stream("auv1", "truth")
    assert np.median(tr["yaw_rate_dps"][tr["t"] > 5]) > 0
    c = tr["t"] > 10
    radius = 0.25 * (np.ptp(tr["north_m"][c]) + np.ptp(tr["east_m"][c]))
    assert abs(radius - 4.0) < 0.8


def test_positive_elevator_dives_and_negative_climbs():
    deep = run(Actuators(rpm=1500.0, elevator_rad=0.05), 10.0, speed=1.5)
    up = run(Actuators(rpm=1500.0, elevator_rad=-0.05), 10.0, speed=1.5)
    assert deep.truth("auv1")["depth_m"] > 6.0
    assert up.truth("auv1")["depth_m"] < 4.0
    assert deep.truth("auv1")["pitch_deg"] < 0 < up.truth("auv1")["pitch_deg"]


def test_a_stopped_vehicle_floats_up_and_stays_at_the_surface():
    w = run(Actuators(rpm=0.0), 400.0, depth=3.0)
    tr = w.stream("auv1", "truth")
    assert tr["depth_m"][-1] == 0.0
    assert tr["depth_m"].min() >= 0.0


def test_current_carries_the_vehicle():
    w = run(Actuators(rpm=0.0), 100.0, depth=0.0,
            config={"water": {"current_ne_mps": [0.1, -0.05], "tidal_amplitude_mps": 0.0}})
    x = w.truth("auv1")
    assert abs(x["north_m"] - 10.0) < 0.2 and abs(x["east_m"] + 5.0) < 0.2
