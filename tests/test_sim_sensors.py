"""Sensors at the paper's rates and accuracies, with the errors real ones have."""

from __future__ import annotations

import numpy as np
import pytest

from fleetplan.vehicle_io import Actuators
from sim_stub.config import load_sim_config
from sim_stub.magnetics import fluxgate_decimate
from sim_stub.world import World

CALM = {"water": {"current_ne_mps": [0.0, 0.0], "tidal_amplitude_mps": 0.0}}


@pytest.fixture(scope="module")
def cruise():
    """Level cruise at 5 m, open loop, for 120 s."""
    w = World.single(config=load_sim_config(overrides=CALM), seed=7, depth_m=5.0, speed_mps=1.5,
                     heading_deg=45.0)
    w.drivers()["auv1"].command(Actuators(rpm=1500.0, elevator_rad=-0.005))
    w.run_until(120.0)
    return w


def test_streams_come_at_their_configured_rates(cruise):
    for stream, hz in (("compass", 4), ("attitude", 4), ("depth", 4), ("speed", 4), ("imu", 20), ("mag", 50)):
        t = cruise.stream("auv1", stream)["t"]
        assert abs(1.0 / np.median(np.diff(t)) - hz) < 1e-6, stream


def test_depth_error_is_within_the_papers_0_0879_m(cruise):
    d = cruise.stream("auv1", "depth")
    tr = cruise.stream("auv1", "truth")
    err = d["depth_m"] - np.interp(d["t"], tr["t"], tr["depth_m"])
    assert np.abs(err - err.mean()).std() < 0.0879
    assert 0.02 < err.std() < 0.07


def test_compass_reads_magnetic_heading_near_the_truth_away_from_steel(cruise):
    c = cruise.stream("auv1", "compass")
    tr = cruise.stream("auv1", "truth")
    true_h = np.interp(c["t"], tr["t"], tr["heading_deg"])
    dev = (c["heading_deg"] + cruise.declination_deg - true_h + 180) % 360 - 180
    assert abs(np.median(dev)) < 1.5          # bias + residual deviation + site offset
    assert dev.std() < 0.6                    # noise, +-0.5 deg class
    assert abs(cruise.declination_deg) > 5.0  # Bayview: ~15 deg east, so magnetic != true


def test_speed_from_rpm_carries_a_scale_error(cruise):
    s = cruise.stream("auv1", "speed")["speed_mps"]
    assert abs(np.mean(s) - 1.5) < 0.2
    assert np.mean(s) != pytest.approx(1.5, abs=1e-4)


def test_imu_measures_gravity_as_upward_specific_force_and_small_rates(cruise):
    imu = cruise.stream("auv1", "imu")
    assert abs(np.median(imu["az"]) + 9.80665) < 0.05
    assert np.abs(np.median(imu["wz"])) < np.radians(0.5)


def test_gps_only_at_the_surface():
    w = World.single(seed=3, depth_m=0.0, speed_mps=0.0)
    drv = w.drivers()["auv1"]
    drv.command(Actuators(rpm=1500.0, elevator_rad=0.1))     # dives away from the surface
    w.run_until(60.0)
    g = w.stream("auv1", "gps")
    tr = w.stream("auv1", "truth")
    depth_at_fix = np.interp(g["t"], tr["t"], tr["depth_m"])
    assert len(g["t"]) > 0 and depth_at_fix.max() < 0.3
    assert g["t"].max() < 30.0


def test_fluxgate_quantises_and_saturates_at_100000_nt():
    rng = np.random.default_rng(0)
    b = np.array([[120000.0, -150000.0, 1234.5]] * 1000)
    out = fluxgate_decimate(b, rng, n_avg=250, noise_nt=40.0, lsb_nt=200000 / 65536, range_nt=100000.0)
    assert out[:, 0].max() <= 100000.0 and out[:, 1].min() >= -100000.0
    step = (200000 / 65536) / 250
    assert np.allclose(np.round(out[:, 2] / step) * step, out[:, 2])


def test_decimation_averages_raw_noise_down_by_sqrt_n():
    rng = np.random.default_rng(1)
    b = np.zeros((20000, 3)) + 5000.0
    out = fluxgate_decimate(b, rng, n_avg=250, noise_nt=40.0, lsb_nt=3.05, range_nt=1e5)
    expected = np.hypot(40.0, 3.05 / np.sqrt(12)) / np.sqrt(250)
    assert abs(out.std() / expected - 1.0) < 0.05


def test_recording_gaps_leave_holes_in_the_mag_log():
    w = World.single(config=load_sim_config(overrides={"magnetometer": {"gaps": [[10.0, 14.0]]}}), seed=1)
    w.run_until(30.0)
    t = w.stream("auv1", "mag")["t"]
    assert not ((t >= 10.0) & (t < 14.0)).any() and (t > 14.0).any()
