"""Magnetometer calibration (paper V.A): constant magnitude over the circle, aligned with the body."""

import numpy as np
import pytest

from fleetplan import lowpass, magcal
from tests.postdata_synth import SensorModel, ambient_drift_nT, earth_field, survey_vehicle


@pytest.fixture(scope="module")
def vehicle():
    log, path = survey_vehicle(seed=2, duration_legs=2, circle_s=80.0)
    tr = np.arange(0.0, path.t[-1] + 1.0, 1.0)
    ref = (tr, np.linalg.norm(earth_field()) + ambient_drift_nT(tr))
    return log, path, ref


def calibrated_total(log, cal):
    m = log.streams["mag"]
    raw = np.column_stack([m["bx_nT"], m["by_nT"], m["bz_nT"]])
    return m["t"], np.linalg.norm(cal.apply(lowpass.lowpass(m["t"], raw)), axis=1)


def test_the_calibration_circle_is_found_from_the_heading_record(vehicle):
    log, path, _ = vehicle
    c = log.streams["compass"]
    span = magcal.find_circle(c["t"], c["heading_deg"], log.streams["depth"]["t"], log.streams["depth"]["depth_m"])
    circle_end = path.legs[1][0]
    assert span is not None
    # it may run on while the vehicle keeps turning the same way onto its course
    assert span[0] < 5.0 and 35.0 < span[1] <= circle_end + 15.0


def test_a_circle_is_found_through_a_noisy_compass():
    # a real fluxgate compass at 10 Hz jitters by degrees from sample to sample while the
    # vehicle turns at 6 deg/s: the turn is one way at the scale of seconds, not of samples
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 120.0, 0.1)
    truth = 40.0 + np.clip(t - 20.0, 0.0, 70.0) * 6.0            # straight, one 420 deg turn, straight
    noisy = (truth + rng.normal(0.0, 2.0, t.size)) % 360.0
    span = magcal.find_circle(t, noisy, t, np.full(t.size, 8.0))
    assert span is not None
    assert 15.0 < span[0] < 25.0 and 75.0 < span[1] < 95.0


def test_heading_swing_over_the_circle_is_under_25_nT(vehicle):
    log, _, ref = vehicle
    cal = magcal.calibrate_log(log, reference=ref)
    assert cal.raw_swing_nT > 300          # the AUV's own iron: hundreds of nT, as in the paper
    assert cal.swing_nT <= 25.0            # paper, uncalibrated: -475 nT
    assert cal.residual_nT <= 15.0


def test_total_field_on_straight_runs_has_under_25_nT_std(vehicle):
    log, path, ref = vehicle
    cal = magcal.calibrate_log(log, reference=ref)
    t, tot = calibrated_total(log, cal)
    truth = np.linalg.norm(earth_field()) + ambient_drift_nT(t)
    rate = np.abs(np.gradient(np.unwrap(path.heading), path.t))
    straight = np.interp(t, path.t, rate) < np.radians(0.5)
    straight &= t > cal.t_span[1] + 5
    assert straight.sum() > 1000
    assert np.std(tot[straight] - truth[straight]) <= 25.0    # paper: 21 nT


def test_reference_magnetometer_fixes_the_absolute_scale(vehicle):
    log, _, ref = vehicle
    cal = magcal.calibrate_log(log, reference=ref)
    assert cal.field_source == "reference magnetometer"
    assert cal.field_nT == pytest.approx(np.linalg.norm(earth_field()), abs=30)


def test_a_level_circle_reports_its_poorly_excited_vertical_axis(vehicle):
    log, _, ref = vehicle
    cal = magcal.calibrate_log(log, reference=ref)
    assert "z" in cal.poorly_excited
    assert any("poorly excited" in n for n in cal.notes)


def test_full_attitude_excitation_recovers_gain_and_offset():
    rng = np.random.default_rng(4)
    n = 1500
    roll = rng.uniform(-40, 40, n)
    pitch = rng.uniform(-40, 40, n)
    heading = rng.uniform(0, 360, n)
    b_ned = np.array([17000.0, 4000.0, 51000.0])
    body = magcal.body_field(b_ned, roll, pitch, heading)
    S = np.array(SensorModel().mag_soft)
    off = np.array(SensorModel().mag_offset_nT)
    raw = body @ S.T + off + rng.normal(0, 5, body.shape)
    # the magnitude known as a reference magnetometer knows it
    cal = magcal.fit(raw, np.linalg.norm(b_ned), attitude=(roll, pitch, heading), field_dir_ned=b_ned,
                     field_sigma_frac=0.0005)
    assert np.allclose(cal.gain, np.linalg.inv(S), atol=2e-3)
    assert np.allclose(cal.offset, off, atol=20.0)
    assert cal.poorly_excited == ()
    assert cal.alignment_residual_nT < 50


def test_alignment_rotates_calibrated_axes_onto_the_body_frame():
    rng = np.random.default_rng(5)
    n = 800
    roll, pitch, heading = rng.uniform(-30, 30, n), rng.uniform(-30, 30, n), rng.uniform(0, 360, n)
    b_ned = np.array([18000.0, -3000.0, 50000.0])
    body = magcal.body_field(b_ned, roll, pitch, heading)
    a = np.radians(10.0)  # sensor mounted 10 degrees off about z
    Rm = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    raw = body @ Rm.T
    # the magnitude known as a reference magnetometer knows it
    cal = magcal.fit(raw, np.linalg.norm(b_ned), attitude=(roll, pitch, heading), field_dir_ned=b_ned,
                     field_sigma_frac=0.0005)
    assert cal.rotation_deg == pytest.approx(10.0, abs=0.1)
    assert np.allclose(cal.apply(raw), body, atol=5.0)


def test_calibration_json_round_trips(vehicle):
    log, _, ref = vehicle
    cal = magcal.calibrate_log(log, reference=ref)
    back = magcal.MagCalibration.from_json(cal.to_json())
    assert np.allclose(back.gain, cal.gain) and np.allclose(back.offset, cal.offset)
    assert set(("gain", "offset", "residual_nT")) <= set(cal.to_json())
