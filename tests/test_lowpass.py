"""The paper's magnetometer lowpass: fifth-order Chebyshev II at 5 Hz, zero phase, gap-aware."""

import numpy as np
from scipy import signal

from fleetplan import lowpass


def test_zero_phase_response_is_one_db_down_at_five_hz():
    sos = lowpass.design(50.0)
    _, h = signal.sosfreqz(sos, worN=[5.0], fs=50.0)
    # sosfiltfilt applies the filter twice: the squared magnitude is what the data see
    assert abs(40 * np.log10(abs(h[0])) - (-1.0)) < 0.01


def test_stopband_attenuates_vibration_by_at_least_forty_db():
    fs = 100.0
    t = np.arange(0, 20, 1 / fs)
    x = np.sin(2 * np.pi * 25.0 * t)
    y = lowpass.lowpass(t, x)
    assert np.std(y[200:-200]) < 0.01 * np.std(x)


def test_slow_signal_passes_without_delay():
    fs = 20.0
    t = np.arange(0, 60, 1 / fs)
    x = 1000 * np.sin(2 * np.pi * 0.2 * t)  # a ship's signature is slower than this
    y = lowpass.lowpass(t, x)
    assert np.max(np.abs(y - x)) < 1.0  # nT: no lag, no loss


def test_no_ringing_across_a_recording_gap():
    fs = 20.0
    t1 = np.arange(0, 10, 1 / fs)
    t2 = np.arange(15, 25, 1 / fs)
    t = np.concatenate([t1, t2])
    x = np.concatenate([np.full(t1.size, 50_000.0), np.full(t2.size, 52_000.0)])  # a jump across the gap
    y = lowpass.lowpass(t, x)
    assert np.allclose(y[: t1.size], 50_000.0, atol=1e-6)
    assert np.allclose(y[t1.size:], 52_000.0, atol=1e-6)


def test_short_segments_are_kept_not_dropped():
    t = np.array([0.0, 0.05, 0.1, 5.0, 5.05])
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    y = lowpass.lowpass(t, x)
    assert np.array_equal(y, x)


def test_saturated_and_flat_lined_samples_are_flagged_and_left_out():
    rng = np.random.default_rng(0)
    n = 400
    t = np.arange(n) / 20.0
    b = 20_000 + rng.normal(0, 10, (n, 3))
    b[100:110, 0] = 100_000.0          # clipped at the range
    b[200:220, 1] = b[200, 1]          # stuck channel
    bad = lowpass.saturated(b)
    assert bad[100:110].all() and bad[200:220].all()
    assert bad.sum() == 30
    y = lowpass.lowpass(t, b, exclude=bad)
    assert np.isnan(y[bad]).all()
    assert np.isfinite(y[~bad]).all()
    assert np.abs(y[~bad] - 20_000).max() < 50


def test_sample_rate_below_the_corner_leaves_data_unfiltered():
    t = np.arange(0, 10, 0.1)  # 10 Hz: Nyquist is the corner
    x = np.sin(t)
    assert np.array_equal(lowpass.lowpass(t, x), x)


def test_reported_ship_positions_are_smoothed_through_a_turn():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 400.0, 1.0)
    truth = 200.0 * np.sin(t / 120.0)         # a ship turning on a 200 m radius at 1.7 m/s
    noisy = truth + rng.normal(0, 0.5, t.size)  # GPS
    smooth = lowpass.smooth_positions(t, noisy, 40.0)
    assert np.std(smooth - truth) < 0.2
