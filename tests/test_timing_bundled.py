"""The optimiser on the bundled mission, against the closed-form planner's own plan."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import MISSIONS

planner = pytest.importorskip("fleetplan.planner")

from fleetplan import validate as checks  # noqa: E402
from fleetplan.spec import load_spec  # noqa: E402
from fleetplan.timing import optimise, retime  # noqa: E402
from fleetplan.timing.energy import plan_energy_j  # noqa: E402
from fleetplan.timing.zones import zones_ne  # noqa: E402
from fleetplan.tracks import read_track  # noqa: E402

BUNDLED = MISSIONS / "bundled"


@pytest.fixture(scope="module")
def plans():
    spec = load_spec(BUNDLED / "survey.toml")
    track = read_track(BUNDLED / "ship_track.csv")
    closed = planner.make_plan(track, spec, optimise=False)
    return spec, track, closed, optimise(closed, spec, track)


def _violations(plan, spec):
    area, keep = zones_ne(spec, plan.origin) or (None, [])
    return checks.validate(plan, spec, None, area=area, keep_out=keep)


def test_optimised_bundled_plan_needs_less_energy_than_the_closed_form_one(plans):
    spec, _, closed, opt = plans
    before = sum(plan_energy_j(closed, spec.fleet).values())
    after = sum(plan_energy_j(opt, spec.fleet).values())
    assert after < before
    for name, e in plan_energy_j(opt, spec.fleet).items():
        assert e <= plan_energy_j(closed, spec.fleet)[name] * 1.001, name


def test_optimised_bundled_plan_passes_the_closed_form_validation(plans):
    spec, _, closed, opt = plans
    assert _violations(closed, spec) == []
    assert _violations(opt, spec) == []


def test_optimised_bundled_plan_keeps_every_grid_point_and_measure_leg(plans):
    _, _, closed, opt = plans
    assert opt.grid == closed.grid
    for a, b in zip(closed.vehicles, opt.vehicles):
        legs = ("run_in", "measure", "run_out")
        assert [w for w in a.waypoints if w.leg in legs] == [w for w in b.waypoints if w.leg in legs]


def test_bundled_retiming_for_a_ship_60_s_late_at_its_second_gate(plans):
    spec, _, _, opt = plans
    p1 = opt.passes[1]
    t_now = opt.passes[0].t_gate + 20.0
    new = retime(opt, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + 60.0)
    vmin, _, vmax = spec.fleet.speed_mps
    for a, b in zip(opt.vehicles, new.vehicles):
        ra = [w for w in a.waypoints if w.leg == "run_in"]
        rb = [w for w in b.waypoints if w.leg == "run_in"]
        for x, y in zip(ra, rb):
            assert y.t == pytest.approx(x.t + (60.0 if x.pass_index >= p1.index else 0.0), abs=1e-6)
            assert (y.north, y.east, y.speed) == (x.north, x.east, x.speed)
        arr = b.arrays()
        flown = np.sqrt(np.diff(arr["north"]) ** 2 + np.diff(arr["east"]) ** 2 +
                        np.diff(arr["depth"]) ** 2) / np.diff(arr["t"])
        assert vmin - 1e-3 <= flown.min() and flown.max() <= vmax + 1e-3
    # the re-timed plan is still a valid plan against the late ship
    assert _violations(new, spec) == []


def test_plan_command_optimises_by_default_and_records_the_solver(run_cli, tmp_path):
    out = tmp_path / "plan"
    proc = run_cli("plan", BUNDLED / "ship_track.csv", "--survey", BUNDLED / "survey.toml", "--out", out,
                   timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "timing: optimised" in proc.stdout
    solver = json.loads((out / "plan.json").read_text())["summary"]["solver"]
    for key in ("objective", "energy_j", "status", "iterations", "solve_s"):
        assert key in solver
    assert solver["status"] == "Solve_Succeeded"
    assert len(solver["energy_j"]) == 7

