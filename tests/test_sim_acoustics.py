"""Acoustic ranging (round trip and one way) and the acoustic/radio message link."""

from __future__ import annotations

import numpy as np
import pytest

from fleetplan.vehicle_io import Actuators
from sim_stub.acoustic_link import AcousticLink
from sim_stub.config import SIM_DEFAULTS, load_sim_config
from sim_stub.world import World

BEACONS = [{"id": "B1", "north_m": 150.0, "east_m": 0.0, "depth_m": 15.0},
           {"id": "B2", "north_m": -50.0, "east_m": 120.0, "depth_m": 15.0}]


def world(**ranging) -> World:
    cfg = load_sim_config(overrides={"ranging": {"beacons": BEACONS, **ranging}})
    w = World.single(config=cfg, seed=4, depth_m=5.0, speed_mps=1.5)
    w.drivers()["auv1"].command(Actuators(rpm=1500.0, rudder_rad=0.05))
    w.run_until(300.0)
    return w


def errors(w: World):
    r = w.stream("auv1", "ranges")
    tr = w.stream("auv1", "truth")
    b = {x["id"]: np.array([x["north_m"], x["east_m"], x["depth_m"]]) for x in BEACONS}
    pos = np.column_stack([np.interp(r["t"], tr["t"], tr[c]) for c in ("north_m", "east_m", "depth_m")])
    true = np.array([np.linalg.norm(p - b[k]) for p, k in zip(pos, r["beacon"])])
    return r, r["range_m"] - true


def test_round_trip_ranges_every_2_s_with_sound_speed_error_and_longer_outliers():
    w = world(outlier_probability=0.05)
    r, err = errors(w)
    pings = np.unique(r["t_ping"])
    assert abs(np.median(np.diff(pings)) - 2.0) < 1e-6
    assert np.all(r["t"] > r["t_ping"])
    good = np.abs(err) < 1.0
    assert np.median(np.abs(err[good])) < 0.4
    assert (err > 1.9).any() and not (err < -1.0).any()      # multipath only lengthens
    scale = w.c_assumed / w.c_water
    rt = w.stream("auv1", "ranges_truth")
    ok = rt["outlier"] == 0
    assert np.allclose(r["range_m"][ok], rt["true_range_m"][ok] * scale, atol=0.3)


def test_some_replies_drop():
    r, _ = errors(world(drop_probability=0.2))
    expected = 150 * len(BEACONS)
    assert 0.6 * expected < len(r["t"]) < 0.9 * expected


def test_30_s_interval_like_the_on_board_filter():
    r, _ = errors(world(interval_s=30.0, drop_probability=0.0, drop_per_km=0.0))
    pings = np.unique(r["t_ping"])
    assert np.allclose(np.diff(pings), 30.0)
    assert len(pings) == 9            # 30 ... 270 s; the reply to the ping at 300 s is still in flight


def test_one_way_travel_time_ranges():
    r, err = errors(world(mode="one_way", outlier_probability=0.0, outlier_poor_geometry=0.0))
    assert len(r["t"]) > 200
    assert np.median(np.abs(err)) < 0.5


def test_moving_vehicle_range_is_the_mean_of_out_and_back_legs():
    w = world(outlier_probability=0.0, outlier_poor_geometry=0.0, timing_noise_s=0.0)
    rt = w.stream("auv1", "ranges_truth")
    r = w.stream("auv1", "ranges")
    tr = w.stream("auv1", "truth")
    b1 = np.array([150.0, 0.0, 15.0])
    sel = r["beacon"] == "B1"
    p0 = np.column_stack([np.interp(r["t_ping"][sel], tr["t"], tr[c]) for c in ("north_m", "east_m", "depth_m")])
    p3 = np.column_stack([np.interp(r["t"][sel], tr["t"], tr[c]) for c in ("north_m", "east_m", "depth_m")])
    mean_leg = 0.5 * (np.linalg.norm(p0 - b1, axis=1) + np.linalg.norm(p3 - b1, axis=1))
    assert np.allclose(rt["true_range_m"][sel], mean_leg, atol=0.02)


def link(positions):
    return AcousticLink(["ship", "a", "b"], lambda n, t: np.asarray(positions[n], float),
                        SIM_DEFAULTS["link"], seed=1)


def test_link_latency_is_slot_wait_plus_travel_and_grows_with_size():
    lk = link({"ship": [0, 0, 0], "a": [300, 0, 10], "b": [0, 0, 0]})
    t = lk.send(20, "a", "ship", 0.0)
    t_big = lk.send(100, "a", "ship", 0.0)
    if t is not None and t_big is not None:
        assert t >= 300 / 1482.0 and t_big > t + 2.0          # 4 packets: 3 more frames
    assert lk.slot_start("a", 0.2) == pytest.approx(1.0)        # a owns slot 1 of 3


def test_link_is_deterministic_and_loses_more_with_range():
    near = link({"ship": [0, 0, 0], "a": [100, 0, 10], "b": [0, 0, 0]})
    far = link({"ship": [0, 0, 0], "a": [1500, 0, 10], "b": [0, 0, 0]})
    ok_near = sum(near.send(20, "a", "ship", float(k)) is not None for k in range(400))
    ok_far = sum(far.send(20, "a", "ship", float(k)) is not None for k in range(400))
    assert ok_near > ok_far
    assert near.send(20, "a", "ship", 5.0) == near.send(20, "a", "ship", 5.0)
    assert link({"ship": [0, 0, 0], "a": [5000, 0, 10], "b": [0, 0, 0]}).send(20, "a", "ship", 0.0) is None


def test_surfaced_vehicles_talk_by_radio():
    lk = link({"ship": [0, 0, 0], "a": [1000, 0, 0.0], "b": [0, 0, 0]})
    t = lk.send(200, "a", "ship", 3.0)
    assert t == pytest.approx(3.05)


@pytest.mark.parametrize("depths", [(0.0, 0.0), (0.0, 10.0), (10.0, 0.0), (10.0, 10.0)])
def test_the_link_bound_within_a_tick_holds_for_every_message_it_rules_out(depths):
    # a dry run hands a tick over early only where this bound says no report can be in by then
    lk = link({"ship": [0, 0, 0], "a": [40, 0, depths[0]], "b": [0, 30, depths[1]]})
    for k in range(200):
        t = 0.25 * k
        for src, dst in (("a", "b"), ("b", "a")):
            when = lk.send(32, src, dst, t)
            possible = lk.may_arrive_by([src], [dst], t, t + 0.25)
            if when is not None and when <= t + 0.25:
                assert possible, (src, dst, t, when)
    # both at the surface: the radio's latency is inside a tick; underwater nothing is
    assert lk.may_arrive_by(["a"], ["b"], 0.0, 0.25) == (depths == (0.0, 0.0))
    assert not lk.may_arrive_by([], ["b"], 0.0, 0.25)
    assert not lk.may_arrive_by(["a"], ["a"], 0.0, 0.25)     # a node does not message itself
