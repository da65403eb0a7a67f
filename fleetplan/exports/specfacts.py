"""What the exports need from the survey spec: from the `SurveySpec` when the caller has one,
else from the copy of the spec that plan.json records (`plan.survey`), so exports made later
from a plan.json alone (`read_plan`) match those `fleetplan plan` wrote."""

from __future__ import annotations

from fleetplan.plan import Plan


def _fleet(plan: Plan) -> dict:
    fleet = (plan.survey or {}).get("fleet") if isinstance(plan.survey, dict) else None
    return fleet if isinstance(fleet, dict) else {}


def launch_point(plan: Plan, spec=None) -> tuple[float, float] | None:
    """(lat, lon) of the launch point, if the spec names one."""
    if spec is not None:
        return None if spec.fleet.launch is None else (spec.fleet.launch.lat, spec.fleet.launch.lon)
    launch = _fleet(plan).get("launch")
    try:
        return float(launch["lat"]), float(launch["lon"])
    except (TypeError, KeyError, ValueError):
        return None


def cruise_speed_mps(plan: Plan, spec=None) -> float | None:
    if spec is not None:
        return float(spec.fleet.speed_mps[1])
    try:
        return float(_fleet(plan)["speed_mps"][1])
    except (TypeError, KeyError, ValueError, IndexError):
        return None


def turn_radius_m(plan: Plan, spec=None) -> float | None:
    if spec is not None:
        return float(spec.fleet.turn_radius_m)
    try:
        return float(_fleet(plan)["turn_radius_m"])
    except (TypeError, KeyError, ValueError):
        return None
