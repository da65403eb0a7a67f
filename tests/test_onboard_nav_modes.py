"""The on-board EKF's sensor configurations and its two interfaces (incremental and batch)."""

import math

import numpy as np
import pytest

from fleetplan.nav.onboard import (Controls, OnboardConfig, OnboardFilter, initial_state,
                                   log_events, predict, run_onboard, update_range)
from fleetplan.vehicle_io import SensorReading
from tests.navlog_synth import bayview, horizontal_error, make_log, without


def test_dead_reckoning_without_ranges_grows_its_uncertainty_honestly():
    s = bayview(seed=3)
    log = without(make_log(s), "ranges")
    nav = run_onboard(log)
    t_min = s.surface_s + 1.0
    under = nav["t"] >= t_min
    std = np.hypot(nav["north_std_m"], nav["east_std_m"])[under]
    assert np.all(np.diff(std) >= -1e-9)              # nothing to shrink it
    assert std[-1] > 5 * std[0]
    err = horizontal_error(nav, log, t_min=t_min)
    # the truth lies within the filter's own 3-sigma (2-D) circle nearly everywhere
    assert np.mean(err <= 3 * std) > 0.95


def test_gps_at_the_surface_fixes_the_start_then_ranges_take_over():
    s = bayview(seed=4)
    log = make_log(s)
    nav = run_onboard(log)
    assert nav["_stats"]["gps_reset"] == 1 and nav["_stats"]["gps_used"] > 5
    assert nav["fixed"][0] == 1
    err = horizontal_error(nav, log, 0.0)
    assert err[nav["t"][nav["fixed"] > 0] < s.surface_s].mean() < 2.0   # GPS sigma is 2 m


def test_without_gps_the_first_ping_trilaterates_the_start():
    s = bayview(seed=5)
    log = without(make_log(s), "gps")
    nav = run_onboard(log)
    assert nav["_stats"]["range_fix"] == 1
    first_fixed = nav["t"][nav["fixed"] > 0][0]
    first_reply = log.streams["ranges"]["t"][0]
    assert first_reply <= first_fixed < first_reply + 1.0   # the replies of one ping
    assert horizontal_error(nav, log, s.surface_s).mean() < 1.0


def test_the_papers_4hz_sensor_set_alone_navigates_within_a_metre():
    # compass, speed from RPM and ranges: no IMU, no attitude, no depth sensor, no GPS
    s = bayview(seed=6)
    log = without(make_log(s), "imu", "attitude", "depth", "gps")
    nav = run_onboard(log, OnboardConfig(default_depth_m=s.course.depth_m))
    assert horizontal_error(nav, log, s.surface_s).mean() < 1.0


def test_nav_depth_is_the_depth_sensors():
    s = bayview(seed=7)
    log = make_log(s)
    nav = run_onboard(log)
    d = log.streams["depth"]
    assert np.array_equal(nav["depth_m"], np.interp(nav["t"], d["t"], d["depth_m"]))


def test_incremental_filter_in_the_agent_gives_the_replayed_estimates():
    log = make_log(bayview(seed=8, laps=1))
    nav = run_onboard(log)
    from fleetplan.nav.onboard import config_for_log
    filt = OnboardFilter(config_for_log(log), origin=log.origin)
    got = {}
    for ev in log_events(log):
        row = dict(ev.row)
        if row["t"] == -math.inf:
            row["t"] = 0.0  # the agent hears of fixed transponders as ordinary readings
        filt.process(SensorReading(ev.stream, row))
        est = filt.estimate()
        if est is not None and ev.stream != "imu":
            got[est.t] = (est.north_m, est.east_m, est.heading_deg)   # after all readings at t
    for t, n, e, h in zip(nav["t"][::50], nav["north_m"][::50], nav["east_m"][::50],
                          nav["heading_deg"][::50]):
        assert got[t] == pytest.approx((n, e, h), abs=1e-9)


def test_predict_returns_a_new_state_and_leaves_the_old_one_alone():
    cfg = OnboardConfig()
    s0 = initial_state(0.0, math.radians(90.0), cfg, pos_sigma_m=1.0)
    x0, p0 = s0.x.copy(), s0.P.copy()
    s1 = predict(s0, 2.0, Controls(speed_mps=1.5), cfg)
    assert np.array_equal(s0.x, x0) and np.array_equal(s0.P, p0)
    assert s1.t == 2.0
    assert s1.x[1] == pytest.approx(3.0)      # 1.5 m/s east for 2 s (eq. 15)
    assert s1.P[0, 0] > s0.P[0, 0]
    s2, gate = update_range(s1, 10.0, (0.0, 13.0, 0.0), 0.0, Controls(speed_mps=1.5), cfg)
    assert gate.accepted
    assert np.array_equal(s1.x, predict(s0, 2.0, Controls(speed_mps=1.5), cfg).x)


def test_one_step_is_cheap():
    import time
    cfg = OnboardConfig()
    st = initial_state(0.0, 1.0, cfg, pos_sigma_m=1.0, has_gyro=True)
    u = Controls(1.5, 1.0, 0.01, True)
    from fleetplan.nav.onboard import update_compass
    t0 = time.perf_counter()
    for _ in range(2000):
        st = predict(st, 0.25, u, cfg)
        st, _ = update_compass(st, 1.0, 0.01, cfg)
    per_step_us = (time.perf_counter() - t0) / 2000 * 1e6
    assert per_step_us < 200   # generous on a shared machine; the benchmark measures ~25 µs


def test_estimate_at_a_later_time_propagates_without_changing_the_filter():
    log = make_log(bayview(seed=9, laps=1))
    from fleetplan.nav.onboard import config_for_log
    filt = OnboardFilter(config_for_log(log), origin=log.origin)
    events = [e for e in log_events(log) if e.row["t"] <= 100.0]
    for ev in events:
        row = dict(ev.row)
        row["t"] = max(row["t"], 0.0)
        filt.process(SensorReading(ev.stream, row))
    now = filt.estimate()
    ahead = filt.estimate(now.t + 1.0)
    assert filt.estimate() == now
    assert ahead.t == pytest.approx(now.t + 1.0)
    moved = math.hypot(ahead.north_m - now.north_m, ahead.east_m - now.east_m)
    assert moved == pytest.approx(now.speed_mps * 1.0, rel=0.05)
