"""Mission delivery: what a vehicle receives is what the plan says, and fast to take aboard."""

import json

from fleetplan.fleet.dispatcher import _plan_doc, brief_plan
from fleetplan.fleet.plan_doc import plan_from_doc
from fleetplan.plan import read_plan
from tests.fleet_fixtures import plan_small


def _same_plan(a, b):
    assert a.epoch == b.epoch and a.origin == b.origin
    assert [v.name for v in a.vehicles] == [v.name for v in b.vehicles]
    for va, vb in zip(a.vehicles, b.vehicles):
        assert va.waypoints == vb.waypoints
    assert a.passes == b.passes and [p.extra for p in a.passes] == [p.extra for p in b.passes]
    assert a.grid == b.grid
    assert (a.ship, a.survey, a.summary, a.extra) == (b.ship, b.survey, b.summary, b.extra)
    for k in ("t", "north", "east", "heading_deg"):
        assert list(getattr(a.ship_track, k)) == list(getattr(b.ship_track, k))


def test_plan_built_in_memory_equals_the_plan_read_from_its_file(tmp_path):
    plan_dir = plan_small(tmp_path)
    doc = json.loads((plan_dir / "plan.json").read_text())
    _same_plan(plan_from_doc(doc), read_plan(plan_dir))


def test_vehicles_part_of_the_plan_keeps_its_own_waypoints_exactly(tmp_path):
    plan = read_plan(plan_small(tmp_path))
    name = plan.vehicles[-1].name
    got = plan_from_doc(json.loads(json.dumps(brief_plan(_plan_doc(plan), name))))
    assert got.vehicle(name).waypoints == plan.vehicle(name).waypoints
    assert got.grid == () and len(got.ship_track.t) <= 2
    assert [v.name for v in got.vehicles] == [v.name for v in plan.vehicles]


def test_malformed_plan_in_a_mission_is_a_bad_message_not_a_crash(tmp_path):
    import pytest

    from fleetplan.bus.messages import BadMessage

    doc = json.loads((plan_small(tmp_path) / "plan.json").read_text())
    doc["vehicles"][0]["waypoints"][0]["leg"] = "teleport"
    with pytest.raises(BadMessage, match="teleport"):
        plan_from_doc(doc)
    with pytest.raises(BadMessage, match="format"):
        plan_from_doc({"format": "x"})
    del doc["epoch"]
    with pytest.raises(BadMessage, match="epoch"):
        plan_from_doc(doc)
