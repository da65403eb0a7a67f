"""plan.geojson: RFC 7946 FeatureCollection, [lon, lat] order, valid shapes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from shapely.geometry import Point, shape

from fleetplan.exports import geojson
from fleetplan.geodesy import geodetic_to_ned
from tests.plan_fixtures import synthetic_plan, synthetic_spec


@pytest.fixture(scope="module")
def fc(tmp_path_factory):
    d = tmp_path_factory.mktemp("geojson")
    plan, spec = synthetic_plan(), synthetic_spec()
    geojson.write(plan, spec, d)
    return plan, spec, json.loads((d / "plan.geojson").read_text())


def kind(doc, k):
    return [f for f in doc["features"] if f["properties"]["kind"] == k]


def test_reads_back_as_a_feature_collection_of_valid_shapes(fc):
    _, _, doc = fc
    assert doc["type"] == "FeatureCollection"
    for f in doc["features"]:
        assert f["type"] == "Feature" and "kind" in f["properties"]
        g = shape(f["geometry"])
        assert g.is_valid and not g.is_empty, f["properties"]


def test_coordinates_are_longitude_then_latitude(fc):
    plan, _, doc = fc
    for v in plan.vehicles:
        path = next(f for f in kind(doc, "vehicle_path") if f["properties"]["name"] == v.name)
        coords = path["geometry"]["coordinates"]
        assert len(coords) == len(v.waypoints)
        for (lon, lat), w in zip(coords, v.waypoints):
            assert lon == pytest.approx(w.lon, abs=1e-7) and lat == pytest.approx(w.lat, abs=1e-7)


def test_polygons_are_closed_and_wound_counter_clockwise(fc):
    _, spec, doc = fc
    area = kind(doc, "operating_area")
    assert len(area) == 1 and len(kind(doc, "keep_out")) == len(spec.area.keep_out)
    for f in area + kind(doc, "keep_out"):
        ring = f["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1]
        assert shape(f["geometry"]).exterior.is_ccw
    launch = kind(doc, "launch")[0]["geometry"]["coordinates"]
    assert shape(area[0]["geometry"]).contains(Point(launch))


def test_has_ship_track_passes_lanes_paths_and_every_grid_point(fc):
    plan, _, doc = fc
    assert len(kind(doc, "ship_track")) == 1
    assert len(kind(doc, "pass_gate")) == len(plan.passes)
    assert len(kind(doc, "pass_span")) == len(plan.passes)
    assert len(kind(doc, "lane")) == len(plan.vehicles)           # one pass, one lane each
    assert len(kind(doc, "grid_point")) == len(plan.grid)
    colours = {f["properties"]["name"]: f["properties"]["colour"] for f in kind(doc, "vehicle_path")}
    assert set(colours) == {v.name for v in plan.vehicles} and len(set(colours.values())) == len(colours)


def test_grid_points_sit_where_the_plan_puts_their_vehicle_when_measured(fc):
    """A grid point is the ship-frame (x, y) about the moving ship at its time t; the plan put its
    vehicle there, so the two positions must agree to well inside the 1 m position tolerance."""
    plan, _, doc = fc
    for f in kind(doc, "grid_point"):
        p = f["properties"]
        lon, lat = f["geometry"]["coordinates"]
        n, e, _ = geodetic_to_ned(lat, lon, plan.origin)
        vn, ve, vd = plan.vehicle(p["vehicle"]).position_at(p["t"])
        assert math.hypot(float(n) - float(vn), float(e) - float(ve)) < 0.05
        assert p["depth"] == pytest.approx(float(vd), abs=0.01)


def test_pass_gate_is_the_ship_position_at_gate_time(fc):
    plan, _, doc = fc
    g = kind(doc, "pass_gate")[0]
    lon, lat = g["geometry"]["coordinates"]
    n, e, _ = geodetic_to_ned(lat, lon, plan.origin)
    sn, se, _ = plan.ship_track.at([plan.passes[0].t_gate])
    assert np.hypot(float(n) - sn[0], float(e) - se[0]) < 0.01
    assert g["properties"]["heading_deg"] == plan.passes[0].heading_deg
