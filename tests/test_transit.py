"""Transits and loiters: feasible for a torpedo AUV (turn radius, speed range, no hovering),
inside the operating area, out of keep-out zones, separated, and within endurance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon

from fleetplan.geodesy import geodetic_to_ned
from fleetplan.planner import make_plan
from fleetplan.plan import LEGS
from fleetplan.spec import load_spec
from fleetplan.tracks import read_track
from fleetplan.transit import Pose, advance, circle, dubins, fit_time, path_end, sample, with_speeds
from tests.conftest import MISSIONS

BUNDLED = MISSIONS / "bundled"


@pytest.fixture(scope="module")
def bundled():
    spec = load_spec(BUNDLED / "survey.toml")
    plan = make_plan(read_track(BUNDLED / "ship_track.csv"), spec, optimise=False)
    return plan, spec


@pytest.mark.parametrize("goal", [Pose(100, 0, 0), Pose(0, 30, math.pi), Pose(-40, -10, 2.0), Pose(5, 5, 4.0)])
def test_dubins_paths_end_at_the_goal_pose_and_are_no_shorter_than_the_straight_line(goal):
    start = Pose(0, 0, 0.3)
    paths = dubins(start, goal, 8.0)
    assert paths
    for segs in paths:
        end = path_end(start, segs)
        assert math.hypot(end.n - goal.n, end.e - goal.e) < 1e-6
        assert abs((end.theta - goal.theta + math.pi) % (2 * math.pi) - math.pi) < 1e-6
        assert sum(s.length for s in segs) >= math.hypot(goal.n, goal.e) - 1e-9
    lengths = [sum(s.length for s in p) for p in paths]
    assert lengths == sorted(lengths)


def test_dubins_straight_ahead_is_a_straight_line():
    segs = dubins(Pose(0, 0, 0), Pose(50, 0, 0), 8.0)[0]
    assert [s.kind for s in segs] == ["S"] and segs[0].length == pytest.approx(50.0)


def test_arc_points_lie_on_the_circle_of_the_turn_radius():
    seg = circle(10.0, "R", "loiter")
    start = Pose(0, 0, 0)
    centre = start.side(10.0)
    for s in np.linspace(0, seg.length, 17):
        p = advance(start, seg, s)
        assert math.hypot(p.n - centre[0], p.e - centre[1]) == pytest.approx(10.0)


def test_slack_is_absorbed_by_whole_loiter_laps_at_speeds_in_range():
    segs = dubins(Pose(0, 0, 0), Pose(200, 100, 1.0), 25.0)[0]
    lap = 2 * math.pi * 25.0
    for T in (200.0, 600.0, 1800.0):
        fit = fit_time(segs, lap, T, 1.5, (0.8, 2.0), (1.0, 1.4))
        assert fit is not None
        laps, vs, va = fit
        assert 0.8 <= vs <= 2.0 and 1.0 <= va <= 1.4
        flown = with_speeds(list(segs) + [circle(25.0, "R", "loiter")] * laps, vs, va)
        _, _, t_end = sample(Pose(0, 0, 0), 0.0, flown)
        assert t_end == pytest.approx(T, abs=1e-6)
    assert fit_time(segs, lap, 10.0, 1.5, (0.8, 2.0), (1.0, 1.4)) is None   # too little time


def test_every_vehicle_launches_and_is_recovered_at_the_launch_point(bundled):
    plan, spec = bundled
    ln, le, _ = geodetic_to_ned(spec.fleet.launch.lat, spec.fleet.launch.lon, plan.origin)
    for v in plan.vehicles:
        first, last = v.waypoints[0], v.waypoints[-1]
        assert math.hypot(first.north - ln, first.east - le) < 0.01 and first.depth == 0.0
        assert math.hypot(last.north - ln, last.east - le) < 0.01 and last.depth == 0.0
        assert last.speed == 0.0 and last.leg == "recover"


def test_legs_follow_the_mission_order(bundled):
    plan, _ = bundled
    for v in plan.vehicles:
        legs = [w.leg for w in v.waypoints]
        assert set(legs) <= set(LEGS)
        compact = [l for i, l in enumerate(legs) if i == 0 or l != legs[i - 1]]
        assert compact[:2] == ["transit", "calibrate"]
        for k in range(len(plan.passes)):
            on = [w.leg for w in v.waypoints if w.pass_index == k]
            assert on == ["run_in", "measure", "run_out"]
        assert compact[-1] == "recover"
        outside = [w for w in v.waypoints if w.leg not in ("run_in", "measure", "run_out")]
        assert all(w.pass_index is None and w.lane is None for w in outside)


def test_speeds_stay_in_range_and_vehicles_never_stop(bundled):
    plan, spec = bundled
    v_min, _, v_max = spec.fleet.speed_mps
    for v in plan.vehicles:
        a = v.arrays()
        flown = np.sqrt(np.diff(a["north"]) ** 2 + np.diff(a["east"]) ** 2 + np.diff(a["depth"]) ** 2) / np.diff(a["t"])
        assert np.all(flown >= v_min - 1e-3) and np.all(flown <= v_max + 1e-3)


def test_calibration_is_a_full_circle_at_depth_well_away_from_the_ship(bundled):
    plan, spec = bundled
    for v in plan.vehicles:
        cal = [(a, b) for a, b in zip(v.waypoints, v.waypoints[1:]) if a.leg == "calibrate"]
        assert cal
        turned = 0.0
        for a, b in cal:
            assert a.depth == pytest.approx(spec.survey.depth_m)
        heads = [math.atan2(b.east - a.east, b.north - a.north) for a, b in cal]
        turned = sum(abs((h2 - h1 + math.pi) % (2 * math.pi) - math.pi) for h1, h2 in zip(heads, heads[1:]))
        assert math.degrees(turned) >= 330.0         # the chords of a full circle
        t = np.array([a.t for a, _ in cal])
        n, e, _ = v.position_at(t)
        sn, se, _ = plan.ship_track.at(t)
        assert np.min(np.hypot(sn - n, se - e)) >= 100.0


def test_paths_stay_inside_the_area_and_out_of_the_keep_out_zone(bundled):
    plan, spec = bundled

    def poly(pts):
        n, e, _ = geodetic_to_ned([p.lat for p in pts], [p.lon for p in pts], plan.origin)
        return Polygon(np.stack([n, e], 1))

    area, keep = poly(spec.area.polygon), [poly(k) for k in spec.area.keep_out]
    for v in plan.vehicles:
        a = v.arrays()
        line = LineString(np.stack([a["north"], a["east"]], 1))
        assert area.covers(line)
        assert not any(k.intersects(line) for k in keep)


def test_vehicles_keep_their_separation_at_all_times(bundled):
    plan, spec = bundled
    t = np.arange(plan.summary["t_start"], plan.summary["t_end"], 0.2)
    P, on = [], []
    for v in plan.vehicles:
        n, e, _ = v.position_at(t)
        P.append(np.stack([n, e], 1))
        on.append((t >= v.waypoints[0].t) & (t <= v.waypoints[-1].t))
    P, on = np.array(P), np.array(on)
    worst = np.inf
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            both = on[i] & on[j]
            if both.any():
                worst = min(worst, float(np.min(np.linalg.norm(P[i, both] - P[j, both], axis=1))))
    assert worst >= spec.fleet.min_separation_m


def test_slack_between_passes_becomes_loiter_circles_not_stops(bundled):
    plan, spec = bundled
    v = plan.vehicles[0]
    loiter = [w for w in v.waypoints if w.leg == "loiter"]
    assert loiter                           # the bundled ship turns for longer than the AUVs need
    assert all(w.speed >= spec.fleet.speed_mps[0] for w in loiter)


@pytest.mark.parametrize("half_width, v_min, v_max", [(9.0, 0.8, 2.0), (73.5, 0.8, 2.0), (9.0, 1.2, 1.7)])
def test_rigid_turns_keep_inner_and_outer_vehicles_within_radius_and_speed(half_width, v_min, v_max):
    from fleetplan.formation import arc_speed_range, rigid_turn_radius
    rho = rigid_turn_radius(half_width, 8.0, v_min, v_max)
    lo, hi = arc_speed_range(rho, half_width, v_min, v_max)
    assert rho - half_width >= 8.0
    assert lo < hi
    for v_c in (lo, hi):
        assert v_c * (rho - half_width) / rho >= v_min and v_c * (rho + half_width) / rho <= v_max


def test_lanes_are_centred_on_the_ship_track_at_the_lane_spacing():
    from fleetplan.formation import grid_x, lane_offsets
    y = lane_offsets(7, 3.0)
    assert y.tolist() == [-9.0, -6.0, -3.0, 0.0, 3.0, 6.0, 9.0]
    x = grid_x((-60.0, 60.0), 1.0)
    assert len(x) == 121 and x[0] == -60.0 and x[-1] == 60.0
