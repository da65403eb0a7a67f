"""Propulsion and hotel energy of an AUV: P = P_hotel + k v^3.

Drag on a streamlined body grows with v^2, so propulsive power grows with v^3; the hotel load
(computer, sensors, acoustics) is paid for every second the vehicle is out. Per metre,
(P_hotel + k v^3) / v is least at v* = (P_hotel / (2k))^(1/3): slower wastes hotel energy,
faster wastes drag. Defaults in `FleetSection` (10 W, k = 4 W s^3/m^3) fit a 1 m, 10 cm AUV.
"""

from __future__ import annotations

import numpy as np

from fleetplan.plan import Plan, VehiclePlan
from fleetplan.spec import FleetSection


def power_w(speed_mps, fleet: FleetSection):
    """Electrical power at `speed_mps` (works on numbers, arrays and CasADi expressions)."""
    return fleet.hotel_power_w + fleet.drag_k * speed_mps ** 3


def leg_energy_j(length_m, speed_mps, fleet: FleetSection):
    """Energy to fly `length_m` at constant `speed_mps`."""
    return power_w(speed_mps, fleet) * length_m / speed_mps


def best_range_speed_mps(fleet: FleetSection) -> float:
    """The speed of least energy per metre, clamped to the vehicle's speed bounds."""
    v_star = (fleet.hotel_power_w / (2.0 * fleet.drag_k)) ** (1.0 / 3.0) if fleet.drag_k > 0 else fleet.speed_mps[2]
    return float(np.clip(v_star, fleet.speed_mps[0], fleet.speed_mps[2]))


def vehicle_energy_j(vehicle: VehiclePlan, fleet: FleetSection) -> float:
    """Energy from the first waypoint to the last: each leg at its planned speed for its duration."""
    wps = vehicle.waypoints
    if len(wps) < 2:
        return 0.0
    t = np.array([w.t for w in wps])
    v = np.array([w.speed for w in wps[:-1]])
    return float(np.sum(power_w(v, fleet) * np.diff(t)))


def plan_energy_j(plan: Plan, fleet: FleetSection) -> dict[str, float]:
    return {v.name: vehicle_energy_j(v, fleet) for v in plan.vehicles}
