"""The paper's navigation figures on the synthetic Bayview course (issue 6 targets).

Paper (section V.C): on-board EKF mean error 1.84 m with ranges every 30 s. Targets: <= 1.0 m
with ranges every 30 s and <= 0.5 m with ranges every 2 s, every error source on at once
(current, RPM scale, compass bias, sound speed, 5 % dropped replies). The benchmark
(tests/bench/bench_onboard_nav.py) runs more seeds and the simulator's logs.
"""

import numpy as np
import pytest

from fleetplan.nav.onboard import run_onboard
from tests.navlog_synth import bayview, horizontal_error, make_log


@pytest.mark.parametrize("interval_s, target_m", [(30.0, 1.0), (2.0, 0.5)])
def test_mean_horizontal_error_meets_the_target_on_every_seed(interval_s, target_m):
    means = []
    for seed in range(3):
        s = bayview(seed=seed, range_interval_s=interval_s)
        log = make_log(s)
        means.append(horizontal_error(run_onboard(log), log, t_min=s.surface_s).mean())
    assert max(means) <= target_m, means
    assert np.median(means) <= target_m
