"""The world's per-tick shortcuts give what the plain numpy formulas give, bit for bit: the
ship's state in floats, a ping's departure worked out once in floats, the IMU's shared
trigonometry, the dipole sum in buffers and the sensor streams' table."""

from __future__ import annotations

import numpy as np
import pytest

from fleetplan.attitude import body_to_ned
from fleetplan.geodesy import Origin
from fleetplan.track import LocalTrack
from fleetplan.plan import parse_epoch
from fleetplan.vehicle_io import Actuators
from sim_stub.config import load_sim_config
from sim_stub.magnetics import rot_body_to_ned_trig
from sim_stub.ship import Ship, _interp3, straight_track
from sim_stub.vehicle import body_rates, body_rates_trig
from sim_stub.world import CLOSING_MPS, P_B2, P_P0, P_T2, P_T3, PEND_COLS, World

BEACONS = [{"id": "A", "north_m": 150.0, "east_m": -50.0, "depth_m": 20.0},
           {"id": "B", "north_m": -100.0, "east_m": 200.0, "depth_m": 18.0}]
TRANSPONDERS = ({"id": "T1", "x": 20.0, "y": 0.0, "z": 2.0}, {"id": "T2", "x": -15.0, "y": 4.0, "z": 3.0})


def _same(a, b) -> bool:
    """Equal as IEEE bit patterns (so -0.0 differs from 0.0 and NaN equals NaN)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _curvy_ship(speed_error: float = 0.0) -> Ship:
    t = np.linspace(100.0, 700.0, 61)
    h = np.radians(40.0 + 30.0 * np.sin(t / 90.0))
    north = np.cumsum(3.0 * np.cos(h)) - 200.0
    east = np.cumsum(3.0 * np.sin(h)) + 50.0
    track = LocalTrack(t=t, north=north, east=east, heading_deg=np.degrees(h) % 360.0,
                       speed_mps=np.full(len(t), 3.0))
    return Ship(track, TRANSPONDERS, speed_error=speed_error)


def test_np_interp_in_floats_is_np_interp_at_knots_between_them_and_beyond_the_ends():
    rng = np.random.default_rng(1)
    xp = np.cumsum(rng.uniform(0.1, 2.0, 40))
    fs = [rng.normal(0, 100, 40) for _ in range(3)]
    xs = np.concatenate([rng.uniform(xp[0] - 5, xp[-1] + 5, 2000), xp, [np.nan]])
    got = np.array([_interp3(x, xp.tolist(), *(f.tolist() for f in fs)) for x in xs.tolist()])
    for k, f in enumerate(fs):
        assert _same(got[:, k], np.interp(xs, xp, f))


@pytest.mark.parametrize("speed_error", [0.0, 0.07])
def test_the_ship_state_in_floats_is_the_numpy_state_bit_for_bit(speed_error):
    ship = _curvy_ship(speed_error)
    assert ship.has_plain_states
    rng = np.random.default_rng(2)
    for _ in range(300):
        # batches inside the track, on its knots, and reaching beyond either end
        ts = rng.uniform(0.0, 800.0, rng.integers(1, 6))
        if rng.random() < 0.3:
            ts = rng.choice(ship.track.t, len(ts))
        floats = ship.states_of(ts.tolist())
        big = np.concatenate([ts, np.full(10, ts[0])])      # past FEW_TIMES: the numpy path
        full = ship.state(big)
        for x, y, z in zip(floats, full, ship.state(ts)):
            assert _same(x, y[:len(ts)]) and _same(x, z)


def test_a_ship_with_wander_or_lateness_keeps_the_numpy_state():
    tr = straight_track(0.0, 0.0, 30.0, 3.0, 0.0, 600.0)
    assert not Ship(tr, wander_m=2.0).has_plain_states
    assert Ship(tr).has_plain_states


def _world(one_way: bool = False, seed: int = 3) -> World:
    cfg = load_sim_config(None, {"ranging": {"interval_s": 2.0, "beacons": BEACONS,
                                             "mode": "one_way" if one_way else "round_trip"}})
    site = cfg["site"]
    w = World(epoch=parse_epoch(site["epoch"]), origin=Origin(site["lat"], site["lon"]), names=["a", "b", "c"],
              config=cfg, seed=seed, ship=_curvy_ship())
    for k, name in enumerate(w.names):
        w.place(name, 10.0 * k - 150.0, 30.0, 3.0, 90.0 * k, 1.5)
        w.drivers()[name].command(Actuators(rpm=1400.0, rudder_rad=0.02 * (k - 1)))
    w.run_until(150.0)
    return w


@pytest.mark.parametrize("one_way", [False, True])
def test_a_pings_departure_in_floats_is_the_numpy_departure_bit_for_bit(one_way):
    w = _world(one_way)
    T, X = w._arrays()
    turnaround = w.cfg["ranging"]["turnaround_s"]
    nb = len(w.beacons)
    for t0 in np.linspace(T[0] + 0.01, T[-1], 23):
        for i in range(len(w.names)):
            rows = []
            for fast in (True, False):
                new = np.zeros((nb, PEND_COLS))
                new[:, 0], new[:, 1], new[:, 2] = t0, i, np.arange(nb)
                if fast:
                    new[:, P_P0.start:] = w._depart_floats(float(t0), i, T, X, turnaround, one_way)
                else:
                    # the vehicle at t0 as `_ranging` places it: linear between the steps around t0
                    j = min(max(int(T.searchsorted(t0)), 1), len(T) - 1)
                    u = (t0 - T[j - 1]) / (T[j] - T[j - 1])
                    p0 = X[j - 1, :3, i] * (1 - u) + X[j, :3, i] * u
                    w._depart(new, p0[None, :], turnaround, one_way)
                rows.append(new)
            for cols in (P_P0, P_T2, P_B2, P_T3):
                assert _same(rows[0][:, cols], rows[1][:, cols])


def test_the_first_look_in_floats_is_the_numpy_estimate():
    w = _world()
    w.run_until(170.0)
    legs, c = 2.0, w.c_water
    for i in range(len(w.names)):
        for t0 in (170.0, 171.3, 175.0):
            plain = t0 + legs * np.maximum(w._last_path[i] - CLOSING_MPS * (t0 - w._last_path_t[i]), 0.0) / c - 0.05
            assert _same(w._first_look_floats(t0, i, legs), plain)
    w._last_path[1, 0] = np.nan                 # a pair never solved: the numpy path places it
    assert w._first_look_floats(170.0, 1, legs) is None


def test_ranges_are_the_same_with_the_float_departure_and_with_the_numpy_one(monkeypatch):
    fast = _world()
    fast.run_until(260.0)
    monkeypatch.setattr(World, "_plain_ship", property(lambda self: False))
    plain = _world()
    plain.run_until(260.0)
    for name in fast.names:
        for stream in ("ranges", "ranges_truth"):
            a, b = fast.stream(name, stream), plain.stream(name, stream)
            assert len(a["t"]) > 20 and list(a) == list(b)
            for k in a:
                assert list(a[k]) == list(b[k]) if a[k].dtype == object else _same(a[k], b[k])


def test_the_imus_shared_trigonometry_is_body_to_ned_and_body_rates():
    rng = np.random.default_rng(4)
    roll, pitch, yaw = rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.4, 0.4, 50), rng.uniform(-7, 7, 50)
    R, trig = rot_body_to_ned_trig(roll, pitch, yaw)
    assert _same(R, body_to_ned(roll, pitch, yaw))
    rates = rng.normal(0, 0.1, (3, 50))
    for a, b in zip(body_rates_trig(trig, *rates), body_rates(roll, pitch, *rates)):
        assert _same(a, b)


@pytest.mark.parametrize("points", [3, 400])      # as written, and in buffers (BUFFERED_PAIRS)
def test_the_dipole_sum_is_the_formula_written_out(points):
    from sim_stub.magnetics import MU0_4PI_NT, _dipole_sum

    rng = np.random.default_rng(5)
    r = [rng.normal(0, 30, (points, 20)) for _ in range(3)]
    r[2][0, 0] = r[0][0, 0] = r[1][0, 0] = 0.0          # a point on a dipole: the 0.01 m^2 floor
    m = [rng.normal(0, 500, (points, 20)) for _ in range(3)]
    r2 = np.maximum(r[0] * r[0] + r[1] * r[1] + r[2] * r[2], 0.01)
    inv_r2 = 1.0 / r2
    inv_r3 = inv_r2 * np.sqrt(inv_r2)
    k = 3.0 * (m[0] * r[0] + m[1] * r[1] + m[2] * r[2]) * inv_r2
    plain = MU0_4PI_NT * np.column_stack([((k * r[c] - m[c]) * inv_r3).sum(axis=1) for c in range(3)])
    assert _same(_dipole_sum(*r, *m), plain)


def test_the_stream_table_reads_each_streams_rate_rows_and_delivery_from_the_config():
    w = _world()
    table = w._stream_table()
    assert [row[0] for row in table] == list(World.SENSOR_STREAMS)
    for stream, delivered, rate, rows, sample in table:
        section = "magnetometer" if stream == "mag" else stream
        want = w.cfg["world"]["truth_rate_hz"] if stream == "truth_full" else w.cfg[section]["rate_hz"]
        assert rate == want and delivered == (stream in w.deliver)
        assert sample.__name__ == "_s_" + stream
        assert rows is None or {3, 4, 5} <= set(rows)      # roll, pitch, yaw: every block stream's
