"""The mission a MAVLink vehicle is sent is the planner's `NAME.waypoints` export, item for item."""

import dataclasses

from fleetplan.exports import wpl
from fleetplan.mavlink.download import read_wpl
from fleetplan.mavlink.mission_items import differences, plan_mission
from tests.plan_fixtures import synthetic_plan, synthetic_spec

NAV, SPEED = wpl.MAV_CMD_NAV_WAYPOINT, wpl.MAV_CMD_DO_CHANGE_SPEED


def _plan_with_launch():
    plan, spec = synthetic_plan(), synthetic_spec()
    launch = {"lat": spec.fleet.launch.lat, "lon": spec.fleet.launch.lon}
    return dataclasses.replace(plan, survey={"fleet": {"launch": launch}}), spec


def test_mission_items_equal_the_waypoints_export(tmp_path):
    plan, spec = _plan_with_launch()
    for path in wpl.write(plan, spec, tmp_path):
        exported = read_wpl(path)
        sent = plan_mission(plan, path.stem)
        assert differences(sent, exported, ignore_home=False) == []


def test_home_is_sequence_0_at_the_launch_point_on_the_surface():
    plan, spec = _plan_with_launch()
    home = plan_mission(plan, "auv1")[0]
    assert (home.seq, home.command, home.z) == (0, NAV, 0.0)
    assert abs(home.lat - spec.fleet.launch.lat) < 1e-7 and abs(home.lon - spec.fleet.launch.lon) < 1e-7


def test_waypoints_are_frame_3_with_depth_as_negative_altitude():
    plan = synthetic_plan()
    items = plan_mission(plan, "auv1")
    navs = [it for it in items[1:] if it.command == NAV]
    assert [it.waypoint for it in navs] == list(range(len(plan.vehicle("auv1").waypoints)))
    for it in navs:
        w = plan.vehicle("auv1").waypoints[it.waypoint]
        assert it.frame == 3
        assert abs(it.z + w.depth) < 1e-3          # float32 of metres: well under a millimetre
        assert abs(it.lat - w.lat) * 111e3 < 0.02    # 1e-7 deg is 1.1 cm


def test_speed_changes_where_a_leg_changes_speed():
    plan = synthetic_plan()
    items = plan_mission(plan, "auv1")
    speeds = [it.params[1] for it in items if it.command == SPEED]
    planned = []
    for w in plan.vehicle("auv1").waypoints[:-1]:
        if not planned or abs(w.speed - planned[-1]) > 1e-3:
            planned.append(w.speed)
    assert len(speeds) == len(planned)
    assert all(abs(a - b) < 1e-6 for a, b in zip(speeds, planned))
