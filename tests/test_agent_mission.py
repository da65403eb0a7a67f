"""Missions generated from plans: .bhv text that parses, round-trips and chains its legs."""

import math
import re

from behaviors import LaneRun, parse_bhv, write_bhv
from fleetplan.agent.mission import LegStaging, legs_of, mission_bhv, mission_helm
from tests.dryrun_fixtures import short_plan


def test_mission_text_round_trips_through_parse_bhv():
    text = mission_bhv(short_plan(), "auv1")
    once = write_bhv(parse_bhv(text, path="auv1.bhv"))
    twice = write_bhv(parse_bhv(once, path="auv1.bhv"))
    assert once == twice
    kinds = [b.kind for b in parse_bhv(text).behaviors]
    assert "BHV_LaneRun" in kinds and "BHV_Waypoint" in kinds and "BHV_OpRegion" in kinds
    assert "BHV_AvoidCollision" in kinds          # two vehicles: each avoids the other


def test_legs_chain_by_flags_and_the_last_completes_the_mission():
    plan = short_plan()
    text = mission_bhv(plan, "auv2")
    legs = legs_of(plan.vehicle("auv2"))
    for leg in legs:
        block = text.split(f"// LEG {leg.index}:")[1].split("// LEG")[0]
        assert f"condition = LEG = {leg.index}" in block
        nxt = "MISSION = complete" if leg.index == len(legs) else f"LEG = {leg.index + 1}"
        assert f"endflag = {nxt}" in block


def test_run_in_measure_and_run_out_become_one_lane_run_at_the_planned_gate():
    plan = short_plan()
    helm, _ = mission_helm(plan, "auv2")
    lanes = [b for b in helm.behaviors if isinstance(b, LaneRun)]
    assert len(lanes) == 1
    lane = lanes[0]
    east = plan.vehicle("auv2").waypoints[0].east
    # the ship heads north along east = 0: its starboard is east, the lane runs south
    assert math.isclose(lane.lane_offset, east, abs_tol=1e-3)
    assert math.isclose(lane.heading, 180.0, abs_tol=1e-3)
    assert math.isclose(lane.gate_time, plan.passes[0].t_gate, abs_tol=0.01)
    assert abs(lane.gate_along) < 1e-3


def test_staging_keeps_only_the_legs_within_reach_in_the_helm():
    plan = short_plan()
    helm, text = mission_helm(plan, "auv1")
    n_all = len(helm.behaviors)
    staging = LegStaging(helm)
    in_helm = {re.match(r"leg(\d+)", b.name).group(1) for b in helm.behaviors if b.name.startswith("leg")}
    assert in_helm == {"001", "002"}
    assert len(helm.behaviors) + sum(len(v) for v in staging.waiting.values()) == n_all
    helm.step(0.0)
    helm.post("LEG", 2)
    staging.sync()
    assert any(b.name.startswith("leg003") for b in helm.behaviors)


def test_a_formation_loiter_hands_over_at_its_planned_end_time():
    from fleetplan.agent.mission import loiter_deadlines
    from tests.plan_fixtures import synthetic_plan
    plan = synthetic_plan()                              # two vehicles, each with a loiter before the pass
    legs = legs_of(plan.vehicle("auv1"))
    loiter = next(leg for leg in legs if leg.kind == "loiter")
    deadlines = loiter_deadlines(plan, "auv1")
    assert deadlines == {loiter.index: loiter.t_end}
    helm, _ = mission_helm(plan, "auv1")
    staging = LegStaging(helm, deadlines=deadlines)
    helm.step(loiter.t_start)
    helm.post("LEG", float(loiter.index))
    staging.sync()
    helm.step(loiter.t_end - 1.0)
    staging.sync()
    assert helm.bb.num("LEG") == loiter.index           # still orbiting: its time is not up
    helm.step(loiter.t_end + 0.1)
    staging.sync()
    assert helm.bb.num("LEG") == loiter.index + 1
    assert any(b.name.startswith(f"leg{loiter.index + 1:03d}") for b in helm.behaviors)


def test_a_lone_vehicles_loiter_is_a_rendezvous_at_the_next_legs_start_and_time():
    import dataclasses

    from behaviors import Rendezvous
    from tests.plan_fixtures import synthetic_plan
    full = synthetic_plan()
    plan = dataclasses.replace(full, vehicles=full.vehicles[:1],
                               grid=tuple(g for g in full.grid if g.vehicle == "auv1"))
    helm, text = mission_helm(plan, "auv1")
    rv = [b for b in helm.behaviors if isinstance(b, Rendezvous)]
    assert len(rv) == 1 and "BHV_AvoidCollision" not in text     # no one to avoid
    loiter = next(leg for leg in legs_of(plan.vehicle("auv1")) if leg.kind == "loiter")
    end = loiter.waypoints[-1]
    assert math.isclose(rv[0].arrival_time, end.t, abs_tol=0.01)
    assert math.isclose(rv[0].point[0], end.east, abs_tol=0.01) and math.isclose(rv[0].point[1], end.north, abs_tol=0.01)


def _with_calibration_circles(plan, radius0_m: float = 16.0, spacing_m: float = 3.0):
    """The short plan with a one-turn calibration circle first, concentric per vehicle (as the
    planner makes them: the formation circles as a rigid body, lanes a spacing apart)."""
    from dataclasses import replace

    vehicles = []
    for k, vp in enumerate(plan.vehicles):
        r = radius0_m + spacing_m * k
        w0 = vp.waypoints[0]
        circle = []
        for i in range(13):
            a = 2 * math.pi * i / 12
            circle.append(replace(w0, t=i * (2 * math.pi * r / 12) / 1.5, north=w0.north - r + r * math.cos(a),
                                  east=r * math.sin(a), leg="calibrate", pass_index=None, lane=None))
        t_shift = circle[-1].t + 1.0
        rest = [replace(w, t=w.t + t_shift) for w in vp.waypoints]
        vehicles.append(replace(vp, waypoints=tuple(circle + rest)))
    return replace(plan, vehicles=tuple(vehicles))


def test_collision_avoidance_is_off_on_the_formations_concentric_calibration_circles():
    # a neighbour on the next circle, 3 m inboard and extrapolated straight while it turns, looks
    # like a collision course; steering away from it broke the circle (heading sweeps not one way)
    plan = _with_calibration_circles(short_plan())
    helm, text = mission_helm(plan, "auv2")
    assert "BHV_CalibrationCircle" in text
    helm.post("DEPLOY", True)
    r = 19.0
    helm.bb.time_s = 0.0
    helm.bb.post("NAV_X", 0.0)
    helm.bb.post("NAV_Y", plan.vehicle("auv2").waypoints[0].north)
    for var, val in (("NAV_DEPTH", 4.0), ("NAV_HEADING", 90.0), ("NAV_SPEED", 1.5)):
        helm.bb.post(var, val)
    decision = None
    for k in range(6):
        t = 0.5 * k
        n0 = plan.vehicle("auv2").waypoints[0].north
        helm.bb.set_contact("auv1", 0.5, n0 - 3.0, 60.0, 1.5, 4.0, time_s=t)    # inboard, closing
        decision = helm.step(t)
    assert decision.states["avoid"] == "idle"                    # no objective from the neighbour
    assert decision.states["leg001_calibrate"] == "active"       # the circle alone steers
    assert str(helm.bb.get("IN_FORMATION")).lower() == "true"
