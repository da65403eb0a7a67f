"""QGroundControl .plan export: the JSON layout QGC's plan loader reads (fileType Plan, version 1)."""

from __future__ import annotations

import json

import pytest
from pymavlink import mavutil, mavwp

from fleetplan.exports import qgc, wpl
from tests.plan_fixtures import synthetic_plan, synthetic_spec

M = mavutil.mavlink


@pytest.fixture(scope="module")
def docs(tmp_path_factory):
    d = tmp_path_factory.mktemp("qgc")
    plan, spec = synthetic_plan(), synthetic_spec()
    qgc.write(plan, spec, d)
    wpl.write(plan, spec, d)
    return plan, spec, d, {v.name: json.loads((d / f"{v.name}.plan").read_text()) for v in plan.vehicles}


def test_top_level_keys_and_versions_are_qgc_plan_format(docs):
    *_, out = docs
    for doc in out.values():
        assert doc["fileType"] == "Plan" and doc["version"] == 1
        assert isinstance(doc["groundStation"], str) and doc["groundStation"]
        m = doc["mission"]
        assert m["version"] == 2
        assert m["firmwareType"] == M.MAV_AUTOPILOT_ARDUPILOTMEGA == 3
        assert m["vehicleType"] == M.MAV_TYPE_SUBMARINE == 12
        assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0
        assert len(m["plannedHomePosition"]) == 3
        assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"]["version"] == 2


def test_every_item_is_a_simple_item_with_seven_params_and_increasing_jump_ids(docs):
    *_, out = docs
    for doc in out.values():
        items = doc["mission"]["items"]
        assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
        for it in items:
            assert it["type"] == "SimpleItem" and it["autoContinue"] is True
            assert isinstance(it["command"], int) and isinstance(it["frame"], int)
            assert len(it["params"]) == 7


def test_waypoints_are_global_relative_alt_with_depth_as_negative_altitude(docs):
    plan, *_, out = docs
    for v in plan.vehicles:
        navs = [it for it in out[v.name]["mission"]["items"] if it["command"] == M.MAV_CMD_NAV_WAYPOINT]
        assert len(navs) == len(v.waypoints)
        for it, w in zip(navs, v.waypoints):
            assert it["frame"] == M.MAV_FRAME_GLOBAL_RELATIVE_ALT
            lat, lon, alt = it["params"][4:7]
            assert lat == pytest.approx(w.lat, abs=1e-9) and lon == pytest.approx(w.lon, abs=1e-9)
            assert alt == pytest.approx(-w.depth, abs=1e-6)


def test_plan_items_are_the_same_mission_as_the_wpl_file(docs):
    plan, _, d, out = docs
    for v in plan.vehicles:
        loader = mavwp.MAVWPLoader()
        loader.load(str(d / f"{v.name}.waypoints"))
        wpl_items = [loader.wp(i) for i in range(1, loader.count())]     # after home
        items = out[v.name]["mission"]["items"]
        assert len(items) == len(wpl_items)
        for it, w in zip(items, wpl_items):
            assert (it["command"], it["frame"]) == (w.command, w.frame)
            if it["command"] == M.MAV_CMD_DO_CHANGE_SPEED:
                assert it["params"][1] == pytest.approx(w.param2, abs=1e-6)
            else:
                assert it["params"][4] == pytest.approx(w.x, abs=1e-7)
                assert it["params"][6] == pytest.approx(w.z, abs=0.01)


def test_geofence_has_the_area_as_inclusion_and_keep_outs_as_exclusion(docs):
    _, spec, _, out = docs
    polys = out["auv1"]["geoFence"]["polygons"]
    inc = [p for p in polys if p["inclusion"]]
    exc = [p for p in polys if not p["inclusion"]]
    assert len(inc) == 1 and len(exc) == len(spec.area.keep_out)
    assert inc[0]["polygon"] == [[p.lat, p.lon] for p in spec.area.polygon]   # QGC order: [lat, lon]
    assert exc[0]["polygon"] == [[p.lat, p.lon] for p in spec.area.keep_out[0]]
    assert all(p["version"] == 1 for p in polys)


def test_home_is_the_launch_point_and_the_rally_point_is_the_recovery_point(docs):
    plan, spec, _, out = docs
    for v in plan.vehicles:
        doc = out[v.name]
        assert doc["mission"]["plannedHomePosition"] == [spec.fleet.launch.lat, spec.fleet.launch.lon, 0.0]
        last = v.waypoints[-1]
        assert doc["rallyPoints"]["points"] == [[last.lat, last.lon, 0.0]]


def test_without_a_spec_the_plan_still_exports_with_home_at_the_first_waypoint():
    plan = synthetic_plan()
    doc = qgc.plan_document(plan, plan.vehicles[0], None)
    w = plan.vehicles[0].waypoints[0]
    assert doc["mission"]["plannedHomePosition"][:2] == [w.lat, w.lon]
    assert doc["geoFence"]["polygons"] == []
