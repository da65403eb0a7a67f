"""The autopilot's guidance (for mixed-fleet dry runs) flies the uploaded mission as ArduSub does."""

import math

import pytest

from fleetplan.mavlink.autopilot import AutopilotGuidance
from tests.plan_fixtures import synthetic_plan


def _at(g, north, east, depth, now):
    g.bb.set_nav(east, north, 0.0, 1.0, depth)
    return g.step(now)


def _leg(plan, k):
    a, b = plan.vehicle("auv1").waypoints[k], plan.vehicle("auv1").waypoints[k + 1]
    return a, b


def test_nothing_is_commanded_before_deploy():
    g = AutopilotGuidance(synthetic_plan(), "auv1", keep_schedule=False)
    assert not _at(g, 0.0, 0.0, 0.0, 0.0).ok


def test_it_steers_back_onto_the_leg_line_not_just_at_the_waypoint():
    plan = synthetic_plan()
    g = AutopilotGuidance(plan, "auv1", keep_schedule=False)
    g.post("DEPLOY", "true")
    a, b = _leg(plan, 1)                      # the first loiter side, 30 m north at 10 m depth
    g.seq = next(i for i, (it, *_r) in enumerate(g.targets) if it.waypoint == 2)
    g._prev = (a.north, a.east, a.depth)
    # 5 m to the east of the line, a third of the way along
    n = a.north + (b.north - a.north) / 3
    d = _at(g, n, a.east + 5.0, a.depth, 10.0)
    leg_course = math.degrees(math.atan2(b.east - a.east, b.north - a.north)) % 360
    off = (d.heading_deg - leg_course + 180) % 360 - 180
    assert d.ok and off < -20.0               # turned toward the line (west of the leg's course)
    assert d.depth_m == pytest.approx(a.depth, abs=0.01)


def test_a_waypoint_inside_its_acceptance_radius_is_reached_and_the_next_speed_applies():
    plan = synthetic_plan()
    g = AutopilotGuidance(plan, "auv1", keep_schedule=False)
    g.post("DEPLOY", "true")
    w0, w1 = _leg(plan, 0)
    _at(g, w0.north, w0.east, w0.depth, 0.0)       # at the launch point: on to waypoint 1
    seq0 = g.seq
    d = _at(g, w1.north + 1.0, w1.east, w1.depth, 100.0)   # 1 m from waypoint 1 (radius 2 m)
    assert g.seq > seq0 and d.ok
    assert d.speed_mps == pytest.approx(w1.speed, abs=1e-6)    # the DO_CHANGE_SPEED after it


def test_the_mission_completes_after_the_last_waypoint():
    plan = synthetic_plan()
    g = AutopilotGuidance(plan, "auv1", keep_schedule=False)
    g.post("DEPLOY", "true")
    for k, w in enumerate(plan.vehicle("auv1").waypoints):
        d = _at(g, w.north, w.east, w.depth, float(k))
    assert g.bb.get("MISSION") == "complete" and not d.ok
