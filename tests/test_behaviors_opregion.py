"""BHV_OpRegion: leaving the polygon, going too deep or running too long all-stops the helm."""

from behaviors.helm import Helm
from behaviors.objective import Domain
from behaviors.opregion import OpRegion
from behaviors.waypoint import Waypoint
from tests.test_helm_vehicle import KinematicVehicle, fly

BOX = [(-50, -50), (50, -50), (50, 50), (-50, 50)]


def helm_with(op):
    wpt = Waypoint(name="out", points=[(200, 0)], speed=2.0)
    return Helm([wpt, op], domain=Domain(max_speed_mps=3.0))


def test_polygon_breach_posts_its_flag_and_all_stops():
    op = OpRegion(name="op", polygon=BOX, trigger_exit_time=1.0, breached_poly_flag="BREACH = poly")
    helm = helm_with(op)
    v = KinematicVehicle(heading_deg=90, speed_mps=2.0)
    decs = fly(helm, v, 60.0)
    first_stop = next(d for d in decs if d.allstop == "BehaviorError")
    assert v.x_m > 50.0
    assert helm.bb.get("BREACH") == "poly"
    # stopped within the debounce time plus one iteration of leaving the box
    assert first_stop.time_s <= (50.0 / 2.0) + 1.0 + 0.2
    assert first_stop.speed_mps == 0.0
    assert any("Polygon containment failure" in e for e in first_stop.errors)
    assert all(d.allstop == "BehaviorError" for d in decs if d.time_s > first_stop.time_s)


def test_inside_the_polygon_the_helm_keeps_deciding():
    op = OpRegion(name="op", polygon=BOX)
    helm = helm_with(op)
    decs = fly(helm, KinematicVehicle(heading_deg=90, speed_mps=2.0), 20.0)
    assert all(d.ok for d in decs[1:])


def test_depth_breach_all_stops():
    op = OpRegion(name="op", max_depth=20, breached_depth_flag="BREACH = depth")
    helm = helm_with(op)
    helm.bb.set_nav(0, 0, 90, 1.0, 25.0)
    d = helm.step(0.0)
    assert d.allstop == "BehaviorError" and helm.bb.get("BREACH") == "depth"


def test_max_time_breach_all_stops():
    op = OpRegion(name="op", max_time=30)
    helm = helm_with(op)
    decs = fly(helm, KinematicVehicle(), 40.0)
    stop = next(d for d in decs if not d.ok and d.allstop == "BehaviorError")
    assert 30.0 < stop.time_s <= 30.2
