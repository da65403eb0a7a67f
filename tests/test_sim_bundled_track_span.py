"""The bundled mission's ship track spans the whole mission, so the simulated ship is on its
recorded track (not extrapolated) from before the first launch to after the last recovery,
and the file is what make_track.py (seeded) writes."""

from __future__ import annotations

import importlib.util

import pytest

from fleetplan.planner import make_plan
from fleetplan.spec import load_spec
from fleetplan.tracks import read_track
from tests.conftest import MISSIONS

BUNDLED = MISSIONS / "bundled"


@pytest.mark.parametrize("optimise", [False, True])
def test_the_bundled_ship_track_covers_every_vehicle_from_launch_to_recovery(optimise):
    plan = make_plan(read_track(BUNDLED / "ship_track.csv"), load_spec(BUNDLED / "survey.toml"), optimise=optimise)
    launch = min(v.waypoints[0].t for v in plan.vehicles)
    recovery = max(v.waypoints[-1].t for v in plan.vehicles)
    assert plan.ship_track.t[0] <= launch
    assert plan.ship_track.t[-1] >= recovery + 60.0     # a minute's margin past the last recovery


def test_the_bundled_ship_track_is_the_seeded_output_of_make_track(tmp_path):
    spec = importlib.util.spec_from_file_location("make_track", BUNDLED / "make_track.py")
    mt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mt)
    mt.write_csv(tmp_path / "track.csv", *mt.make())
    assert (tmp_path / "track.csv").read_text() == (BUNDLED / "ship_track.csv").read_text()
