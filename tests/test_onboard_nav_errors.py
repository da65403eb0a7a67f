"""The on-board EKF against each real error source, one at a time, on the Bayview course.

Each run is the synthetic Bayview course (missions/bayview, three laps, ranges every 30 s unless
said) with every error switched off but the one under test; the tolerances are what a survey
needs (the paper's +-1 m) and what the error's size makes visible. `paper_config()` is the
paper's 4-state filter in the same code (added states pinned, no gates), to show each error
matters.
"""

from dataclasses import replace

import numpy as np
import pytest

from fleetplan.nav.onboard import OnboardConfig, paper_config, run_onboard
from tests.navlog_synth import Ship, bayview, clean, horizontal_error, make_log

SEEDS = (0, 1)


def fly(synth, cfg=None):
    log = make_log(synth)
    nav = run_onboard(log, cfg)
    return nav, log, horizontal_error(nav, log, t_min=synth.surface_s)


@pytest.mark.parametrize("seed", SEEDS)
def test_water_current_is_estimated_and_does_not_drag_the_position(seed):
    s = replace(clean(bayview(seed=seed)), current_mps=(0.15, -0.10))
    nav, _, err = fly(s)
    assert nav["current_north_mps"][-1] == pytest.approx(0.15, abs=0.02)
    assert nav["current_east_mps"][-1] == pytest.approx(-0.10, abs=0.02)
    assert err.mean() < 0.5
    _, _, err_paper = fly(s, paper_config())
    assert err_paper.mean() > 3 * err.mean()   # 0.18 m/s over 30 s gaps is metres


@pytest.mark.parametrize("seed", SEEDS)
def test_rpm_speed_scale_error_is_estimated(seed):
    s = replace(clean(bayview(seed=seed)), speed_scale=1.08)
    nav, _, err = fly(s)
    assert nav["speed_scale"][-1] == pytest.approx(1.08, abs=0.01)
    assert err.mean() < 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_compass_bias_is_estimated(seed):
    s = replace(clean(bayview(seed=seed)), compass_bias_deg=3.0)
    nav, log, err = fly(s)
    assert nav["compass_bias_deg"][-1] == pytest.approx(3.0, abs=0.4)
    assert err.mean() < 0.5
    tru = log.streams["truth"]
    late = nav["t"] > 200
    herr = (nav["heading_deg"][late] - np.interp(nav["t"][late], tru["t"], tru["heading_deg"])
            + 180) % 360 - 180
    assert np.abs(herr).mean() < 0.5   # true heading, declination from meta.json applied


@pytest.mark.parametrize("seed", SEEDS)
def test_sound_speed_error_is_estimated_as_a_range_scale(seed):
    s = replace(clean(bayview(seed=seed)), range_scale=1.01)   # every range 1 % long
    nav, _, err = fly(s)
    assert nav["range_scale"][-1] == pytest.approx(1.01, abs=0.002)
    assert err.mean() < 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_half_the_replies_dropped_still_navigates_within_a_metre(seed):
    s = replace(clean(bayview(seed=seed)), drop_prob=0.5)
    nav, _, err = fly(s)
    assert nav["_stats"]["range_used"] < 0.7 * 4 * 16   # about half of 4 replies x 16 pings
    assert err.mean() < 1.0


@pytest.mark.parametrize("seed", SEEDS)
def test_multipath_outliers_under_poor_geometry_are_rejected(seed):
    # only the two transponders on the north side answer, 30 % of replies 3-8 m long
    s = replace(clean(bayview(seed=seed)), beacons_heard=("T1", "T2"), multipath_prob=0.3,
                range_interval_s=2.0)
    nav, _, err = fly(s)
    assert nav["_stats"]["range_rejected_long"] > 50
    assert err.mean() < 0.5
    _, _, err_ungated = fly(s, replace(OnboardConfig(), range_long_sigma=np.inf,
                                       range_short_sigma=np.inf))
    assert err_ungated.mean() > 2 * err.mean()


@pytest.mark.parametrize("seed", SEEDS)
def test_transponders_on_a_moving_ship_are_looked_up_at_the_reply_time(seed):
    s = replace(clean(bayview(seed=seed)), ship=Ship(), beacons_heard=("S1", "S2", "S3"),
                range_interval_s=10.0)
    nav, _, err = fly(s)
    assert nav["_stats"]["range_used"] > 100
    assert err.mean() < 0.6


def test_ranging_to_the_ship_as_if_it_stood_still_does_worse():
    s = replace(clean(bayview(seed=0)), ship=Ship(), beacons_heard=("S1", "S2", "S3"),
                range_interval_s=10.0)
    log = make_log(s)
    b = log.streams["beacons"]
    first = {}
    for i, (bid, t) in enumerate(zip(b["beacon"], b["t"])):
        first.setdefault(bid, i)
    frozen = {c: v[sorted(first.values())] for c, v in b.items()}   # each at its first report
    log_frozen = replace(log, streams={**log.streams, "beacons": frozen})
    moving = horizontal_error(run_onboard(log), log, s.surface_s).mean()
    standing = horizontal_error(run_onboard(log_frozen), log, s.surface_s).mean()
    assert standing > 5 * moving


@pytest.mark.parametrize("seed", SEEDS)
def test_compass_deviation_near_the_ship_is_not_believed(seed):
    # a slow ship whose track crosses the course: the vehicle passes within metres of it
    s = replace(clean(bayview(seed=seed)),
                ship=Ship(start=(-40.0, -30.0), speed_mps=0.2, deviation_deg=10.0),
                range_interval_s=30.0)
    log = make_log(s)
    tru = log.streams["truth"]

    def heading_error_near_ship(cfg):
        nav = run_onboard(log, cfg)
        t = nav["t"]
        se = s.ship.start[1] + s.ship.speed_mps * t        # ship heads east
        near = np.hypot(np.interp(t, tru["t"], tru["north_m"]) - s.ship.start[0],
                        np.interp(t, tru["t"], tru["east_m"]) - se) < s.ship.deviation_radius_m
        herr = (nav["heading_deg"] - np.interp(t, tru["t"], tru["heading_deg"]) + 180) % 360 - 180
        return np.abs(herr[near]).mean(), nav

    ours, nav = heading_error_near_ship(None)
    believing, _ = heading_error_near_ship(paper_config())
    assert nav["_stats"]["compass_ship_distrusted"] > 0
    assert ours < 1.0
    assert believing > 2 * ours


def test_a_total_field_anomaly_alone_marks_the_compass_distrusted():
    # the paper's 4 Hz sensor set plus a magnetometer, no ship transponders: only the measured
    # field says the ship is near. (Without a gyro nothing else knows the heading, so the
    # deviation still reaches it; the inflation keeps it from the bias state.)
    s = replace(clean(bayview(seed=2)),
                ship=Ship(start=(-40.0, -30.0), speed_mps=0.2, deviation_deg=10.0),
                beacons_heard=("T1", "T2", "T3", "T4"), imu=False)
    log = make_log(s)
    b = log.streams["beacons"]
    fixed_only = {c: v[np.char.startswith(b["beacon"].astype(str), "T")] for c, v in b.items()}
    log = replace(log, streams={**log.streams, "beacons": fixed_only})
    nav = run_onboard(log)
    assert nav["_stats"]["compass_field_distrusted"] > 0
    assert "compass_ship_distrusted" not in nav["_stats"]
    assert np.abs(nav["compass_bias_deg"]).max() < 1.0
    assert horizontal_error(nav, log, s.surface_s).mean() < 0.6


@pytest.mark.parametrize("seed", SEEDS)
def test_frequent_multipath_with_sparse_pings_keeps_within_a_metre(seed):
    # 40 % of replies several metres long, a ping every 30 s, every other error on as well:
    # each ping's direct replies are taken first, the reflected ones judged against them
    s = bayview(seed=seed, multipath_prob=0.4)
    nav, _, err = fly(s)
    assert nav["_stats"]["range_rejected_long"] > 10
    assert err.mean() < 1.0
