"""A vehicle driven by the helm flies real MOOS-IvP missions from ../shared/data/moos-ivp."""

import math

from behaviors.bhv import load_helm, read_bhv_file
from behaviors.objective import Domain
from tests.conftest import shared_path
from tests.test_helm_vehicle import KinematicVehicle, fly


def test_alpha_mission_flies_its_survey_and_returns_home():
    """s1_alpha: DEPLOY starts the survey polygon; its endflag RETURN=true starts the return leg,
    whose endflags post MISSION=complete.  Vehicle starts at the return point (0,-20)."""
    bhv = read_bhv_file(shared_path("moos-ivp", "s1_alpha__alpha.bhv"))
    helm = load_helm(bhv, domain=Domain(max_speed_mps=4.0))
    v = KinematicVehicle(x_m=0.0, y_m=-20.0, heading_deg=0.0, turn_rate_dps=20.0, accel_mps2=0.5)
    visited = []

    def each(h, t):
        if abs(t - 1.0) < 1e-6:
            h.post("DEPLOY", "true")
        nxt = h.bb.get("NEXT")
        if nxt and (not visited or visited[-1] != nxt):
            visited.append(nxt)

    decs = fly(helm, v, 1200.0, each=each, until=lambda h, t: h.bb.get("MISSION") == "complete")
    assert helm.bb.get("MISSION") == "complete"
    # the survey visited every polygon vertex in order, then came back within capture radius
    assert visited[:5] == ["60,-40", "60,-160", "150,-160", "180,-100", "150,-40"]
    assert math.hypot(v.x_m - 0.0, v.y_m + 20.0) < 2.0 + 0.5
    assert helm.bb.get("DEPLOY") == "false" and helm.bb.get("RETURN") == "false"
    # cruise at the survey's speed_alt (use_alt_speed = true) on the straight legs
    survey_speeds = [d.speed_mps for d in decs if d.ok and d.states.get("waypt_survey") == "active"]
    assert abs(sorted(survey_speeds)[len(survey_speeds) // 2] - 1.2) <= 0.05
    assert decs[-1].time_s < 1200.0


def test_delta_mission_dives_loiters_and_respects_max_depth():
    """s4_delta (a UUV mission): modes ACTIVE:LOITERING; its ConstantDepth, moved to 10 m through
    its `updates = DEPTH_VALUE`, against MaxDepth 7 m (tolerance 1 m) at twice the priority."""
    bhv = read_bhv_file(shared_path("moos-ivp", "s4_delta__delta.bhv"))
    helm = load_helm(bhv, domain=Domain(max_speed_mps=3.0, max_depth_m=100.0))
    v = KinematicVehicle(x_m=0.0, y_m=0.0)

    def each(h, t):
        if abs(t - 1.0) < 1e-6:
            h.post("DEPLOY", "true")
            h.post("PSURFACE", "false")
            h.post("DEPTH_VALUE", "depth=10")

    decs = fly(helm, v, 120.0, each=each)
    assert helm.bb.get("MODE") == "ACTIVE:LOITERING"
    assert decs[-1].ok
    assert decs[-1].depth_m == 7.0              # MaxDepth (pwt 200) holds it at 7 m, not 10
    assert 6.5 < v.depth_m <= 7.0 + 1e-9
