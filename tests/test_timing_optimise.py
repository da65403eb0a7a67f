"""The timing optimiser on a plan built by hand (tests/timing_synthetic.py): least energy,
the measurement legs untouched, every limit kept, infeasible requests refused by name."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.timing import optimise
from fleetplan.timing.energy import plan_energy_j
from fleetplan.timing.separation import conflicts
from tests.timing_synthetic import make_case, make_spec

FIXED = ("run_in", "measure", "run_out")


@pytest.fixture(scope="module")
def case():
    plan, track = make_case()
    spec = make_spec()
    return plan, spec, track, optimise(plan, spec, track)


def _fixed(v):
    return [(w.t, w.north, w.east, w.depth, w.leg, w.pass_index) for w in v.waypoints if w.leg in FIXED]


def test_optimised_plan_needs_less_energy_than_the_naive_one(case):
    plan, spec, _, opt = case
    before = sum(plan_energy_j(plan, spec.fleet).values())
    after = sum(plan_energy_j(opt, spec.fleet).values())
    # the naive plan cruises and waits at cruise speed: whole loiter laps near v_min save a lot
    assert after < 0.8 * before
    assert opt.summary["solver"]["energy_total_j"] == pytest.approx(after, rel=1e-9)


def test_solver_summary_records_objective_energy_status_iterations_and_time(case):
    s = case[3].summary["solver"]
    assert s["status"] == "Solve_Succeeded"
    assert s["iterations"] > 0 and s["solve_s"] > 0
    assert set(s["energy_j"]) == {v.name for v in case[3].vehicles}
    assert np.isfinite(s["objective"])
    assert case[3].summary["timing"].startswith("optimised")


def test_measurement_legs_are_exactly_the_closed_form_ones(case):
    plan, _, _, opt = case
    for a, b in zip(plan.vehicles, opt.vehicles):
        assert _fixed(a) == _fixed(b)


def test_speeds_stay_within_bounds_and_match_the_legs(case):
    _, spec, _, opt = case
    vmin, _, vmax = spec.fleet.speed_mps
    for v in opt.vehicles:
        a = v.arrays()
        dt = np.diff(a["t"])
        assert np.all(dt > 0)
        flown = np.sqrt(np.diff(a["north"]) ** 2 + np.diff(a["east"]) ** 2 + np.diff(a["depth"]) ** 2) / dt
        assert flown.min() >= vmin - 1e-6 and flown.max() <= vmax + 1e-6   # never stops
        assert np.max(np.abs(flown - a["speed"][:-1])) < 1e-6


def test_every_pair_keeps_its_separation(case):
    _, spec, _, opt = case
    assert conflicts(opt, spec.fleet.min_separation_m, dt_s=0.5) == []


def test_optimiser_adds_no_turn_tighter_than_the_turn_radius(case):
    # the hand-made plan has sharp corners of its own (straight transits); none may be new
    from fleetplan.validate import check_turns
    before = {(v.vehicle, v.where) for v in check_turns(case[0], case[1])}
    after = {(v.vehicle, v.where) for v in check_turns(case[3], case[1])}
    assert after <= before


def test_endurance_is_kept_and_an_impossible_one_is_refused(case):
    plan, spec, track, opt = case
    assert all(v.waypoints[-1].t - v.waypoints[0].t <= spec.fleet.endurance_s for v in opt.vehicles)
    short = dataclasses.replace(spec, fleet=dataclasses.replace(spec.fleet, endurance_s=1200.0))
    with pytest.raises(UserError) as err:
        optimise(plan, short, track)
    assert "endurance" in str(err.value) and "auv" in str(err.value)


def test_a_run_in_out_of_reach_is_refused_naming_vehicles_and_pass():
    plan, track = make_case(n_vehicles=3, headings=(0.0, 90.0))
    # move pass 1 three kilometres away: 600 s cannot cover it even at top speed
    far = []
    for v in plan.vehicles:
        wps = tuple(dataclasses.replace(w, north=w.north + 3000.0) if w.pass_index == 1 else w
                    for w in v.waypoints)
        far.append(dataclasses.replace(v, waypoints=wps))
    plan = dataclasses.replace(plan, vehicles=tuple(far))
    with pytest.raises(UserError) as err:
        optimise(plan, make_spec(3, headings=(0.0, 90.0)), track)
    msg = str(err.value)
    assert "pass 1's run-in" in msg and "auv1" in msg and "maximum speed" in msg


def test_free_ship_schedule_gives_a_shorter_survey_with_the_same_grid():
    plan, track = make_case(n_vehicles=4, route=True, ship_speed_mps=3.0)
    spec = make_spec(4, ship_speed=(2.0, 5.0))
    opt = optimise(plan, spec, track)
    ship = opt.summary["solver"]["ship_schedule"]
    assert ship["survey_s"] < ship["closed_form_survey_s"] - 60.0
    assert all(2.0 - 1e-6 <= v <= 5.0 + 1e-6 for v in ship["stretch_speeds_mps"] if v is not None)
    # each grid point is still where the plan puts its vehicle relative to the re-timed ship
    from fleetplan.intercept import ship_frame
    for g in opt.grid[::50]:
        n, e, _ = opt.vehicle(g.vehicle).position_at(g.t)
        x, y = ship_frame(opt.ship_track, np.array([g.t]), np.atleast_1d(n), np.atleast_1d(e))
        assert np.hypot(x[0] - g.x, y[0] - g.y) < 0.25
    assert conflicts(opt, spec.fleet.min_separation_m) == []


def test_ipopt_failure_is_reported_as_the_named_constraint_it_could_not_meet():
    from fleetplan.timing.gaps import plan_layouts
    from fleetplan.timing.problem import TimingProblem
    plan, _ = make_case(n_vehicles=3)
    # auv2 must leave launch an hour after auv1, yet reach pass 0 on time: impossible
    problem = TimingProblem(plan_layouts(plan), make_spec(3).fleet,
                            ordered_events=(("auv1", "auv2", "launch", 3600.0),))
    with pytest.raises(UserError) as err:
        problem.solve()
    assert "auv1 and auv2 cannot leave launch 3600 s apart" in str(err.value)
    assert "IPOPT" in str(err.value)
