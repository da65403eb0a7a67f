"""BHV_Loiter and BHV_StationKeep."""

import math

from behaviors.helm import Helm
from behaviors.loiter import Loiter, StationKeep
from behaviors.objective import Domain
from tests.test_helm_vehicle import KinematicVehicle, fly

DOM = Domain(max_speed_mps=3.0)


def test_loiter_circulates_the_polygon_and_never_completes():
    lo = Loiter(name="lo", polygon="format=radial, x=0, y=100, radius=30, pts=6", speed=1.5,
                clockwise="true", radius=4, nm_radius=10)
    helm = Helm([lo], domain=DOM)
    v = KinematicVehicle(speed_mps=1.5)
    indices, dist = [], []
    fly(helm, v, 600.0, each=lambda h, t: (indices.append(h.bb.get("LOITER_INDEX")),
                                            dist.append(math.hypot(v.x_m, v.y_m - 100))))
    assert lo.state == "active"
    changes = sum(1 for a, b in zip(indices, indices[1:]) if a is not None and b != a)
    assert changes >= 12                            # at least two laps of six vertices
    assert max(dist[3000:]) < 30.0 + 6.0            # stays on the polygon once there


def test_loiter_center_assign_moves_the_polygon():
    lo = Loiter(name="lo", polygon="radial:: x=0, y=0, radius=20, pts=8", speed=1.0, updates="UP_LOITER")
    helm = Helm([lo], domain=DOM)
    helm.bb.set_nav(0, 0, 0, 1)
    helm.step(0.0)
    helm.post("UP_LOITER", "center_assign=200,100")
    helm.step(0.1)
    cx, cy = lo.polygon.centroid()
    assert math.isclose(cx, 200, abs_tol=1e-6) and math.isclose(cy, 100, abs_tol=1e-6)


def test_station_keep_transits_fast_and_drifts_inside_the_inner_radius():
    sk = StationKeep(name="sk", station_pt="0,100", inner_radius=5, outer_radius=15,
                     outer_speed=1.0, transit_speed=2.0)
    helm = Helm([sk], domain=DOM)
    helm.bb.set_nav(0, 0, 90, 1.0)
    d = helm.step(0.0)
    assert d.speed_mps == 2.0 and abs(d.heading_deg - 0.0) <= 1.0
    helm.bb.set_nav(0, 98, 90, 1.0)
    assert helm.step(0.1).speed_mps == 0.0


def test_station_keep_with_min_speed_orbits_instead_of_stopping():
    sk = StationKeep(name="sk", station_pt="0,50", inner_radius=10, outer_radius=30,
                     transit_speed=2.0, min_speed=0.8)
    helm = Helm([sk], domain=DOM)
    v = KinematicVehicle(speed_mps=1.0)
    decs = fly(helm, v, 400.0)
    late = [d.speed_mps for d in decs[1500:]]
    assert min(late) >= 0.8 - 1e-9
    assert math.hypot(v.x_m, v.y_m - 50) < 30.0
