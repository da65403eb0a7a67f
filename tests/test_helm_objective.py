"""The helm's solver finds the same best decision as enumerating the whole heading x speed grid."""

import numpy as np
import pytest

from behaviors.objective import Domain, Objective, solve, zaic_leq, zaic_peak

DOM = Domain(max_speed_mps=2.0, speed_step_mps=0.05, max_depth_m=50.0)


def brute(objs):
    n_h, n_s = len(DOM.heading_deg), len(DOM.speed_mps)
    total = np.zeros((n_h, n_s))
    for o in objs:
        if o.heading is not None:
            total += o.pwt * o.heading[:, None]
        if o.speed is not None:
            total += o.pwt * o.speed[None, :]
        if o.hs is not None:
            full = np.repeat(np.repeat(o.hs, DOM.hs_heading_cell, 0), DOM.hs_speed_cell, 1)[:, :n_s]
            total += o.pwt * full
    return total.max()


@pytest.mark.parametrize("seed", range(5))
def test_coupled_solution_is_the_grid_optimum(seed):
    rng = np.random.default_rng(seed)
    objs = [Objective(pwt=100, heading=zaic_peak(DOM.heading_deg, rng.uniform(0, 360), 0, 180, 50, wrap=360),
                      speed=zaic_peak(DOM.speed_mps, rng.uniform(0, 2), 0.2, 1.0)),
            Objective(pwt=300, hs=rng.uniform(0, 100, (DOM.n_hc, DOM.n_sc))),
            Objective(pwt=50, heading=rng.uniform(0, 100, len(DOM.heading_deg)))]
    sol = solve(DOM, objs)
    assert sol.utility == pytest.approx(brute(objs), rel=1e-12)
    # and the reported decision attains it
    hi = int(round(sol.heading_deg)) % 360
    si = int(round(sol.speed_mps / DOM.speed_step_mps))
    val = sum(o.pwt * ((o.heading[hi] if o.heading is not None else 0) + (o.speed[si] if o.speed is not None else 0)
                       + (o.hs[hi // DOM.hs_heading_cell, si // DOM.hs_speed_cell] if o.hs is not None else 0))
              for o in objs)
    assert val == pytest.approx(sol.utility, rel=1e-12)


def test_separable_variables_are_solved_independently():
    objs = [Objective(pwt=100, depth=zaic_peak(DOM.depth_m, 12.0, 1, 10)),
            Objective(pwt=200, depth=zaic_leq(DOM.depth_m, 8.0, 2)),
            Objective(pwt=100, heading=zaic_peak(DOM.heading_deg, 355.0, 0, 90, wrap=360))]
    sol = solve(DOM, objs)
    assert sol.heading_deg == 355.0 and sol.speed_mps is None
    # MaxDepth at pwt 200 wins over ConstantDepth at 100: the best depth is at the limit
    assert 8.0 <= sol.depth_m <= 9.0


def test_heading_peak_wraps_through_north():
    u = zaic_peak(DOM.heading_deg, 359.0, 0, 10, 0, wrap=360)
    assert u[359] == 100.0 and u[4] > 0 and u[9] == 0.0
