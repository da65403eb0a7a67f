"""The operating area and keep-out zones in the plan's local frame, and checks against them."""

from __future__ import annotations

import numpy as np

from fleetplan.geodesy import Origin, geodetic_to_ned
from fleetplan.plan import Plan
from fleetplan.spec import SurveySpec


def zones_ne(spec: SurveySpec, origin: Origin):
    """(area polygon or None, [keep-out polygons]) in (north, east) metres, or None if neither is set."""
    from shapely.geometry import Polygon

    def poly(pts):
        n, e, _ = geodetic_to_ned([p.lat for p in pts], [p.lon for p in pts], origin)
        return Polygon(np.column_stack([n, e])).buffer(0)

    a = spec.area
    area = poly(a.polygon) if len(a.polygon) >= 3 else None
    keep = [poly(k) for k in a.keep_out if len(k) >= 3]
    if area is None and not keep:
        return None
    return area, keep


def groups_outside(plan: Plan, layouts, zones, skip: set) -> set:
    """Gap groups (not in `skip`) whose new path in `plan` leaves the area or enters a keep-out zone."""
    if zones is None:
        return set()
    from shapely.geometry import LineString
    area, keep = zones
    bad = set()
    for lay in layouts:
        v = plan.vehicle(lay.vehicle.name)
        t = np.array([w.t for w in v.waypoints])
        ne = np.array([[w.north, w.east] for w in v.waypoints])
        for g in lay.gaps:
            if g.group in skip or g.group in bad:
                continue
            t0 = t[0] if g.kind == "launch" else g.start.t
            t1 = t[-1] if g.kind == "recover" else g.end.t
            m = (t >= t0 - 1e-6) & (t <= t1 + 1e-6)
            if m.sum() < 2:
                continue
            line = LineString(ne[m])
            if (area is not None and not area.covers(line)) or any(z.intersects(line) for z in keep):
                bad.add(g.group)
    return bad
