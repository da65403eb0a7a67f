"""The helm's per-iteration shortcuts decide exactly as the full state machine they stand for.

Each shortcut (an idle behaviour with nothing unread on its `updates` variable, the skipped
completion re-check of a behaviour without a duration, the Decision built without its frozen
__init__, nav read straight from the blackboard) is checked against the plain path: the same
helm flown twice on the same inputs, once with the shortcuts switched off on every behaviour.
"""

import math

import numpy as np

from behaviors import load_helm, parse_bhv
from behaviors.blackboard import Blackboard
from behaviors.helm import Decision, _decision
from behaviors.objective import Domain
from behaviors.waypoint import Waypoint

BHV = """
initialize DEPLOY = false
initialize LEG = 1

Behavior = BHV_Waypoint
{
  name = leg001_transit
  condition = DEPLOY = true
  condition = LEG = 1
  endflag = LEG = 2
  updates = WPT_UPDATE_LEG1
  points = 0,40
  speed = 1.5
  capture_radius = 3
  lead = 6
}

Behavior = BHV_Waypoint
{
  name = leg002_transit
  condition = DEPLOY = true
  condition = LEG = 2
  endflag = LEG = 3
  updates = WPT_UPDATE_LEG2
  idleflag = L2_IDLE = $[CTR]
  points = 40,40
  speed = 1.2
  capture_radius = 3
}

Behavior = BHV_ConstantDepth
{
  name = hold
  condition = DEPLOY = true
  depth = 5
  duration = 12
  perpetual = true
  duration_status = HOLD_LEFT
}

Behavior = BHV_ConstantDepth
{
  name = dive
  condition = DEPLOY = true
  depth = 8
  duration = 7
  duration_reset = DIVE_RESET = go
  endflag = DIVE = done
}

Behavior = BHV_Timer
{
  name = clock
  condition = DEPLOY = true
  duration = 9
  endflag = CLOCK = done
}
"""


def plain(helm):
    """Switch the shortcuts off: every behaviour takes the full iteration every time."""
    for b in helm.behaviors:
        b._idle_is_bookkeeping = b._idle_is_quiet
        b._unread_updates = lambda: True
        b._recheck_can_complete = lambda: True
    return helm


def fly(helm, n=120):
    """A scripted mission: deploy, a leg change, updates to an idle and a running leg, a
    duration reset; nav from a vehicle that steers as told."""
    x, y, h, v = 0.0, 0.0, 10.0, 1.0
    out = []
    for i in range(n):
        t = 0.5 * i
        helm.bb.set_nav(x, y, h, v, 4.0)
        if i == 3:
            helm.post("DEPLOY", "true")
        if i == 20:
            helm.post("WPT_UPDATE_LEG2", "speed=1.8")      # to a leg that is idle
        if i == 25:
            helm.post("WPT_UPDATE_LEG1", "speed=1.1")      # to the running leg
        if i == 40:
            helm.post("DIVE_RESET", "go")
        if i == 60:
            helm.post("LEG", 2.0)
        d = helm.step(t)
        out.append(d)
        if d.ok and d.heading_deg is not None:
            h = d.heading_deg
            v = d.speed_mps
        x += v * 0.5 * math.sin(math.radians(h))
        y += v * 0.5 * math.cos(math.radians(h))
    return out


def build():
    return load_helm(parse_bhv(BHV), domain=Domain(max_speed_mps=3.0, max_depth_m=20.0,
                                                    optional=frozenset()))


def test_shortcuts_decide_as_the_full_state_machine_iteration_by_iteration():
    fast, slow = build(), plain(build())
    got, want = fly(fast), fly(slow)
    assert got == want
    states = {s for d in got for s in d.states.values()}
    assert {"idle", "active", "completed"} <= states      # the flight went through them all
    assert any(v == "done" for d in got for var, v in d.posts if var == "DIVE")
    assert any(var == "HOLD_LEFT" for d in got for var, _ in d.posts)


def test_an_update_to_an_idle_behaviour_is_read_while_it_is_idle():
    helm = build()
    fly(helm, 30)                                  # leg 2 idle when its update arrives
    leg2 = next(b for b in helm.behaviors if b.name == "leg002_transit")
    assert leg2.state == "idle"
    assert leg2.speed == 1.8 and leg2.good_updates == 1


def test_decision_built_without_its_init_equals_the_dataclass():
    values = (12.5, 7, 90.0, 1.5, None, "clear", (("DESIRED_HEADING", 90.0),),
              {"a": "active"}, {"MODE": "X"}, ("e",))
    fast, slow = _decision(*values), Decision(*values)
    assert fast == slow and repr(fast) == repr(slow) and fast.ok


def test_nav_read_straight_from_the_blackboard_equals_its_numeric_reading():
    bb = Blackboard()
    b = Waypoint(name="w", points=[(0, 10)], speed=1)
    b.attach(bb, Domain(), 0.0)
    for nav in ((1.25, -3.5, 370.0, 1.5, 2.0), ("1.25", "-3.5", "370", "1.5", "2"),
                (1.25, "-3.5", 10.0, "x", None)):
        for var, val in zip(("NAV_X", "NAV_Y", "NAV_HEADING", "NAV_SPEED", "NAV_DEPTH"), nav):
            if val is not None:
                bb.post(var, val)
        assert b.update_platform()
        want = (bb.num("NAV_X"), bb.num("NAV_Y"), bb.num("NAV_HEADING") % 360.0,
                bb.num("NAV_SPEED", 0.0), bb.num("NAV_DEPTH", 0.0))
        assert (b.osx, b.osy, b.osh, b.osv, b.osd) == want


def test_avoid_grid_of_one_contact_at_full_weight_is_the_weighted_sum():
    from behaviors.avoid import AvoidCollision
    from tests.test_behaviors_fast_paths import DOM, plain_avoid_hs

    bb = Blackboard("abe")
    beh = AvoidCollision(name="avoid", min_util_cpa_dist=0, max_util_cpa_dist=2, pwt_inner_dist=4,
                         pwt_outer_dist=8, completed_dist=16, pwt_grade="linear", time_on_leg=15)
    beh.attach(bb, DOM, 0.0)
    bb.set_contact("ben", 1.5, 0.5, 250.0, 1.4, 0.0, 0.0)
    ranges = []
    for k in range(12):                   # within 4 m (full weight), then out towards 8 m (part)
        t = 0.5 * k
        bb.time_s = t
        bb.set_nav(-0.4 * k, 0.1 * k, 12.0 * k, 1.2)
        if k == 6:
            bb.set_contact("ben", 2.0, 0.0, 200.0, 0.0, 0.0, t)     # stopped: no relative motion in some cells
        beh.time_s = t
        beh._posts = []
        obj = beh.on_run_state()
        cx, cy = bb.contacts["ben"].at(t)
        ranges.append(math.hypot(cx - beh.osx, cy - beh.osy))
        assert obj.hs.tobytes() == plain_avoid_hs(beh, bb, t).tobytes(), k
    assert min(ranges) <= 4.0 < max(ranges) < 8.0
