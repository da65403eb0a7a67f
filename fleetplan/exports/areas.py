"""The operating area and keep-out zones an export draws, as (lat, lon) rings.

From the spec when the caller has it, else from the spec recorded in the plan (`plan.survey`,
which may hold an `area` table as the TOML has it: polygons of [lat, lon] or {lat, lon}).
"""

from __future__ import annotations

from dataclasses import dataclass

from fleetplan.plan import Plan

LatLonRing = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Area:
    polygon: LatLonRing = ()
    keep_out: tuple[LatLonRing, ...] = ()


def _ring(points) -> LatLonRing:
    out = []
    for p in points or ():
        if isinstance(p, dict):
            out.append((float(p["lat"]), float(p["lon"])))
        elif hasattr(p, "lat"):
            out.append((float(p.lat), float(p.lon)))
        else:
            out.append((float(p[0]), float(p[1])))
    if len(out) > 1 and out[0] == out[-1]:
        out.pop()          # exports close rings themselves where their format wants it
    return tuple(out) if len(out) >= 3 else ()


def operating_area(plan: Plan, spec=None) -> Area:
    if spec is not None:
        src = {"polygon": spec.area.polygon, "keep_out": spec.area.keep_out}
    else:
        src = plan.survey.get("area") if isinstance(plan.survey, dict) else None
        if not isinstance(src, dict):
            return Area()
    try:
        zones = tuple(r for r in (_ring(z) for z in src.get("keep_out") or ()) if r)
        return Area(_ring(src.get("polygon")), zones)
    except (KeyError, TypeError, ValueError, IndexError):
        return Area()      # a malformed record of the spec is not worth failing an export for
