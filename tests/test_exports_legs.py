"""Leg groups: what one MOOS behaviour flies, and what schedule.csv's bhv_leg points to."""

from __future__ import annotations

import math

import pytest

from fleetplan.exports.legs import MIN_LEG_M, leg_groups, segments
from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.plan import VehiclePlan, Waypoint

O = Origin(47.98, -116.56)


def vehicle(steps) -> VehiclePlan:
    """Waypoints from (north, east, depth, speed, leg) steps; times from distance over speed."""
    wps, t = [], 0.0
    for i, (n, e, d, v, leg) in enumerate(steps):
        if i:
            pn, pe = steps[i - 1][:2]
            t += math.hypot(n - pn, e - pe) / steps[i - 1][3]
        lat, lon = ned_to_geodetic(n, e, O)
        wps.append(Waypoint(t, n, e, d, float(lat), float(lon), v, leg))
    return VehiclePlan("v", tuple(wps))


def test_a_dive_start_point_a_metre_away_joins_the_leg_after_it():
    v = vehicle([(0, 0, 0, 1.777, "transit"), (1.3, 0, 0.2, 1.779, "transit"),
                 (40, 0, 10, 1.5, "run_in"), (80, 0, 10, 0, "recover")])
    g = leg_groups(v)
    assert [x.number for x in g] == [1, 2]
    assert [s.index for s in g[0].segments] == [0, 1]      # the 1.3 m piece flies with its successor
    assert g[0].speed_mps == pytest.approx(1.779) and g[0].kind == "transit"


def test_speeds_within_a_centimetre_per_second_share_a_leg_and_keep_its_duration():
    v = vehicle([(0, 0, 10, 1.752, "transit"), (30, 0, 10, 1.750, "transit"),
                 (60, 0, 10, 1.40, "transit"), (90, 0, 10, 0, "recover")])
    g = leg_groups(v)
    assert len(g) == 2
    assert g[0].path_m / g[0].speed_mps == pytest.approx(g[0].t_end - g[0].t_start, abs=1e-9)


def test_kind_pass_or_depth_change_starts_a_new_leg():
    v = vehicle([(0, 0, 10, 1.5, "run_in"), (40, 0, 10, 1.5, "measure"), (160, 0, 10, 1.5, "run_out"),
                 (180, 0, 10, 1.5, "run_out"), (200, 0, 5, 0, "recover")])
    kinds = [(x.kind, x.depth_m) for x in leg_groups(v)]
    assert kinds == [("run_in", 10), ("measure", 10), ("run_out", 10), ("run_out", 5)]


def test_every_moving_segment_belongs_to_exactly_one_leg():
    v = vehicle([(0, 0, 0, 1.2, "transit"), (0.5, 0, 0, 1.2, "transit"), (0.5, 0, 0, 1.0, "transit"),
                 (30, 0, 10, 1.0, "loiter"), (30, 30, 10, 1.0, "loiter"), (31, 30, 10, 0, "recover")])
    moving = [s.index for s in segments(v) if s.moves]
    flown = [s.index for g in leg_groups(v) for s in g.segments]
    assert flown == moving
    assert all(g.length_m >= MIN_LEG_M for g in leg_groups(v))
