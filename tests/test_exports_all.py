"""write_exports: every file of CONTRACTS.md "Exports", from a Plan or from its plan.json."""

from __future__ import annotations

import pytest

from fleetplan.exports import write_exports
from fleetplan.plan import read_plan, write_plan
from tests.plan_fixtures import synthetic_plan, synthetic_spec


def expected_names(plan) -> set[str]:
    per = {f"{v.name}{ext}" for v in plan.vehicles for ext in (".bhv", ".moos", ".plan", ".waypoints")}
    return per | {"schedule.csv", "plan.geojson", "plan.png"}


def test_write_exports_writes_every_file_and_returns_their_paths(tmp_path):
    plan = synthetic_plan()
    paths = write_exports(plan, synthetic_spec(), tmp_path)
    assert {p.name for p in paths} == expected_names(plan)
    assert {p.name for p in tmp_path.iterdir()} == expected_names(plan)
    assert all(p.parent == tmp_path and p.stat().st_size > 0 for p in paths)


def test_exports_from_a_plan_read_back_from_plan_json_match_the_originals(tmp_path):
    plan = synthetic_plan()
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    write_exports(plan, None, a)
    write_plan(tmp_path / "plan.json", plan)
    write_exports(read_plan(tmp_path / "plan.json"), None, b)
    for name in expected_names(plan) - {"plan.png"}:
        assert (a / name).read_text() == (b / name).read_text(), name


def test_a_plan_without_passes_or_grid_still_exports_every_file(tmp_path):
    """A transit-only plan (e.g. a calibration sortie) is still a plan the vehicles can fly."""
    import dataclasses
    plan = dataclasses.replace(synthetic_plan(), passes=(), grid=())
    paths = write_exports(plan, None, tmp_path)
    assert {p.name for p in paths} == expected_names(plan)
    assert (tmp_path / "plan.png").stat().st_size > 20_000


def test_without_a_spec_the_exports_use_the_spec_recorded_in_plan_json(tmp_path):
    """`plan.survey` is the spec as planned: home, launch and cruise speed come from it."""
    import dataclasses
    import json

    from pymavlink import mavwp

    spec = synthetic_spec()
    launch = {"lat": spec.fleet.launch.lat, "lon": spec.fleet.launch.lon}
    plan = dataclasses.replace(synthetic_plan(), survey={
        "fleet": {"launch": launch, "speed_mps": list(spec.fleet.speed_mps), "turn_radius_m": 5.0},
        "area": {"polygon": [[p.lat, p.lon] for p in spec.area.polygon], "keep_out": []}})
    write_exports(plan, None, tmp_path)
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "auv1.waypoints"))
    assert loader.wp(0).x == pytest.approx(launch["lat"], abs=1e-8)
    assert loader.wp(0).y == pytest.approx(launch["lon"], abs=1e-8)
    doc = json.loads((tmp_path / "auv1.plan").read_text())
    assert doc["mission"]["cruiseSpeed"] == spec.fleet.speed_mps[1]
    assert [p["inclusion"] for p in doc["geoFence"]["polygons"]] == [True]
    assert "lead = 5" in (tmp_path / "auv1.bhv").read_text()
