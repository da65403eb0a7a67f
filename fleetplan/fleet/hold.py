"""A fleet-wide HOLD that keeps each vehicle where it is, submerged, until RESUME.

MOOS's way of pausing a mission (DEPLOY = false) leaves the helm with nothing to decide and a
vehicle with no thrust floats up; a held survey fleet must instead stay at its depth and
station so that it can carry on (and stays clear of the ship above). The agent adds to its
running helm a hold pair, conditioned on `FLEET_HOLD = true` only: a BHV_StationKeep on the
point where the hold found the vehicle (with `min_speed`: a torpedo vehicle cannot hover, so it
orbits the station, the behaviour's own hold loiter) and a BHV_ConstantDepth at the depth it had.
The mission's legs idle meanwhile (DEPLOY = false); RESUME lifts FLEET_HOLD and puts DEPLOY
back, and the legs carry on from where they were.
"""

from __future__ import annotations

HOLD_VAR = "FLEET_HOLD"
STATION = "fleet_hold"
DEPTH = "fleet_hold_depth"


def hold_params(x_m: float | None, y_m: float | None, depth_m: float, *, orbit_radius_m: float,
                speed_mps: float) -> dict[str, dict[str, str]]:
    """The hold behaviours' parameters (MOOS strings) for a vehicle at (x, y, depth)."""
    r = float(orbit_radius_m)
    point = "present_position" if x_m is None or y_m is None else f"{x_m:.2f},{y_m:.2f}"
    return {STATION: {"station_pt": point, "inner_radius": f"{0.5 * r:.2f}",
                      "outer_radius": f"{1.5 * r:.2f}", "outer_speed": f"{speed_mps:.2f}",
                      "transit_speed": f"{speed_mps:.2f}", "min_speed": f"{speed_mps:.2f}"},
            DEPTH: {"depth": f"{max(0.0, depth_m):.2f}", "duration": "no-time-limit"}}


def hold_behaviours(params: dict[str, dict[str, str]], pwt: float = 100.0) -> list:
    """New hold behaviours from `hold_params`, idle until FLEET_HOLD = true."""
    from behaviors import ConstantDepth, StationKeep

    cond = f"{HOLD_VAR} = true"
    return [StationKeep(name=STATION, condition=cond, pwt=pwt, **params[STATION]),
            ConstantDepth(name=DEPTH, condition=cond, pwt=pwt, **params[DEPTH])]


def hold_geometry(plan) -> tuple[float, float]:
    """(orbit radius m, speed m/s) of a hold: twice the turn radius, at the fleet's least speed."""
    fleet = plan.survey.get("fleet", {}) if isinstance(getattr(plan, "survey", None), dict) else {}
    speeds = (fleet.get("speed_mps") if isinstance(fleet, dict) else None) or [0.8, 1.5, 2.0]
    turn = float(fleet.get("turn_radius_m", 8.0) or 8.0) if isinstance(fleet, dict) else 8.0
    return max(10.0, 2.0 * turn), float(speeds[0])
