"""The ship outside its track's time span keeps going (no standstill before it, no dead stop
after it), and a plan's own bottom transponders are part of the world built from it."""

from __future__ import annotations

import numpy as np
import pytest

from fleetplan.plan import Plan
from fleetplan.track import LocalTrack
from sim_stub.ship import Ship
from sim_stub.world import World
from tests.test_sim_world import drive, make_plan


def _ship(speed_column: bool) -> Ship:
    t = np.array([100.0, 500.0])
    track = LocalTrack(t=t, north=np.array([0.0, 1000.0]), east=np.zeros(2), heading_deg=np.zeros(2),
                       speed_mps=np.full(2, 2.5) if speed_column else np.zeros(0))
    return Ship(track)


@pytest.mark.parametrize("speed_column", [True, False])
def test_before_its_track_the_ship_is_already_under_way_along_its_first_heading(speed_column):
    ship = _ship(speed_column)
    n, e, h = ship.state(np.array([0.0, 50.0, 100.0]))
    assert n == pytest.approx([-250.0, -125.0, 0.0])          # 2.5 m/s north, back from the start
    assert e == pytest.approx(0.0) and h == pytest.approx(0.0)
    assert ship.speed_mps(np.array([20.0, 100.0, 101.0])) == pytest.approx(2.5, abs=1e-6)


@pytest.mark.parametrize("speed_column", [True, False])
def test_after_its_track_the_ship_runs_on_at_its_last_speed_instead_of_stopping_dead(speed_column):
    ship = _ship(speed_column)
    n, _, _ = ship.state(np.array([500.0, 600.0]))
    assert n == pytest.approx([1000.0, 1250.0])
    assert ship.speed_mps(np.array([499.0, 500.0, 900.0])) == pytest.approx(2.5, abs=1e-6)


def test_a_plans_range_transponders_are_in_the_world_without_being_in_its_config():
    plan = make_plan()
    rng = {"transponders": [{"id": "b1", "north": 100.0, "east": 50.0, "depth_m": 30.0},
                            {"id": "b2", "lat": plan.origin.lat, "lon": plan.origin.lon, "depth_m": 30.0}]}
    plan = Plan(**{**plan.__dict__, "extra": {**plan.extra, "range": rng}})
    w = World.from_plan(plan, seed=2)
    fixed = {b.id: (b.north_m, b.east_m, b.depth_m) for b in w.beacons if b.ship_index is None}
    assert fixed["b1"] == (100.0, 50.0, 30.0)
    assert fixed["b2"] == pytest.approx((0.0, 0.0, 30.0), abs=1e-6)
    readings = drive(w, 30.0)["auv1"]
    heard = {r.row["beacon"] for r in readings if r.stream == "ranges"}
    assert {"b1", "b2"} <= heard
