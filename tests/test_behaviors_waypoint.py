"""BHV_Waypoint: order, repeat, lead, capture and slip radii, wptflag and cycleflag."""

import math

import pytest

from behaviors.helm import Helm
from behaviors.objective import Domain
from behaviors.waypoint import Waypoint
from tests.test_helm_vehicle import KinematicVehicle, fly

SQUARE = [(0, 60), (60, 60), (60, 0)]
DOM = Domain(max_speed_mps=3.0)


def hits(decisions, var="HIT"):
    return [val for d in decisions for v, val in d.posts if v == var]


def run(wpt, vehicle=None, t_end=600.0):
    helm = Helm([wpt], domain=DOM)
    v = vehicle or KinematicVehicle(speed_mps=1.5)
    decs = fly(helm, v, t_end, until=lambda h, t: not h.behaviors)
    return helm, v, decs


def test_points_are_visited_in_order_and_wptflag_names_the_point_reached():
    wpt = Waypoint(name="w", points=SQUARE, speed=1.5, capture_radius=4, wptflag="HIT = $(PX),$(PY)")
    helm, v, decs = run(wpt)
    assert hits(decs) == ["0,60", "60,60", "60,0"]
    assert wpt.state == "completed"


def test_order_reverse_visits_the_points_backwards():
    wpt = Waypoint(name="w", points=SQUARE, speed=1.5, order="reverse", capture_radius=4,
                   wptflag="HIT = $(PX),$(PY)")
    _, _, decs = run(wpt)
    assert hits(decs) == ["60,0", "60,60", "0,60"]


def test_repeat_makes_extra_passes_and_cycleflag_posts_after_each():
    wpt = Waypoint(name="w", points=SQUARE, speed=2.0, repeat=2, capture_radius=4,
                   cycleflag="LAP = $[CTR]", endflag="DONE = true")
    _, _, decs = run(wpt, t_end=1500.0)
    assert len(hits(decs, "LAP")) == 3
    assert hits(decs, "DONE") == ["true"]


def test_point_counts_as_reached_inside_the_capture_radius():
    wpt = Waypoint(name="w", points=[(0, 50)], speed=1.0, capture_radius=3, slip_radius=3)
    helm, v, decs = run(wpt)
    assert wpt.state == "completed"
    assert math.hypot(v.x_m, v.y_m - 50) < 3.0 + 0.2


def test_slip_radius_counts_a_near_miss_once_the_range_opens():
    # a vehicle that cannot turn passes 8 m from the point: outside capture, inside slip
    v = KinematicVehicle(x_m=0, y_m=0, heading_deg=90, speed_mps=1.5, turn_rate_dps=0.0)
    closest = []
    wpt = Waypoint(name="w", points=[(60, 8)], speed=1.5, capture_radius=3, slip_radius=15)
    helm = Helm([wpt], domain=DOM)
    fly(helm, v, 200.0, until=lambda h, t: not h.behaviors,
        each=lambda h, t: closest.append(math.hypot(v.x_m - 60, v.y_m - 8)))
    assert wpt.state == "completed"
    assert 3.0 < min(closest) < 15.0


def test_without_slip_radius_a_near_miss_does_not_count():
    v = KinematicVehicle(x_m=0, y_m=0, heading_deg=90, speed_mps=1.5, turn_rate_dps=0.0)
    wpt = Waypoint(name="w", points=[(60, 8)], speed=1.5, capture_radius=3, slip_radius=0)
    helm = Helm([wpt], domain=DOM)
    fly(helm, v, 80.0)
    assert wpt.state != "completed"


@pytest.mark.parametrize("lead,expected_deg", [(10.0, math.degrees(math.atan2(10, 20))),
                                               (-1.0, math.degrees(math.atan2(50, 20)))])
def test_lead_steers_to_a_point_that_far_along_the_leg(lead, expected_deg):
    wpt = Waypoint(name="w", points=[(0, 0), (100, 0)], speed=1.5, lead=lead, capture_radius=2)
    helm = Helm([wpt], domain=DOM)
    helm.bb.set_nav(0, 0, 90, 1.5)
    helm.step(0.0)                                # reaches (0, 0)
    helm.bb.set_nav(50, -20, 90, 1.5)             # 20 m south of the leg, halfway along
    d = helm.step(0.1)
    assert abs(d.heading_deg - expected_deg) <= 1.0
    assert abs(d.speed_mps - 1.5) <= DOM.speed_step_mps


def test_points_update_mid_run_restarts_the_list():
    wpt = Waypoint(name="w", points=[(0, 100)], speed=1.5, updates="WPT_UPDATE")
    helm = Helm([wpt], domain=DOM)
    helm.bb.set_nav(0, 0, 0, 1.5)
    assert abs(helm.step(0.0).heading_deg - 0.0) <= 1.0
    helm.post("WPT_UPDATE", "points=100,0 # speed=2.0")
    d = helm.step(0.1)
    assert abs(d.heading_deg - 90.0) <= 1.0 and abs(d.speed_mps - 2.0) < 1e-9


def test_lead_damper_lengthens_the_lead_near_the_trackline():
    # 1 m off the leg with lead 10 and lead_damper 4: damper factor 1 + 2 (1 - 1/4) = 2.5
    wpt = Waypoint(name="w", points=[(0, 0), (200, 0)], speed=1.5, lead=10, lead_damper=4, capture_radius=2)
    helm = Helm([wpt], domain=DOM)
    helm.bb.set_nav(0, 0, 90, 1.5)
    helm.step(0.0)
    helm.bb.set_nav(50, -1, 90, 1.5)
    d = helm.step(0.1)
    assert abs(d.heading_deg - math.degrees(math.atan2(25.0, 1.0))) <= 1.0
    assert helm.bb.get("WPT_STAT").startswith("vname=,behavior-name=w,index=1")
