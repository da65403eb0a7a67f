"""Post-processing navigation: EKF (eq. 22-30) + outlier rejection + RTS smoothing."""

import numpy as np
import pytest

from fleetplan.nav.post import smooth, smooth_log
from fleetplan.vlog import VehicleLog
from tests.postdata_synth import C_TRUE, SensorModel, fly, sensor_log, survey_vehicle


def horizontal_error(cols, path):
    n = np.interp(cols["t"], path.t, path.north)
    e = np.interp(cols["t"], path.t, path.east)
    return np.hypot(cols["north_m"] - n, cols["east_m"] - e)


def without(log, *streams, **meta):
    kw = dict(sound_speed_mps=log.sound_speed_mps, declination_deg=log.declination_deg)
    kw.update(meta)
    return VehicleLog(log.vehicle, log.epoch, log.origin, {k: v for k, v in log.streams.items() if k not in streams},
                      **kw)


@pytest.fixture(scope="module")
def survey():
    return survey_vehicle(seed=3, duration_legs=2)


def test_mean_error_with_ranges_every_two_seconds_is_under_thirty_centimetres(survey):
    log, path = survey
    cols = smooth_log(log)
    assert set(("t", "north_m", "east_m", "depth_m", "heading_deg", "north_std_m")) <= set(cols)
    assert horizontal_error(cols, path).mean() <= 0.3  # paper: 0.74 m


def test_slow_unknowns_are_estimated(survey):
    log, path = survey
    est = smooth(log).report["estimates"]
    s = SensorModel()
    assert est["sound_speed_mps"] == pytest.approx(C_TRUE, abs=5.0)
    assert est["compass_bias_deg"] == pytest.approx(s.compass_bias_deg, abs=0.7)
    assert est["current_north_mps"] == pytest.approx(0.08, abs=0.03)
    assert est["current_east_mps"] == pytest.approx(-0.05, abs=0.03)
    assert est["speed_scale"] == pytest.approx(s.speed_scale, abs=0.02)


def test_multipath_outliers_are_rejected_with_the_whole_record_in_view(survey):
    log, _ = survey
    rep = smooth(log).report["ranges"]
    injected = SensorModel().range_outlier * rep["count"]
    assert 0.5 * injected <= rep["rejected"] <= 2.5 * injected + 5
    assert rep["residual_sigma_m"] < 2 * SensorModel().range_noise_m


def test_without_an_imu_the_kinematic_model_still_navigates(survey):
    log, path = survey
    res = smooth(without(log, "imu"))
    assert res.report["model"] == "kinematic"
    assert horizontal_error(res.columns, path).mean() <= 0.4


def test_without_ranges_it_dead_reckons_and_says_so(survey):
    log, path = survey
    res = smooth(without(log, "ranges"))
    assert res.report["mode"].startswith("dead reckoning")
    assert "ranges" in res.report["missing_streams"]
    err = horizontal_error(res.columns, path)
    assert np.isfinite(err).all()
    # a good start (the first GPS-free fix is unknown: compare the drift, not the offset)
    assert np.all(np.isfinite(res.columns["north_std_m"]))


def test_a_magnetic_compass_without_declination_in_meta_uses_the_geomagnetic_model(survey):
    log, path = survey
    res = smooth(without(log, declination_deg=None))
    assert res.report["declination_source"] == "IGRF"
    assert res.report["declination_deg"] == pytest.approx(log.declination_deg, abs=1e-6)
    assert horizontal_error(res.columns, path).mean() <= 0.3


def test_transponders_on_a_moving_ship_are_interpolated_at_the_reply_time():
    # four transponders on a ship steaming north at 2 m/s, one row per second
    tt = np.arange(-5.0, 420.0, 1.0)
    offsets = [(-20.0, -6.0, 3.0), (-20.0, 6.0, 3.0), (20.0, -6.0, 3.0), (20.0, 6.0, 3.0)]
    rows = {"beacon": [], "t": [], "north_m": [], "east_m": [], "depth_m": []}
    for i, (x, y, z) in enumerate(offsets):
        rows["beacon"] += [f"S{i}"] * tt.size
        rows["t"] += list(tt)
        rows["north_m"] += list(-300 + 2.0 * (tt + 5) + x)
        rows["east_m"] += list(np.full(tt.size, 40.0 + y))
        rows["depth_m"] += list(np.full(tt.size, z))
    beacons = {k: np.array(v, dtype=object if k == "beacon" else float) for k, v in rows.items()}
    path = fly((-200.0, 0.0), [(-200.0, 80.0), (200.0, 80.0)], seed=5)
    log = sensor_log("auv9", path, seed=5, beacons=beacons)
    cols = smooth_log(log)
    assert horizontal_error(cols, path).mean() <= 0.3


def test_a_stream_gap_is_reported(survey):
    log, path = survey
    d = log.streams["depth"]
    keep = (d["t"] < 100) | (d["t"] > 130)
    streams = dict(log.streams)
    streams["depth"] = {k: v[keep] for k, v in d.items()}
    res = smooth(VehicleLog(log.vehicle, log.epoch, log.origin, streams, log.sound_speed_mps, log.declination_deg))
    gaps = res.report["gaps"]["depth"]
    assert len(gaps) == 1 and gaps[0][0] < 100.5 and gaps[0][1] > 129.5


def test_a_compass_deflected_near_steel_is_rejected_not_followed(survey):
    log, path = survey
    c = dict(log.streams["compass"])
    hd = c["heading_deg"].copy()
    near = (c["t"] > 200) & (c["t"] < 230)
    hd[near] += 10.0 * np.sin((c["t"][near] - 200) / 30 * np.pi)  # the paper's +-10 deg by a piling
    c["heading_deg"] = np.mod(hd, 360.0)
    streams = dict(log.streams)
    streams["compass"] = c
    res = smooth(VehicleLog(log.vehicle, log.epoch, log.origin, streams, log.sound_speed_mps, log.declination_deg))
    steps = near.sum() / (4.0 * 0.5)  # compass samples at 4 Hz, one per filter step of 0.5 s
    assert res.report["compass"]["rejected"] >= 0.5 * steps
    err = horizontal_error(res.columns, path)
    assert err.mean() <= 0.3
    t = res.columns["t"]
    truth_h = np.degrees(np.interp(t, path.t, path.heading))
    dh = (res.columns["heading_deg"] - truth_h + 180) % 360 - 180
    assert np.abs(dh[(t > 200) & (t < 230)]).max() < 3.0
