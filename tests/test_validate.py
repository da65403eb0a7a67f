"""The planner checks its own output: each broken constraint is refused, naming the constraint,
the vehicle and the pass, and the spec key that sets the limit."""

from __future__ import annotations

import dataclasses
import math
from datetime import datetime, timezone

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.plan import VehiclePlan
from fleetplan.planner import make_plan
from fleetplan.spec import LatLon, load_spec
from fleetplan.track import ShipTrack
from fleetplan.tracks import read_track
from fleetplan import validate
from tests.conftest import MISSIONS

BUNDLED = MISSIONS / "bundled"


@pytest.fixture(scope="module")
def spec():
    return load_spec(BUNDLED / "survey.toml")


@pytest.fixture(scope="module")
def track():
    return read_track(BUNDLED / "ship_track.csv")


@pytest.fixture(scope="module")
def plan(track, spec):
    return make_plan(track, spec, optimise=False)


def with_vehicle(plan, k, new):
    vs = list(plan.vehicles)
    vs[k] = new
    return dataclasses.replace(plan, vehicles=tuple(vs))


def test_the_bundled_plan_has_no_violations(plan, spec):
    assert validate.validate(plan, spec, None) == []


def test_a_leg_faster_than_the_vehicle_can_go_is_a_speed_violation(plan, spec):
    v = plan.vehicles[2]
    wps = list(v.waypoints)
    i = next(k for k, w in enumerate(wps) if w.leg == "transit" and k > 0)
    wps[i] = dataclasses.replace(wps[i], t=wps[i - 1].t + 0.3 * (wps[i].t - wps[i - 1].t))
    found = validate.check_speeds(with_vehicle(plan, 2, VehiclePlan(v.name, tuple(wps))), spec)
    assert found and found[0].constraint == "speed" and found[0].vehicle == v.name
    assert found[0].key == "fleet.speed_mps"


def test_two_vehicles_too_close_is_a_separation_violation_naming_both(plan, spec):
    a = plan.vehicles[0]
    twin = VehiclePlan(plan.vehicles[1].name,
                       tuple(dataclasses.replace(w, east=w.east + 1.0) for w in a.waypoints))
    found = validate.check_separation(with_vehicle(plan, 1, twin), spec)
    assert found and found[0].constraint == "separation"
    assert a.name in found[0].vehicle and twin.name in found[0].vehicle
    assert "1.00 m apart" in found[0].message


def test_a_grid_point_off_the_vehicle_is_a_grid_violation(plan, spec):
    g = plan.grid[10]
    grid = list(plan.grid)
    grid[10] = dataclasses.replace(g, y=g.y + 0.5)
    found = validate.check_grid(dataclasses.replace(plan, grid=tuple(grid)), spec, plan.ship_track)
    assert found and found[0].constraint == "grid" and found[0].vehicle == g.vehicle
    assert found[0].where == f"pass {g.pass_index}"


def test_endurance_too_short_is_refused_naming_the_key(track, spec):
    short = dataclasses.replace(spec, fleet=dataclasses.replace(spec.fleet, endurance_s=1200.0))
    with pytest.raises(UserError) as exc:
        make_plan(track, short, optimise=False)
    assert exc.value.key == "fleet.endurance_s"
    assert "endurance" in str(exc.value) and "auv" in str(exc.value)


def around_centre(half_m, origin=Origin(47.995, -116.535)):
    n = np.array([-half_m, -half_m, half_m, half_m])
    e = np.array([-half_m, half_m, half_m, -half_m])
    lat, lon = ned_to_geodetic(n, e, origin)
    return tuple(LatLon(float(a), float(b)) for a, b in zip(lat, lon))


def test_an_operating_area_the_passes_do_not_fit_in_is_refused(track, spec):
    tiny = dataclasses.replace(spec, area=dataclasses.replace(spec.area, polygon=around_centre(40.0)))
    with pytest.raises(UserError) as exc:
        make_plan(track, tiny, optimise=False)
    assert exc.value.key == "area.polygon"
    assert "does not fit in the operating area" in str(exc.value)


def test_a_keep_out_zone_over_the_range_centre_is_refused(track, spec):
    blocked = dataclasses.replace(spec, area=dataclasses.replace(spec.area, keep_out=(around_centre(10.0),)))
    with pytest.raises(UserError) as exc:
        make_plan(track, blocked, optimise=False)
    assert exc.value.key == "area.keep_out[0]" and "keep-out" in str(exc.value)


def test_a_ship_yawing_too_much_for_the_lanes_is_refused_naming_the_lane_tolerance(spec):
    origin = Origin(47.995, -116.535)
    t = np.arange(0.0, 1000.0, 1.0)
    north = 2.5 * (t - 500.0)
    east = np.zeros_like(t)
    # yawing +-3 deg every 30 s in a seaway: at 60 m from the reference point the ship frame
    # swings 3 m across the lanes, more than their 1 m tolerance
    heading = np.mod(3.0 * np.sin(2 * math.pi * t / 30.0), 360.0)
    lat, lon = ned_to_geodetic(north, east, origin)
    ship = ShipTrack(epoch=datetime(2026, 1, 1, tzinfo=timezone.utc), t=t, lat=np.asarray(lat),
                     lon=np.asarray(lon), heading_deg=heading, speed_mps=np.full_like(t, 2.5))
    one = dataclasses.replace(spec, survey=dataclasses.replace(spec.survey, headings_deg=(0.0,)))
    with pytest.raises(UserError) as exc:
        make_plan(ship, one, optimise=False)
    assert "pass 0" in str(exc.value)
    assert exc.value.key == "survey.position_tolerance_m"
