"""The heading-dependent swing over the calibration circle: a heading effect, not sensor noise."""

import numpy as np
from scipy.signal import lfilter

from fleetplan import magcal

RATE_HZ = 50.0


def circle(turns=1.5, duration_s=100.0):
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    return t, np.mod(360.0 * turns * t / duration_s, 360.0)


def fluxgate_flicker(n, rng, sigma_nT=13.0, tau_s=0.8):
    """First-order Gauss-Markov noise, the slow part of a fluxgate's noise (and the simulator's)."""
    a = np.exp(-1.0 / (RATE_HZ * tau_s))
    return lfilter([1.0], [1.0, -a], rng.standard_normal(n) * sigma_nT * np.sqrt(1 - a * a))


def test_swing_recovers_a_hard_and_soft_iron_deviation_curve():
    _, h = circle()
    r = np.radians(h)
    dev = 12.0 * np.cos(r - 0.4) + 8.0 * np.sin(2 * r)       # first and second harmonic
    grid = np.radians(np.arange(0.0, 360.0, 0.1))
    peak = np.max(np.abs(12.0 * np.cos(grid - 0.4) + 8.0 * np.sin(2 * grid)))
    assert abs(magcal.heading_swing(h, dev + 5000.0) - peak) < 0.5   # a constant is not a swing


def test_swing_of_a_tight_peak_at_one_heading_is_not_lost():
    _, h = circle()
    dev = 40.0 * np.exp(-0.5 * (((h - 90.0 + 180.0) % 360.0 - 180.0) / 25.0) ** 2)
    # a 40 nT bump 50 degrees wide: the fourth-order curve keeps most of it
    assert magcal.heading_swing(h, dev) > 20.0


def test_slow_sensor_noise_alone_does_not_read_as_a_heading_swing():
    t, h = circle()
    rng = np.random.default_rng(7)
    harmonic, binned = [], []
    for _ in range(40):
        noise = fluxgate_flicker(t.size, rng)
        harmonic.append(magcal.heading_swing(h, noise))
        binned.append(magcal.heading_swing_binned(h, noise))
    # 10-degree bin means of a one-minute circle keep most of 13 nT of slow noise: their peak
    # is ~20 nT with no heading effect at all; the deviation curve averages it down
    assert np.median(binned) > 15.0
    assert np.percentile(harmonic, 95) < 16.0
    assert np.median(harmonic) < 0.6 * np.median(binned)


def test_swing_is_evaluated_only_at_headings_flown():
    _, h = circle(turns=0.5)            # half a circle: 0-180 degrees
    r = np.radians(h)
    dev = 10.0 * np.cos(r)
    s = magcal.heading_swing(h, dev)
    assert np.isfinite(s) and s < 14.0  # no extrapolation into the unflown half
