"""A moving transponder (on the ship) in the on-board filter: its reports form a track that is
extrapolated, not frozen, and its position's own uncertainty enters the range noise, so a
misplaced one cannot drag the estimate away."""

import math

import numpy as np
import pytest

from fleetplan.nav.onboard import (Controls, OnboardConfig, OnboardFilter, _BeaconTrack,
                                   initial_state, update_range)
from fleetplan.vehicle_io import SensorReading


def test_a_second_report_at_the_same_time_replaces_the_first_and_the_track_still_extrapolates():
    tr = _BeaconTrack()
    tr.add(0.0, 0.0, 0.0, 2.5)
    tr.add(1.0, 2.0, 0.0, 2.5)
    tr.add(1.0, 2.5, 0.0, 2.5)           # the same instant again (a report and a placement)
    assert tr.t == [0.0, 1.0]
    n, e, d = tr.at(2.0, max_age_s=10.0)
    assert n == pytest.approx(5.0)       # 2.5 m/s carried on for 1 s, not held at 2.5 m


def test_an_extrapolated_transponder_grows_uncertain_with_the_distance_it_moved():
    tr = _BeaconTrack()
    tr.add(0.0, 0.0, 0.0, 2.5, sigma_m=0.3)
    tr.add(1.0, 2.5, 0.0, 2.5, sigma_m=0.3)
    assert tr.sigma_at(1.0, 0.2) == pytest.approx(0.3)
    # 4 s on at 2.5 m/s is 10 m of unobserved motion: 20 % of it, with the report's own 0.3 m
    assert tr.sigma_at(5.0, 0.2) == pytest.approx(math.hypot(0.3, 2.0))


def _fixed_state(cfg):
    s = initial_state(0.0, 0.0, cfg, pos_sigma_m=0.3)
    return s


def test_a_far_too_short_reply_from_a_moving_transponder_is_refused_not_believed():
    cfg = OnboardConfig()
    s = _fixed_state(cfg)
    # the vehicle at (0, 0, 10 m); the transponder is really 60 m north but placed 80 m north:
    # its reply looks 20 m short
    true_range = math.hypot(60.0, 7.5)
    s_fixed, g_fixed = update_range(s, true_range, (80.0, 0.0, 2.5), 10.0, Controls(), cfg)
    s_moving, g_moving = update_range(s, true_range, (80.0, 0.0, 2.5), 10.0, Controls(), cfg, moving=True)
    assert g_fixed.accepted and g_fixed.reason == "short_inflated"
    assert abs(s_fixed.x[0]) > 10.0                  # a fixed transponder is trusted: the estimate jumps
    assert not g_moving.accepted and g_moving.reason == "short_moving"
    assert np.array_equal(s_moving.x, s.x)


def test_the_transponder_uncertainty_weakens_a_reply_in_proportion():
    cfg = OnboardConfig()
    s = _fixed_state(cfg)
    r = math.hypot(61.0, 7.5)             # 1 m long
    a, ga = update_range(s, r, (60.0, 0.0, 2.5), 10.0, Controls(), cfg)
    b, gb = update_range(s, r, (60.0, 0.0, 2.5), 10.0, Controls(), cfg, beacon_sigma_m=2.0)
    assert ga.accepted and gb.accepted
    assert abs(b.x[0]) < 0.25 * abs(a.x[0])


def _feed_still_vehicle(filt, t, heading_mag_deg=0.0):
    for stream, row in (("depth", {"depth_m": 10.0}), ("speed", {"speed_mps": 0.0}),
                        ("attitude", {"roll_deg": 0.0, "pitch_deg": 0.0}),
                        ("compass", {"heading_deg": heading_mag_deg})):
        filt.process(SensorReading(stream, {"t": t, **row}))


def test_a_misplaced_moving_transponder_does_not_pull_the_estimate_away():
    cfg = OnboardConfig(initial_north_m=0.0, initial_east_m=0.0, initial_sigma_m=0.5)
    filt = OnboardFilter(cfg)
    c = cfg.sound_speed_mps
    # four fixed bottom transponders hold the vehicle at the origin
    fixed = {"b1": (150.0, 150.0, 60.0), "b2": (150.0, -150.0, 60.0), "b3": (-150.0, 150.0, 60.0),
             "b4": (-150.0, -150.0, 60.0)}
    for k, p in fixed.items():
        filt.set_beacon(k, *p, fixed=True)
    t = 0.0
    _feed_still_vehicle(filt, t)
    worst = 0.0
    for ping in range(60):
        t = 2.0 * ping + 1.0
        # the ship steams east at 2.5 m/s, 60 m north; its transponder is reported 25 m too far east
        ship_e = -75.0 + 2.5 * t
        filt.process(SensorReading("beacons", {"t": t - 0.5, "beacon": "bow", "north_m": 60.0,
                                               "east_m": ship_e - 1.25 + 25.0, "depth_m": 2.5}))
        filt.process(SensorReading("beacons", {"t": t, "beacon": "bow", "north_m": 60.0,
                                               "east_m": ship_e + 25.0, "depth_m": 2.5}))
        _feed_still_vehicle(filt, t)
        replies = [(k, math.dist((0.0, 0.0, 10.0), p)) for k, p in fixed.items()]
        replies.append(("bow", math.dist((0.0, 0.0, 10.0), (60.0, ship_e, 2.5))))
        for k, r in sorted(replies, key=lambda kr: kr[1]):
            tr = t + 2.0 * r / c
            filt.process(SensorReading("ranges", {"t": tr, "beacon": k, "range_m": r,
                                                  "t_ping": t}))
        _feed_still_vehicle(filt, t + 1.0)          # the ping's replies are taken by now
        est = filt.estimate()
        worst = max(worst, math.hypot(est.north_m, est.east_m))
    assert filt.stats["range_rejected_short_moving"] > 0
    assert worst < 1.0
