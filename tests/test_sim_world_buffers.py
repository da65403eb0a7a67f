"""The world's recent-state buffer and the ship's state as the sensors and ranging read them:
grown in place and trimmed, it holds exactly the states the dynamics produced, and what it
handed out before stays as it was."""

from __future__ import annotations

import numpy as np

from fleetplan.vehicle_io import Actuators
from sim_stub.ship import Ship, straight_track
from sim_stub.vehicle import H_N
from sim_stub.world import World


def test_the_recent_states_are_the_steps_the_dynamics_took_across_growth_and_trimming():
    w = World.single(seed=3, depth_m=5.0, speed_mps=1.5)
    drv = w.drivers()["auv1"]
    drv.command(Actuators(rpm=1500.0, rudder_rad=0.05))
    seen = {}                       # time -> state the fleet had just reached
    held = []                       # (copy, view) of buffers handed out earlier
    for k in range(1200):           # 300 s: more than the storage's first capacity and KEEP_S
        w.step(0.25)
        seen[w.t] = w.fleet.x.copy()
        if k % 97 == 0:
            T, X = w._arrays()
            held.append((T.copy(), X.copy(), T, X))
        drv.read()
    T, X = w._arrays()
    assert np.all(np.diff(T) > 0)
    assert T[-1] == w.t and len(T) < 1200 * 3          # trimmed: only the recent past is kept
    ends = [(t, x) for t, x in zip(T, X) if float(t) in seen]     # the steps that ended a tick
    assert len(ends) > 100
    for t, x in ends:
        np.testing.assert_array_equal(x, seen[float(t)])
    for t_copy, x_copy, t_view, x_view in held:
        np.testing.assert_array_equal(t_view, t_copy)
        np.testing.assert_array_equal(x_view, x_copy)


def test_positions_between_steps_are_the_linear_interpolation_of_the_buffer():
    w = World.single(seed=1, depth_m=2.0, speed_mps=1.0)
    w.drivers()["auv1"].command(Actuators(rpm=1200.0))
    for _ in range(40):
        w.step(0.25)
    T, X = w._arrays()
    t = 0.5 * (T[-3] + T[-2])
    assert w.position("auv1", t)[0] == np.interp(t, T, X[:, H_N, 0])


def test_ship_state_is_the_same_for_a_scalar_a_list_and_an_array_of_times():
    ship = Ship(straight_track(0.0, 0.0, 45.0, 5.0, 0.0, 100.0), speed_error=0.02)
    ts = np.array([-10.0, 0.0, 33.3, 100.0, 140.0])
    arr = ship.state(ts)
    lst = ship.state(list(ts))
    for k, t in enumerate(ts):
        one = ship.state(float(t))
        for a, b, c in zip(arr, lst, one):
            assert a[k] == b[k] == c[0]
    # beyond the track's ends the ship keeps going at its end speed, no standstill
    n, e, _ = ship.state(ts)
    assert np.hypot(n[-1] - n[-2], e[-1] - e[-2]) > 150.0
