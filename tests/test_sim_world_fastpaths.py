"""The world's shortcuts give what the plain formulas give, value for value: a log joined once
and sliced per vehicle, the ship's reports joined once, the clip ufunc, the ship's state, the
pings found without a floor for every vehicle at every tick."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetplan.geodesy import Origin
from fleetplan.plan import parse_epoch
from fleetplan.vehicle_io import Actuators
from sim_stub.config import load_sim_config
from sim_stub.ship import Ship, straight_track
from sim_stub.world import World, _clip

BEACONS = [{"id": "A", "north_m": 150.0, "east_m": -50.0, "depth_m": 20.0},
           {"id": "B", "north_m": -100.0, "east_m": 200.0, "depth_m": 18.0}]


def _three_vehicles(seed: int = 4) -> World:
    ship = Ship(straight_track(-400.0, 20.0, 0.0, 3.0, 0.0, 600.0),
                ({"id": "T1", "x": 20.0, "y": 0.0, "z": 2.0},))
    cfg = load_sim_config(None, {"ranging": {"interval_s": 2.0, "beacons": BEACONS}})
    site = cfg["site"]
    w = World(epoch=parse_epoch(site["epoch"]), origin=Origin(site["lat"], site["lon"]), names=["a", "b", "c"],
              config=cfg, seed=seed, ship=ship)
    for k, name in enumerate(w.names):
        w.place(name, 10.0 * k, 0.0, 3.0, 90.0 * k, 1.5)
        w.drivers()[name].command(Actuators(rpm=1400.0, rudder_rad=0.02 * (k - 1)))
    return w


def test_a_logged_stream_is_the_concatenation_of_its_blocks_before_and_after_joining():
    w = _three_vehicles()
    for part in range(2):                    # joined once, then more blocks appended after it
        for _ in range(200):
            w.step(0.25)
        w.flush()
        blocks = list(w.block_logs["imu"])
        for i, name in enumerate(w.names):
            plain = {"t": np.concatenate([ts for ts, _ in blocks]),
                     **{k: np.concatenate([sh[k][:, i] for _, sh in blocks]) for k in blocks[0][1]}}
            got = w.stream(name, "imu")
            assert list(got) == list(plain)
            for k in plain:
                np.testing.assert_array_equal(got[k], plain[k])
                assert got[k].flags.c_contiguous and got[k].dtype == plain[k].dtype
        assert len(w.block_logs["imu"]) == 1


def test_the_ship_table_is_the_same_before_and_after_its_reports_are_joined():
    w = _three_vehicles()
    for _ in range(80):
        w.step(0.25)
    plain = {c: np.concatenate([p[0][c] for p in w.ship_log]) for c in w.ship_log[0][0]}
    first = w.ship_table()
    for _ in range(80):
        w.step(0.25)
    again = w.ship_table()
    for c in plain:
        np.testing.assert_array_equal(first[c], plain[c])
        np.testing.assert_array_equal(again[c][:len(plain[c])], plain[c])
    assert len(again["t"]) > len(plain["t"])
    first["t"][0] = -1.0                           # a table handed out is the caller's own
    assert w.ship_table()["t"][0] != -1.0


def test_the_clip_ufunc_is_the_maximum_then_minimum():
    rng = np.random.default_rng(0)
    t = rng.uniform(-5.0, 15.0, 1000)
    np.testing.assert_array_equal(_clip(t, 0.0, 10.0), np.minimum(np.maximum(t, 0.0), 10.0))
    j = rng.integers(-3, 40, 100)
    np.testing.assert_array_equal(_clip(j, 1, 30), np.minimum(np.maximum(j, 1), 30))


def test_the_ship_state_without_lateness_is_the_track_time_formula():
    ship = Ship(straight_track(0.0, 0.0, 30.0, 4.0, 0.0, 100.0), speed_error=0.013)
    ts = np.linspace(-20.0, 130.0, 301)
    n, e, h = ship.state(ts)
    tau = ship._track_time(ts)
    tr = ship.track
    t_first = tr.t[0]
    assert np.array_equal(tau, t_first + (ts - t_first) * (1.0 + 0.013))
    inside = (ts >= 0.0) & (tau <= 100.0)
    np.testing.assert_array_equal(n[inside], np.interp(tau[inside], tr.t, tr.north))
    np.testing.assert_array_equal(e[inside], np.interp(tau[inside], tr.t, tr.east))


def _plain_pings(n, t_a, t_b, interval, one_way):
    out = []
    for i in range(n):
        phase = 0.0 if one_way else i * interval / n
        k0 = math.floor((t_a - phase) / interval + 1e-9) + 1
        k1 = math.floor((t_b - phase) / interval + 1e-9)
        out += [(k * interval + phase, i) for k in range(k0, k1 + 1)]
    return out


@pytest.mark.parametrize("one_way", [False, True])
@pytest.mark.parametrize("interval", [2.0, 0.7, 5.0])
def test_the_pings_passed_over_by_their_next_time_are_the_plain_floor_formula(one_way, interval):
    w = _three_vehicles()
    rng = np.random.default_rng(7)
    t = 100.0
    seen = 0
    for _ in range(2000):     # ticks of 0.1 s steps, some landing exactly on ping times
        t_b = round(t + 0.1 * int(rng.integers(1, 5)), 9)
        got = w._pings(t, t_b, interval, one_way)
        assert got == _plain_pings(3, t, t_b, interval, one_way)
        seen += len(got)
        t = t_b
    assert seen > 0.9 * 3 * (t - 100.0) / interval
