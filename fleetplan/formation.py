"""Formation geometry: lanes in the ship frame, the formation's own frame, lane assignment.

Lanes are parallel to the ship's track and centred on it: lane i (0-based, port to starboard)
sits at ship-frame y = (i - (n-1)/2) * spacing. The formation moves as one rigid body between
passes (see transit.py), so each vehicle keeps one lateral slot `q` in the formation's frame
(q to starboard of the formation's direction of travel). On a reciprocal pass the formation
heads opposite the ship, so its starboard is the ship's port: q = -y. On a `same` pass q = y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from fleetplan.errors import UserError
from fleetplan.spec import SurveySpec

DIRECTIONS = ("reciprocal", "same")


def lane_offsets(lanes: int, spacing_m: float) -> np.ndarray:
    """Ship-frame y of each lane, port (negative) to starboard, centred on the ship's track."""
    return (np.arange(lanes) - (lanes - 1) / 2.0) * spacing_m


def grid_x(extent_m: tuple[float, float], sample_spacing_m: float) -> np.ndarray:
    """Ship-frame x of the grid points on every lane: every `sample_spacing_m` from aft to fore."""
    aft, fore = float(extent_m[0]), float(extent_m[1])
    n = int(np.floor((fore - aft) / sample_spacing_m + 1e-9)) + 1
    return aft + sample_spacing_m * np.arange(n)


def slot_sign(direction: str) -> float:
    """q = sign * y: the formation's lateral axis against the ship's."""
    return -1.0 if direction == "reciprocal" else 1.0


@dataclass(frozen=True)
class Formation:
    names: tuple[str, ...]       # vehicles, in the order of `lane`
    lane: tuple[int, ...]        # lane index of each vehicle (0 = port-most lane)
    y_m: tuple[float, ...]       # ship-frame lane offset of each vehicle
    q_m: tuple[float, ...]       # slot in the formation frame (starboard of travel)
    spacing_m: float
    turn_radius_m: float         # formation-centre radius of its rigid turns (>= vehicle radius + half-width)
    arc_speed_range: tuple[float, float]  # centre speeds on rigid arcs that keep every vehicle in [min, max]

    @property
    def half_width_m(self) -> float:
        return float(np.max(np.abs(self.q_m))) if self.q_m else 0.0


def rigid_turn_radius(half_width_m: float, turn_radius_m: float, v_min: float, v_max: float) -> float:
    """The centre radius of the formation's turns.

    On a rigid turn about a common centre, a vehicle at slot q flies radius rho - q at speed
    v_c (rho - q)/rho: the inner vehicle must still respect its own turn radius and the speed
    ratio outer/inner, (rho + w)/(rho - w), must fit inside v_max/v_min (with a margin).
    """
    w = half_width_m
    if w <= 0:
        return turn_radius_m
    ratio = 0.85 * v_max / v_min   # keep 15 % of the speed range in hand
    by_speed = w * (ratio + 1.0) / (ratio - 1.0) if ratio > 1.0 else np.inf
    return float(max(turn_radius_m + w, by_speed, 1.5 * turn_radius_m))


def arc_speed_range(rho_m: float, half_width_m: float, v_min: float, v_max: float) -> tuple[float, float]:
    w = half_width_m
    lo = v_min * rho_m / (rho_m - w) if w > 0 else v_min
    hi = v_max * rho_m / (rho_m + w) if w > 0 else v_max
    return float(lo * 1.02), float(hi * 0.98)


def assign_lanes(spec: SurveySpec, start_ne: np.ndarray | None = None,
                 slot_ne: np.ndarray | None = None) -> Formation:
    """One vehicle per lane; with distinct start points, the assignment minimising the sum of
    squared start-to-slot distances (Hungarian), which for straight transits also means the
    paths do not cross. With one launch point every assignment costs the same and vehicles
    take the lanes in order."""
    s, f = spec.survey, spec.fleet
    if s.direction not in DIRECTIONS:
        raise UserError(f"direction must be one of {', '.join(DIRECTIONS)}, got '{s.direction}'",
                        path=spec.source or None, key="survey.direction")
    names = tuple(f.vehicles)
    if len(names) != s.lanes:
        raise UserError(f"{len(names)} vehicles for {s.lanes} lanes: the planner flies one vehicle "
                        f"per lane on every pass", path=spec.source or None, key="fleet.vehicles")
    if s.lanes > 1 and s.lane_spacing_m < f.min_separation_m:
        raise UserError(f"lanes {s.lane_spacing_m} m apart cannot keep vehicles "
                        f"{f.min_separation_m} m apart ([fleet] min_separation_m)",
                        path=spec.source or None, key="survey.lane_spacing_m")
    y = lane_offsets(s.lanes, s.lane_spacing_m)
    lane = np.arange(s.lanes)
    if start_ne is not None and slot_ne is not None and len(start_ne) == len(names):
        cost = ((start_ne[:, None, :] - slot_ne[None, :, :]) ** 2).sum(axis=2)
        _, lane = linear_sum_assignment(cost)
    q = slot_sign(s.direction) * y[lane]
    v_min, _, v_max = f.speed_mps
    w = float(np.max(np.abs(q)))
    rho = rigid_turn_radius(w, f.turn_radius_m, v_min, v_max)
    return Formation(names=names, lane=tuple(int(i) for i in lane), y_m=tuple(float(v) for v in y[lane]),
                     q_m=tuple(float(v) for v in q), spacing_m=s.lane_spacing_m, turn_radius_m=rho,
                     arc_speed_range=arc_speed_range(rho, w, v_min, v_max))
