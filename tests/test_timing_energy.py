"""The energy model: P = P_hotel + k v^3, the best-range speed, and a plan's energy."""

from __future__ import annotations

import math

import numpy as np

from fleetplan.spec import FleetSection
from fleetplan.timing.energy import best_range_speed_mps, leg_energy_j, plan_energy_j, power_w
from tests.timing_synthetic import make_case, make_spec


def test_power_is_hotel_plus_cubic_drag():
    fleet = FleetSection(vehicles=("a",), hotel_power_w=12.0, drag_k=3.0)
    assert power_w(0.0, fleet) == 12.0
    assert math.isclose(power_w(2.0, fleet), 12.0 + 3.0 * 8.0)


def test_best_range_speed_minimises_energy_per_metre():
    fleet = FleetSection(vehicles=("a",), speed_mps=(0.3, 1.0, 3.0), hotel_power_w=10.0, drag_k=4.0)
    v_star = best_range_speed_mps(fleet)
    assert math.isclose(v_star, (10.0 / 8.0) ** (1 / 3))
    v = np.linspace(0.3, 3.0, 2001)
    per_m = leg_energy_j(1.0, v, fleet)
    assert abs(v[np.argmin(per_m)] - v_star) < 2e-3


def test_best_range_speed_is_clamped_to_the_speed_range():
    fleet = FleetSection(vehicles=("a",), speed_mps=(1.2, 1.5, 2.0), hotel_power_w=10.0, drag_k=4.0)
    assert best_range_speed_mps(fleet) == 1.2


def test_plan_energy_is_power_times_duration_of_every_leg():
    plan, _ = make_case(n_vehicles=2, headings=(0.0, 90.0))
    fleet = make_spec(2).fleet
    e = plan_energy_j(plan, fleet)
    v = plan.vehicles[0]
    manual = sum(power_w(a.speed, fleet) * (b.t - a.t) for a, b in zip(v.waypoints, v.waypoints[1:]))
    assert math.isclose(e[v.name], manual, rel_tol=1e-12)
