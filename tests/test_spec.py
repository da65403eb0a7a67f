"""The survey spec: a good file loads with its defaults; every bad key or value is named."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from fleetplan.errors import UserError
from fleetplan.spec import FleetSection, LatLon, ShipSection, SurveySection, load_spec

DOCS = Path(__file__).resolve().parents[1] / "docs" / "inputs.md"
MINIMAL = """\
[survey]
headings_deg = [0, 90, 180, 270]
depth_m = 10.0

[fleet]
vehicles = 7
"""


def _spec(tmp_path, text: str, name="spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _refused(tmp_path, text: str) -> UserError:
    with pytest.raises(UserError) as err:
        load_spec(_spec(tmp_path, text))
    return err.value


def _defaults(cls) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


def test_minimal_spec_loads_with_the_documented_defaults(tmp_path):
    path = _spec(tmp_path, MINIMAL)
    spec = load_spec(path)
    assert spec.source == str(path)
    assert spec.survey.headings_deg == (0.0, 90.0, 180.0, 270.0)
    for name, default in _defaults(SurveySection).items():
        assert getattr(spec.survey, name) == default, name
    for name, default in _defaults(FleetSection).items():
        assert getattr(spec.fleet, name) == default, name
    assert spec.ship == ShipSection()
    assert spec.area.polygon == () and spec.range.transponders == ()


def test_vehicle_count_names_them_auv1_to_auvN(tmp_path):
    spec = load_spec(_spec(tmp_path, MINIMAL.replace("vehicles = 7", "vehicles = 3")))
    assert spec.fleet.vehicles == ("auv1", "auv2", "auv3")


def test_vehicle_list_keeps_its_names(tmp_path):
    spec = load_spec(_spec(tmp_path, MINIMAL.replace("vehicles = 7", 'vehicles = ["red", "blue"]')))
    assert spec.fleet.vehicles == ("red", "blue")


def test_the_complete_spec_in_the_docs_loads_with_its_values(tmp_path):
    text = re.search(r"```toml\n(.*?)```", DOCS.read_text(), re.S).group(1)
    spec = load_spec(_spec(tmp_path, text))
    assert spec.survey.calibration is True
    assert spec.survey.centre == LatLon(47.98, -116.56)
    assert len(spec.fleet.vehicles) == 7 and spec.fleet.launch == LatLon(47.979, -116.561)
    assert [t.id for t in spec.ship.transponders] == ["bow", "stern"]
    assert spec.ship.speed_mps == (1.5, 4.0)
    assert len(spec.area.polygon) == 4 and len(spec.area.keep_out) == 1
    assert [(t.id, t.depth_m) for t in spec.range.transponders] == [("n1", 15.0), ("s1", 15.0)]


def test_misspelt_key_is_named_with_the_near_match(tmp_path):
    err = _refused(tmp_path, MINIMAL.replace("depth_m = 10.0", "depth_m = 10.0\nlane_spacin = 3.0"))
    assert "unknown key 'survey.lane_spacin' (did you mean 'lane_spacing_m'?)" in str(err)
    assert err.line == 4


def test_misspelt_table_is_named_with_the_near_match(tmp_path):
    err = _refused(tmp_path, MINIMAL + "\n[shp]\nlength_m = 50\n")
    assert "[shp]" in err.message and "[ship]" in err.message


def test_key_outside_its_table_is_pointed_to_it(tmp_path):
    err = _refused(tmp_path, "lanes = 5\n" + MINIMAL)
    assert "survey.lanes" in err.message and err.line == 1


def test_invalid_toml_is_refused_with_its_line(tmp_path):
    err = _refused(tmp_path, MINIMAL.replace("depth_m = 10.0", "depth_m = = 10.0"))
    assert "invalid TOML" in err.message and err.line == 3


def test_missing_required_key_is_named(tmp_path):
    err = _refused(tmp_path, MINIMAL.replace("depth_m = 10.0\n", ""))
    assert err.key == "survey.depth_m"


def test_missing_fleet_table_is_named(tmp_path):
    err = _refused(tmp_path, MINIMAL.split("[fleet]")[0])
    assert "[fleet]" in err.message


@pytest.mark.parametrize("table,line,key", [
    ("survey", "lanes = 0", "survey.lanes"),
    ("survey", "lanes = 2.5", "survey.lanes"),
    ("survey", 'lanes = "seven"', "survey.lanes"),
    ("survey", "lane_spacing_m = 0", "survey.lane_spacing_m"),
    ("survey", "sample_spacing_m = -1", "survey.sample_spacing_m"),
    ("survey", 'direction = "opposite"', "survey.direction"),
    ("survey", "extent_m = [60, -60]", "survey.extent_m"),
    ("survey", "extent_m = [-60, 60, 80]", "survey.extent_m"),
    ("survey", "position_tolerance_m = 0", "survey.position_tolerance_m"),
    ("survey", "depth_tolerance_m = -0.5", "survey.depth_tolerance_m"),
    ("survey", "heading_tolerance_deg = 0", "survey.heading_tolerance_deg"),
    ("survey", "calibration = 1", "survey.calibration"),
    ("survey", "centre = { lat = 95.0, lon = 0.0 }", "survey.centre"),
    ("fleet", "speed_mps = [2.0, 1.5, 0.8]", "fleet.speed_mps"),
    ("fleet", "speed_mps = [0.0, 1.5, 2.0]", "fleet.speed_mps"),
    ("fleet", "turn_radius_m = 0", "fleet.turn_radius_m"),
    ("fleet", "endurance_s = -3600", "fleet.endurance_s"),
    ("fleet", "min_separation_m = 5.0", "fleet.min_separation_m"),
    ("ship", "draft_m = 12.0", "survey.depth_m"),
    ("ship", "speed_mps = [4.0, 2.0]", "ship.speed_mps"),
    ("ship", 'transponders = [{ id = "a", x = 1, y = 0, z = 1 }, { id = "a", x = 2, y = 0, z = 1 }]',
     "ship.transponders"),
    ("range", 'transponders = [{ id = "n1", lat = 47.98, lon = -116.56 }]', "range.transponders[0].depth_m"),
])
def test_impossible_value_is_refused_naming_its_key(tmp_path, table, line, key):
    text = MINIMAL + ("" if table in ("survey", "fleet") else f"\n[{table}]\n")
    if table in ("survey", "fleet"):
        text = text.replace(f"[{table}]\n", f"[{table}]\n{line}\n")
    else:
        text += line + "\n"
    err = _refused(tmp_path, text)
    assert err.key == key, str(err)
    assert key in str(err) and str(err).startswith(str(tmp_path / "spec.toml"))


@pytest.mark.parametrize("heading", [360, -10, 400.5])
def test_heading_outside_0_to_360_is_refused(tmp_path, heading):
    err = _refused(tmp_path, MINIMAL.replace("[0, 90, 180, 270]", f"[0, {heading}]"))
    assert err.key == "survey.headings_deg" and "[0, 360)" in err.message


@pytest.mark.parametrize("vehicles", ["0", '"seven"', '["a", "a"]', '["a/b"]', "[]", "true"])
def test_bad_vehicles_are_refused(tmp_path, vehicles):
    err = _refused(tmp_path, MINIMAL.replace("vehicles = 7", f"vehicles = {vehicles}"))
    assert err.key == "fleet.vehicles"


def test_polygon_with_fewer_than_three_points_is_refused(tmp_path):
    err = _refused(tmp_path, MINIMAL + "\n[area]\npolygon = [[47.0, -116.0], [47.1, -116.0]]\n")
    assert err.key == "area.polygon" and "3" in err.message


def test_self_intersecting_polygon_is_refused(tmp_path):
    bowtie = "[[47.0, -116.0], [47.1, -115.9], [47.1, -116.0], [47.0, -115.9]]"
    err = _refused(tmp_path, MINIMAL + f"\n[area]\npolygon = {bowtie}\n")
    assert err.key == "area.polygon" and "cross" in err.message


def test_self_intersecting_keep_out_is_refused(tmp_path):
    bowtie = "[[47.0, -116.0], [47.1, -115.9], [47.1, -116.0], [47.0, -115.9]]"
    err = _refused(tmp_path, MINIMAL + f"\n[area]\nkeep_out = [{bowtie}]\n")
    assert err.key == "area.keep_out[0]"


def test_closing_point_of_a_polygon_is_accepted(tmp_path):
    ring = "[[47.0, -116.0], [47.1, -116.0], [47.1, -115.9], [47.0, -116.0]]"
    spec = load_spec(_spec(tmp_path, MINIMAL + f"\n[area]\npolygon = {ring}\n"))
    assert len(spec.area.polygon) == 3


def test_unknown_key_in_a_nested_table_is_named(tmp_path):
    err = _refused(tmp_path, MINIMAL + "launch = { lat = 47.0, lon = -116.0, alt = 3 }\n")
    assert "unknown key 'fleet.launch.alt'" in err.message


def test_missing_and_binary_spec_files_are_refused(tmp_path):
    with pytest.raises(UserError) as err:
        load_spec(tmp_path / "none.toml")
    assert "no such file" in err.value.message
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\x00\x01\x02" * 10)
    with pytest.raises(UserError) as err:
        load_spec(path)
    assert "binary" in err.value.message


def test_error_in_an_array_of_tables_names_the_line_of_that_entry(tmp_path):
    entries = "".join(f'\n[[range.transponders]]\nid = "{n}"\nlat = 47.0\nlon = -116.0\ndepth_m = {d}\n'
                      for n, d in (("a", 5), ("b", -5)))
    path = _spec(tmp_path, MINIMAL + entries)
    with pytest.raises(UserError) as err:
        load_spec(path)
    lines = path.read_text().splitlines()
    assert err.value.key == "range.transponders[1].depth_m"
    assert lines[err.value.line - 1].strip() == "depth_m = -5"


def test_range_centre_outside_the_operating_area_is_refused(tmp_path):
    area = "\n[area]\npolygon = [[47.0, -116.0], [47.1, -116.0], [47.1, -115.9], [47.0, -115.9]]\n"
    text = MINIMAL.replace("depth_m = 10.0", "depth_m = 10.0\ncentre = { lat = 47.2, lon = -115.95 }") + area
    err = _refused(tmp_path, text)
    assert err.key == "survey.centre" and "outside area.polygon" in err.message
    inside = text.replace("lat = 47.2", "lat = 47.05")
    assert load_spec(_spec(tmp_path, inside, name="inside.toml")).survey.centre.lat == 47.05
