"""`plan.geojson`: the plan on a map (RFC 7946 FeatureCollection, WGS-84, [lon, lat] order).

Every feature has a `kind` property: `ship_track`, `pass_gate`, `pass_span`, `lane`,
`vehicle_path`, `grid_point`, `launch`, `operating_area`, `keep_out`. Lines carry `stroke`
(simplestyle) so geojson.io and QGIS-style viewers show each vehicle in its plan.png colour.
Polygons are wound counter-clockwise outside (RFC 7946 section 3.1.6).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from fleetplan.exports import geometry
from fleetplan.exports.areas import operating_area
from fleetplan.exports.palette import vehicle_colours
from fleetplan.exports.specfacts import launch_point
from fleetplan.geodesy import ned_to_geodetic
from fleetplan.plan import Plan

DECIMALS = 8   # 1e-8 deg is about a millimetre


def _pos(lon: float, lat: float) -> list[float]:
    return [round(float(lon), DECIMALS), round(float(lat), DECIMALS)]


def _line(plan: Plan, north, east) -> dict:
    lat, lon = ned_to_geodetic(np.asarray(north, float), np.asarray(east, float), plan.origin)
    return {"type": "LineString", "coordinates": [_pos(a, b) for a, b in zip(np.atleast_1d(lon),
                                                                             np.atleast_1d(lat))]}


def _point_ne(plan: Plan, north: float, east: float) -> dict:
    lat, lon = ned_to_geodetic(north, east, plan.origin)
    return {"type": "Point", "coordinates": _pos(lon, lat)}


def _polygon(ring_latlon) -> dict:
    poly = orient(Polygon([(lon, lat) for lat, lon in ring_latlon]), sign=1.0)
    return {"type": "Polygon", "coordinates": [[_pos(x, y) for x, y in poly.exterior.coords]]}


def _feature(geometry_: dict, **props) -> dict:
    return {"type": "Feature", "geometry": geometry_, "properties": props}


def feature_collection(plan: Plan, spec=None) -> dict:
    feats = []
    area = operating_area(plan, spec)
    if area.polygon:
        feats.append(_feature(_polygon(area.polygon), kind="operating_area", name="operating area",
                              stroke="#2b8cbe", fill="#2b8cbe", **{"fill-opacity": 0.05}))
    for k, zone in enumerate(area.keep_out):
        feats.append(_feature(_polygon(zone), kind="keep_out", name=f"keep-out {k}", index=k,
                              stroke="#d7301f", fill="#d7301f", **{"fill-opacity": 0.3}))
    tr = plan.ship_track
    if len(tr.t) >= 2:
        feats.append(_feature(_line(plan, tr.north, tr.east), kind="ship_track", name="ship track",
                              t_start=float(tr.t[0]), t_end=float(tr.t[-1]), stroke="#404040"))
    for p in plan.passes:
        n, e, h = geometry.gate(plan, p.index)
        feats.append(_feature(_point_ne(plan, n, e), kind="pass_gate", name=f"pass {p.index} gate",
                              **{"pass": p.index}, heading_deg=p.heading_deg, ship_heading_deg=h,
                              t_gate=p.t_gate, direction=p.direction))
        sn, se = geometry.ship_span(plan, p.index)
        if len(sn) >= 2:
            w = geometry.measure_window(plan, p.index)
            feats.append(_feature(_line(plan, sn, se), kind="pass_span",
                                  name=f"pass {p.index} measured span", **{"pass": p.index},
                                  heading_deg=p.heading_deg, t_start=w[0], t_end=w[1],
                                  stroke="#000000"))
    colours = vehicle_colours(v.name for v in plan.vehicles)
    for ln in geometry.lanes(plan):
        feats.append(_feature(_line(plan, ln.north, ln.east), kind="lane",
                              name=f"pass {ln.pass_index} lane {ln.lane}", **{"pass": ln.pass_index},
                              lane=ln.lane, vehicle=ln.vehicle, depth=ln.depth_m,
                              t_start=ln.t_start, t_end=ln.t_end, stroke=colours[ln.vehicle]))
    for v in plan.vehicles:
        if len(v.waypoints) < 2:
            continue
        feats.append(_feature(_line(plan, [w.north for w in v.waypoints], [w.east for w in v.waypoints]),
                              kind="vehicle_path", name=v.name, colour=colours[v.name],
                              stroke=colours[v.name], t_start=v.waypoints[0].t,
                              t_end=v.waypoints[-1].t))
    gn, ge = geometry.grid_ned(plan)
    if len(gn):
        lat, lon = ned_to_geodetic(gn, ge, plan.origin)
        for g, a, b in zip(plan.grid, np.atleast_1d(lat), np.atleast_1d(lon)):
            feats.append(_feature({"type": "Point", "coordinates": _pos(b, a)}, kind="grid_point",
                                  **{"pass": g.pass_index}, lane=g.lane, vehicle=g.vehicle,
                                  x=g.x, y=g.y, depth=g.depth, t=g.t))
    launch = launch_point(plan, spec)
    if launch is not None:
        feats.append(_feature({"type": "Point", "coordinates": _pos(launch[1], launch[0])},
                              kind="launch", name="launch"))
    return {"type": "FeatureCollection",
            "properties": {"format": "fleetplan.geojson/1", "epoch": plan.epoch.isoformat(),
                           "origin": plan.origin.to_json()},
            "features": feats}


def write(plan: Plan, spec, directory: Path) -> list[Path]:
    path = Path(directory) / "plan.geojson"
    path.write_text(json.dumps(feature_collection(plan, spec), separators=(",", ":")) + "\n")
    return [path]
