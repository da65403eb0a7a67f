"""summary.json metrics on hand-made tracks whose answers follow from geometry."""

import numpy as np

from fleetplan.run_summary import grid_crossings, summarise_tracks
from tests.dryrun_fixtures import AUV_MPS, short_plan


def _ship(plan):
    tr = plan.ship_track
    return {"t": tr.t, "north_m": tr.north, "east_m": tr.east, "heading_deg": tr.heading_deg}


def _truth_along_plan(plan, name, *, east_offset=0.0, depth_offset=0.0, dt=0.1):
    """The planned track sampled at 10 Hz, shifted east (the ship's starboard) and down."""
    vp = plan.vehicle(name)
    t = np.arange(vp.waypoints[0].t, vp.waypoints[-1].t, dt)
    n, e, d = vp.position_at(t)
    z = np.zeros_like(t)
    return {"t": t, "north_m": n, "east_m": e + east_offset, "depth_m": d + depth_offset,
            "roll_deg": z, "pitch_deg": z, "heading_deg": z + 180.0, "speed_mps": z + AUV_MPS}


def _summary(plan, truth, nav=None):
    return summarise_tracks(plan, truth, nav or {}, _ship(plan), sim_s=100.0, wall_s=1.0)


def test_a_track_half_a_metre_off_its_lane_covers_every_point_and_is_half_a_metre_off():
    plan = short_plan()
    truth = {v.name: _truth_along_plan(plan, v.name, east_offset=0.5) for v in plan.vehicles}
    s = _summary(plan, truth)
    assert s["coverage"] == 1.0
    assert abs(s["cross_track_m"]["mean"] - 0.5) < 1e-6
    assert abs(s["cross_track_m"]["p95"] - 0.5) < 1e-6
    assert s["depth_excursions"]["samples"] == 0


def test_off_lane_or_off_depth_points_are_not_covered():
    plan = short_plan()
    truth = {"auv1": _truth_along_plan(plan, "auv1", east_offset=1.5),       # beyond 1 m
             "auv2": _truth_along_plan(plan, "auv2", depth_offset=1.2)}      # 1.2 m too deep
    s = _summary(plan, truth)
    assert s["coverage"] == 0.0
    assert s["vehicles"]["auv2"]["depth_excursions"]["samples"] > 0
    assert abs(s["vehicles"]["auv2"]["depth_error_m"]["mean"] - 1.2) < 1e-6


def test_a_vehicle_that_never_came_covers_nothing_and_the_others_count():
    plan = short_plan()
    truth = {"auv1": _truth_along_plan(plan, "auv1")}
    s = _summary(plan, truth)
    n1 = sum(1 for g in plan.grid if g.vehicle == "auv1")
    assert s["grid_points_covered"] == n1
    assert s["coverage"] == n1 / len(plan.grid)
    assert s["vehicles"]["auv2"]["coverage"] == 0.0


def test_nav_error_is_the_horizontal_distance_to_the_truth_once_fixed():
    plan = short_plan()
    truth = {v.name: _truth_along_plan(plan, v.name) for v in plan.vehicles}
    tr = truth["auv1"]
    t = tr["t"][::5]
    nav = {"auv1": {"t": t, "north_m": np.interp(t, tr["t"], tr["north_m"]) + 0.3,
                    "east_m": np.interp(t, tr["t"], tr["east_m"]) - 0.4,
                    "fixed": np.where(t > t[10], 1.0, 0.0)}}
    nav["auv1"]["north_m"][:10] += 50.0          # before the fix: not counted
    s = _summary(plan, truth, nav)
    assert abs(s["vehicles"]["auv1"]["nav_error_m"]["mean"] - 0.5) < 1e-6
    assert s["vehicles"]["auv1"]["nav_error_m"]["n"] == len(t) - 11


def test_grid_crossing_interpolates_between_samples():
    # a track crossing x = 0 between samples at x = +1 and x = -3, y rising linearly
    t = np.array([0.0, 1.0, 2.0])
    x = np.array([5.0, 1.0, -3.0])
    y = np.array([0.0, 1.0, 2.0])
    found, yy, dd = grid_crossings(np.array([[0.0, 1.2]]), t, x, y, y * 0 + 4.0)
    assert found[0] and abs(yy[0] - 1.25) < 1e-12 and dd[0] == 4.0


def test_track_keeping_counts_the_pass_not_a_transit_far_off_the_lane_that_the_ship_sweeps_past():
    # before its pass the vehicle waits 80 m to starboard of the ship's track while the ship
    # steams by: its ship-frame x sweeps the grid's extent there too, 80 m off every lane
    plan = short_plan()
    tr = plan.ship_track
    truth = {}
    for v in plan.vehicles:
        on = _truth_along_plan(plan, v.name, east_offset=0.5)
        t_wait = np.arange(on["t"][0] - 60.0, on["t"][0], 0.1)
        n_wait = np.full_like(t_wait, np.interp(on["t"][0] - 30.0, tr.t, tr.north))
        wait = {"t": t_wait, "north_m": n_wait, "east_m": np.full_like(t_wait, 80.0),
                "depth_m": np.full_like(t_wait, on["depth_m"][0])}
        truth[v.name] = {k: np.concatenate([wait.get(k, np.zeros_like(t_wait) + on[k][0]), on[k]]) for k in on}
    s = _summary(plan, truth)
    assert s["coverage"] == 1.0
    assert abs(s["cross_track_m"]["mean"] - 0.5) < 1e-6
    assert s["cross_track_within_1m"] == 1.0
