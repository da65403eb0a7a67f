"""The on-board filter is causal: the estimate at t uses only readings stamped up to t."""

import numpy as np
import pytest

from fleetplan.nav.onboard import NAV_COLUMNS, run_onboard
from tests.navlog_synth import Ship, bayview, cut, make_log


@pytest.mark.parametrize("t_cut", [45.3, 151.0, 300.0])
def test_a_log_cut_at_T_gives_the_same_estimates_up_to_T(t_cut):
    # fixed and ship-borne transponders, multipath, the ship's reports at 1 Hz: everything
    # that could tempt a filter to look ahead
    log = make_log(bayview(seed=11, ship=Ship(), multipath_prob=0.2, range_interval_s=2.0))
    full = run_onboard(log)
    part = run_onboard(cut(log, t_cut))
    n = len(part["t"])
    assert n > 0 and part["t"][-1] <= t_cut
    for c in NAV_COLUMNS:
        assert np.array_equal(full[c][:n], part[c]), c   # exactly, not approximately
