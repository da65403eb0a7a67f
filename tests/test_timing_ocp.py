"""The unicycle transit OCP: on the lane, on heading, at speed, on time; within its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, box

from fleetplan.errors import UserError
from fleetplan.spec import FleetSection
from fleetplan.timing.transit_ocp import plan_transit

FLEET = FleetSection(vehicles=("a",), speed_mps=(0.8, 1.5, 2.0), turn_radius_m=8.0)


def test_transit_arrives_at_the_pose_at_speed_on_time_within_limits():
    res = plan_transit((0.0, 0.0, 0.0), (120.0, 60.0, math.pi / 2), 110.0, FLEET, v_end=1.5)
    assert res.success, res.status
    assert math.hypot(res.north[-1] - 120.0, res.east[-1] - 60.0) < 1e-3
    assert abs(math.remainder(res.heading_rad[-1] - math.pi / 2, 2 * math.pi)) < 1e-3
    assert res.speed[-1] == pytest.approx(1.5, abs=1e-6)
    assert res.t[-1] == 110.0
    assert res.speed.min() >= 0.8 - 1e-6 and res.speed.max() <= 2.0 + 1e-6
    # never turns tighter than the turn radius at the speed it flies
    assert np.all(np.abs(res.turn_rate) <= res.speed / 8.0 + 1e-6)


def test_transit_goes_round_a_keep_out_zone():
    zone = box(40.0, -15.0, 70.0, 15.0)          # square across the straight line north
    res = plan_transit((0.0, 0.0, 0.0), (110.0, 0.0, 0.0), 100.0, FLEET, keep_out=[zone],
                       guess=np.array([[0.0, 0.0], [55.0, 25.0], [110.0, 0.0]]))
    assert res.success, res.status
    path = LineString(np.column_stack([res.north, res.east]))
    assert path.distance(zone) > 0.0


def test_energy_prefers_slow_flight_when_time_allows():
    res = plan_transit((0.0, 0.0, 0.0), (100.0, 0.0, 0.0), 100.0, FLEET, v_end=1.0)
    # 100 m in 100 s: the least-energy profile is near 1 m/s throughout
    assert np.all(np.abs(res.speed - 1.0) < 0.05)


def test_a_transit_too_long_for_the_time_is_refused():
    with pytest.raises(UserError):
        plan_transit((0.0, 0.0, 0.0), (500.0, 0.0, 0.0), 100.0, FLEET)


def test_a_rigid_formation_turns_round_a_keep_out_with_every_vehicle_in_range():
    from fleetplan.timing.transit_ocp import plan_formation_transit
    slots = np.array([[0.0, q] for q in (-6.0, -3.0, 0.0, 3.0, 6.0)])
    zone = box(60.0, -20.0, 90.0, 20.0)
    guess = np.array([[0.0, 0.0], [40.0, 0.0], [75.0, 45.0], [110.0, 0.0], [150.0, 0.0]])
    res = plan_formation_transit((0.0, 0.0, 0.0), (150.0, 0.0, 0.0), 140.0, slots, FLEET, guess,
                                 keep_out=[zone])
    assert res.success, res.status
    dt = np.diff(res.t)
    for i in range(len(slots)):
        path = LineString(np.column_stack([res.north[i], res.east[i]]))
        assert path.distance(zone) > 0.0
        v = np.hypot(np.diff(res.north[i]), np.diff(res.east[i])) / dt
        assert v.min() >= 0.8 - 1e-3 and v.max() <= 2.0 + 1e-3
    # rigid: neighbours stay one lane apart all the way
    gap = np.hypot(res.north[1] - res.north[0], res.east[1] - res.east[0])
    assert np.allclose(gap, 3.0, atol=1e-6)
