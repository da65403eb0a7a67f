"""Intercept timing against the ship's real track: every grid point is where the plan puts its
vehicle relative to the ship, and each lane holds its offset through the whole span."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from datetime import datetime, timezone

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.formation import grid_x, lane_offsets
from fleetplan.intercept import ship_frame
from fleetplan.planner import make_plan
from fleetplan.plan import read_plan, write_plan
from fleetplan.spec import FleetSection, LatLon, SurveySection, SurveySpec, load_spec
from fleetplan.track import ShipTrack
from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.tracks import read_track
from tests.conftest import MISSIONS

BUNDLED = MISSIONS / "bundled"
GRID_TOL_M = 0.25


def make_track_module():
    spec = importlib.util.spec_from_file_location("make_track", BUNDLED / "make_track.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def real_track_in_plan_frame(path, plan):
    """The track file as read, in the plan's frame and time (not the plan's own copy)."""
    tr = read_track(path)
    local = tr.to_local(plan.origin)
    dt = (tr.epoch - plan.epoch).total_seconds()
    return dataclasses.replace(local, t=local.t + dt)


def assert_grid_on_real_track(plan, track, spec):
    by = {}
    for g in plan.grid:
        by.setdefault(g.vehicle, []).append(g)
    assert len(plan.grid) == len(plan.passes) * spec.survey.lanes * len(grid_x(spec.survey.extent_m,
                                                                                 spec.survey.sample_spacing_m))
    worst = 0.0
    for name, pts in by.items():
        v = plan.vehicle(name)
        t = np.array([g.t for g in pts])
        n, e, d = v.position_at(t)
        x, y = ship_frame(track, t, n, e)
        err = np.hypot(x - [g.x for g in pts], y - [g.y for g in pts])
        worst = max(worst, float(err.max()))
        assert np.all(np.abs(d - spec.survey.depth_m) <= spec.survey.depth_tolerance_m)
    assert worst <= GRID_TOL_M
    return worst


def assert_lanes_hold_through_the_span(plan, track, spec):
    """Sample every measure leg at 0.1 s: ship-frame y stays within tolerance of the lane."""
    y_nom = lane_offsets(spec.survey.lanes, spec.survey.lane_spacing_m)
    aft, fore = spec.survey.extent_m
    for v in plan.vehicles:
        wps = v.waypoints
        for a, b in zip(wps, wps[1:]):
            if a.leg != "measure":
                continue
            t = np.arange(a.t, b.t, 0.1)
            n, e, _ = v.position_at(t)
            x, y = ship_frame(track, t, n, e)
            inside = (x >= aft) & (x <= fore)
            assert inside.any()
            assert np.max(np.abs(y[inside] - y_nom[a.lane])) <= spec.survey.position_tolerance_m


@pytest.fixture(scope="module")
def bundled_spec():
    return load_spec(BUNDLED / "survey.toml")


def test_bundled_csv_grid_points_are_where_vehicles_are_relative_to_the_real_ship(tmp_path, bundled_spec):
    plan = make_plan(read_track(BUNDLED / "ship_track.csv"), bundled_spec, optimise=False)
    write_plan(tmp_path / "plan.json", plan)
    plan = read_plan(tmp_path / "plan.json")
    track = real_track_in_plan_frame(BUNDLED / "ship_track.csv", plan)
    assert_grid_on_real_track(plan, track, bundled_spec)
    assert_lanes_hold_through_the_span(plan, track, bundled_spec)


def test_same_track_as_nmea_gives_grid_points_on_the_real_ship_track(tmp_path, bundled_spec):
    mt = make_track_module()
    nmea = tmp_path / "ship.nmea"
    mt.write_nmea(nmea, *mt.make())
    tr = read_track(nmea)
    assert tr.heading_source.lower().startswith(("hdt", "gyro", "heading")), tr.heading_source
    plan = make_plan(tr, bundled_spec, optimise=False)
    write_plan(tmp_path / "plan.json", plan)
    plan = read_plan(tmp_path / "plan.json")
    track = real_track_in_plan_frame(nmea, plan)
    assert_grid_on_real_track(plan, track, bundled_spec)
    assert_lanes_hold_through_the_span(plan, track, bundled_spec)


def straight_ship(speed, heading_deg=0.0, duration=900.0):
    origin = Origin(47.99, -116.53)
    t = np.arange(0.0, duration, 1.0)
    th = math.radians(heading_deg)
    s = speed * (t - duration / 2)
    lat, lon = ned_to_geodetic(s * math.cos(th), s * math.sin(th), origin)
    return ShipTrack(epoch=datetime(2026, 1, 1, tzinfo=timezone.utc), t=t, lat=np.asarray(lat),
                     lon=np.asarray(lon), heading_deg=np.full_like(t, heading_deg),
                     speed_mps=np.full_like(t, speed), source="straight"), origin


def small_spec(direction, speeds=(0.8, 1.5, 2.0), lanes=3):
    survey = SurveySection(headings_deg=(0.0,), depth_m=10.0, lanes=lanes, sample_spacing_m=5.0,
                           extent_m=(-40.0, 40.0), direction=direction,
                           centre=LatLon(47.99, -116.53))
    fleet = FleetSection(vehicles=tuple(f"auv{i}" for i in range(1, lanes + 1)), speed_mps=speeds,
                         launch=LatLon(47.9875, -116.5330))
    return SurveySpec(survey=survey, fleet=fleet)


@pytest.mark.parametrize("direction", ["reciprocal", "same"])
def test_grid_times_follow_the_closing_speed_on_a_straight_track(direction):
    U = 3.0
    track, _ = straight_ship(U)
    spec = small_spec(direction)
    plan = make_plan(track, spec, optimise=False)
    p = plan.passes[0]
    v = p.extra["vehicle_speed_mps"]
    closing = U + v if direction == "reciprocal" else U - v
    for g in plan.grid:
        # the vehicle is abeam the reference point at the gate and x falls at the closing speed
        assert g.t == pytest.approx(p.t_gate - g.x / closing, abs=0.05)
    heads = {round(plan.vehicle(g.vehicle).leg_at(g.t).speed, 3) for g in plan.grid}
    assert heads == {round(v, 3)}


def test_same_direction_refuses_a_ship_slower_than_the_auvs():
    track, _ = straight_ship(0.9)
    with pytest.raises(UserError) as exc:
        make_plan(track, small_spec("same"), optimise=False)
    assert "needs the ship faster than the AUVs" in str(exc.value)
    assert exc.value.key == "survey.direction"
