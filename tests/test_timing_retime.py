"""Live re-timing: the ship will be 60 s late (or early) at its second gate."""

from __future__ import annotations

import time

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.timing import optimise, retime
from tests.timing_synthetic import make_case, make_spec


@pytest.fixture(scope="module")
def optimised():
    plan, track = make_case(n_vehicles=4)
    spec = make_spec(4)
    return optimise(plan, spec, track), spec


def _run_ins(v):
    return [w for w in v.waypoints if w.leg == "run_in"]


def _check(old, new, spec, t_now, delta, later):
    vmin, _, vmax = spec.fleet.speed_mps
    for a, b in zip(old.vehicles, new.vehicles):
        # every remaining run-in: same place, moved by the ship's delay, at the same speed
        for ra, rb in zip(_run_ins(a), _run_ins(b)):
            shift = delta if ra.pass_index in later else 0.0
            assert rb.t == pytest.approx(ra.t + shift, abs=1e-6)
            assert (rb.north, rb.east, rb.depth, rb.speed) == (ra.north, ra.east, ra.depth, ra.speed)
        # what was flown before t_now is untouched
        assert [w for w in a.waypoints if w.t < t_now] == [w for w in b.waypoints if w.t < t_now]
        arr = b.arrays()
        dt = np.diff(arr["t"])
        assert np.all(dt > 0)
        flown = np.sqrt(np.diff(arr["north"]) ** 2 + np.diff(arr["east"]) ** 2 + np.diff(arr["depth"]) ** 2) / dt
        assert flown.min() >= vmin - 1e-6, "a vehicle would have to stop"
        assert flown.max() <= vmax + 1e-6
        assert np.max(np.abs(flown - arr["speed"][:-1])) < 1e-6
    # the ship is re-timed with the vehicles: every grid point is still measured where planned
    from fleetplan.intercept import ship_frame
    assert np.all(np.diff(new.ship_track.t) > 0)
    for g in new.grid[::25]:
        n, e, _ = new.vehicle(g.vehicle).position_at(np.array([g.t]))
        x, y = ship_frame(new.ship_track, np.array([g.t]), n, e)
        assert np.hypot(x[0] - g.x, y[0] - g.y) < 0.25


@pytest.mark.parametrize("delta", [60.0, -60.0, 150.0])
def test_ship_late_or_early_at_second_gate_keeps_every_run_in(optimised, delta):
    plan, spec = optimised
    p1 = plan.passes[1]
    t_now = plan.passes[0].t_gate + 30.0          # during pass 0's measurement
    new = retime(plan, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + delta)
    later = {p.index for p in plan.passes if p.t_gate >= p1.t_gate}
    _check(plan, new, spec, t_now, delta, later)
    assert new.passes[1].t_gate == pytest.approx(p1.t_gate + delta)
    assert new.summary["retimed"]["delta_s"] == pytest.approx(delta)


def test_retiming_mid_transit_keeps_the_vehicles_moving(optimised):
    plan, spec = optimised
    p1 = plan.passes[1]
    # halfway between pass 0 and pass 1: vehicles are transiting or circling
    t_now = 0.5 * (plan.passes[0].t_gate + p1.t_gate)
    new = retime(plan, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + 60.0)
    _check(plan, new, spec, t_now, 60.0, {p.index for p in plan.passes if p.t_gate >= p1.t_gate})


def test_warm_retiming_takes_milliseconds(optimised):
    plan, spec = optimised
    p1 = plan.passes[1]
    t_now = plan.passes[0].t_gate + 30.0
    retime(plan, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + 60.0)  # builds the function
    t0 = time.perf_counter()
    retime(plan, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + 45.0)
    assert time.perf_counter() - t0 < 0.2


def test_a_ship_too_early_to_reach_is_refused(optimised):
    plan, spec = optimised
    p1 = plan.passes[1]
    t_now = plan.passes[0].t_gate + 30.0
    with pytest.raises(UserError) as err:
        retime(plan, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate - 580.0)   # 36 s left for the transit
    assert f"pass {p1.index}" in str(err.value)
