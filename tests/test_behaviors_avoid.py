"""BHV_AvoidCollision: a contact on a collision course is passed at a safe distance."""

import math

from behaviors.avoid import AvoidCollision
from behaviors.helm import Helm
from behaviors.objective import Domain
from behaviors.waypoint import Waypoint
from tests.test_helm_vehicle import KinematicVehicle, fly


def run(with_avoid: bool):
    bhvs = [Waypoint(name="transit", points=[(0, 400)], speed=1.5)]
    if with_avoid:
        bhvs.append(AvoidCollision(name="avoid", pwt=300, pwt_inner_dist=60, pwt_outer_dist=200,
                                   min_util_cpa_dist=15, max_util_cpa_dist=40))
    helm = Helm(bhvs, domain=Domain(max_speed_mps=2.5))
    v = KinematicVehicle(x_m=0, y_m=0, heading_deg=0, speed_mps=1.5, turn_rate_dps=10)
    ranges = []

    def contact(h, t):
        # head-on: the contact comes south down the same line at 1.5 m/s
        cy = 300.0 - 1.5 * t
        h.bb.set_contact("henry", 0.0, cy, 180.0, 1.5, 0.0, t)
        ranges.append(math.hypot(v.x_m, v.y_m - cy))

    fly(helm, v, 150.0, each=contact)
    return min(ranges)


def test_head_on_contact_is_passed_outside_the_minimum_cpa_distance():
    assert run(with_avoid=False) < 2.0          # without the behaviour they would collide
    assert run(with_avoid=True) > 15.0


def test_far_contact_adds_no_objective():
    helm = Helm([AvoidCollision(name="avoid", pwt_outer_dist=200)], domain=Domain())
    helm.bb.set_nav(0, 0, 0, 1.0)
    helm.bb.set_contact("far", 0, 1000, 180, 1.0)
    d = helm.step(0.0)
    assert d.states["avoid"] == "running" and d.allstop == "NothingToDo"


def test_node_report_posts_feed_the_contact_ledger():
    helm = Helm([], ownship="abe")
    helm.bb.time_s = 5.0
    helm.post("NODE_REPORT", "NAME=henry,X=10,Y=-4,SPD=1.5,HDG=270,DEP=3,TIME=1000")
    helm.post("NODE_REPORT", "NAME=abe,X=0,Y=0,SPD=1,HDG=0")       # our own report is not a contact
    c = helm.bb.contacts["henry"]
    assert (c.x_m, c.y_m, c.heading_deg, c.speed_mps, c.depth_m) == (10, -4, 270, 1.5, 3)
    assert "abe" not in helm.bb.contacts
    x, y = c.at(7.0)                   # dead-reckoned 2 s west at 1.5 m/s
    assert abs(x - 7.0) < 1e-9 and abs(y + 4.0) < 1e-9
