"""The agent's model of the ship from its late, noisy reports (ShipFit)."""

import math

import numpy as np

from fleetplan.agent.agent import ShipFit


def _reports(fit, t_end, *, speed=2.5, turn_dps=0.0, noise_m=0.5, every_s=5.0, seed=0, t0=0.0):
    rng = np.random.default_rng(seed)
    r = math.radians(turn_dps)
    for t in np.arange(t0, t_end + 1e-9, every_s):
        h = r * t
        if r:
            n, e = speed * math.sin(h) / r, speed * (1 - math.cos(h)) / r
        else:
            n, e = speed * t, 0.0
        fit.add(float(t), n + noise_m * rng.standard_normal(), e + noise_m * rng.standard_normal(),
                math.degrees(h) % 360.0 + 0.2 * rng.standard_normal())
    return r


def test_a_turning_ship_is_carried_forward_along_its_turn():
    errors = []
    for seed in range(5):
        fit = ShipFit(window_s=25.0, max_gap_s=60.0)
        r = _reports(fit, 200.0, turn_dps=1.0, seed=seed)
        t = 210.0                                    # 10 s after the last report, as a late report leaves it
        n, e, _ = fit.predict(t)
        tn, te = 2.5 * math.sin(r * t) / r, 2.5 * (1 - math.cos(r * t)) / r
        assert fit.steady
        errors.append(math.hypot(n - tn, e - te))
    # a straight line from the last report would be off by the turn's sagitta over 10 s,
    # v^2/R * t^2/2 ~ 2.2 m, plus its heading's lever; the turn model only by the noise
    # (0.5 m reports, its speed error over 10 s)
    assert np.mean(errors) < 1.0 and max(errors) < 1.5


def test_a_ship_that_stops_is_no_longer_trusted_until_its_reports_agree_again():
    fit = ShipFit(window_s=25.0, max_gap_s=60.0)
    _reports(fit, 100.0)
    assert fit.fit() is not None and fit.steady
    for t in (105.0, 110.0):                         # stopped dead where it was at 100 s
        fit.add(t, 250.0, 0.0, 0.0)
        fit.fit()
    assert not fit.steady
    for t in (115.0, 120.0, 125.0):
        fit.add(t, 250.0, 0.0, 0.0)
    _, n, e, _, v = fit.fit()
    assert fit.steady and abs(v) < 0.1 and abs(n - 250.0) < 0.5
