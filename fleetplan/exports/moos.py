"""MOOS-IvP export: `NAME.bhv` (pHelmIvP behaviour file) and `NAME.moos` (mission-file fragment).

Standard behaviours only. Each leg group (legs.py) is one `BHV_Waypoint` at its speed,
run while `LEG == n` and posting `LEG = n+1` when done, so legs chain in order, with a
`BHV_ConstantDepth` under the same conditions for its depth. `DEPLOY` starts the
mission, `RETURN` sends the vehicle to the recovery point from wherever it is.

Frame (default `local`, as CONTRACTS.md fixes it): MOOS-IvP's local x (east) / y (north)
metres about LatOrigin/LongOrigin, which the vehicle's `.moos` must set to the plan origin: the
plan's own north/east, so the export and plan.json agree exactly. MOOS builds with
`USE_UTM=OFF` (`LatLong2LocalGrid`) agree with it to centimetres over a range.
`frame="utm"` is for a default MOOS-IvP build (`USE_UTM=ON`), which makes
NAV_X/NAV_Y from lat/lon as UTM offsets from the origin in the origin's zone (MOOSGeodesy
`LatLong2LocalUTM`), so the points are computed the same way from each waypoint's lat/lon:
UTM grid north differs from true north by the meridian convergence (0.33 deg at the paper's
range, about 3 deg near a zone edge at high latitude), which would put a point 100 m out
0.6 m (up to ~5 m) off if the plan's tangent-plane north/east were written instead.
`frame="local_grid"` reproduces MOOSGeodesy `LatLong2LocalGrid` (builds with `USE_UTM=OFF`).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pyproj

from fleetplan.exports.legs import LegGroup, leg_groups
from fleetplan.exports.specfacts import turn_radius_m
from fleetplan.geodesy import Origin, geodetic_to_ned
from fleetplan.plan import Plan, VehiclePlan

FRAMES = ("local", "utm", "local_grid")
CAPTURE_RADIUS_M = 2.0      # a 1 m AUV with metre-level navigation; capture_line does the rest
SLIP_RADIUS_M = 4.0
DEFAULT_LEAD_M = 8.0        # about one turn radius: converge on the trackline without weaving
SPEED_STEP_MPS = 0.01       # helm speed domain resolution: 0.3 % of a 1.5 m/s leg
DEPTH_STEP_M = 0.1


def utm_zone(lat_deg: float, lon_deg: float) -> int:
    """The UTM zone MOOSGeodesy picks for the origin (LLtoUTM: Norway and Svalbard exceptions)."""
    lon = (lon_deg + 180.0) - int((lon_deg + 180.0) / 360.0) * 360.0 - 180.0
    zone = int((lon + 180.0) / 6.0) + 1
    if 56.0 <= lat_deg < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    if 72.0 <= lat_deg < 84.0:
        if 0.0 <= lon < 9.0:
            zone = 31
        elif 9.0 <= lon < 21.0:
            zone = 33
        elif 21.0 <= lon < 33.0:
            zone = 35
        elif 33.0 <= lon < 42.0:
            zone = 37
    return zone


@functools.lru_cache(maxsize=8)
def _utm_transformer(zone: int, south: bool) -> pyproj.Transformer:
    # building a PROJ pipeline costs milliseconds; a plan needs one
    crs = pyproj.CRS.from_dict({"proj": "utm", "zone": zone, "ellps": "WGS84", "south": south})
    return pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)


def moos_xy(lat_deg, lon_deg, origin: Origin, frame: str = "local") -> tuple[np.ndarray, np.ndarray]:
    """MOOS local (x east, y north) metres of geodetic points about `origin`."""
    lat = np.asarray(lat_deg, float)
    lon = np.asarray(lon_deg, float)
    if frame == "local":
        n, e, _ = geodetic_to_ned(lat, lon, origin)
        return np.asarray(e), np.asarray(n)
    if frame == "utm":
        to_utm = _utm_transformer(utm_zone(origin.lat, origin.lon), origin.lat < 0)
        e0, n0 = to_utm.transform(origin.lon, origin.lat)
        e, n = to_utm.transform(lon, lat)
        return np.asarray(e) - e0, np.asarray(n) - n0
    if frame == "local_grid":
        # MOOSGeodesy::LatLong2LocalGrid, term for term (its own ellipsoid constants)
        a, b = 6378137.0, 6356752.0
        tan2 = np.tan(np.radians(lat)) ** 2
        radius = b * np.sqrt(1 + tan2) / np.sqrt((b * b) / (a * a) + tan2)
        x = radius * np.sin(np.radians(lon - origin.lon)) * np.cos(np.radians(lat))
        y = radius * np.sin(np.radians(lat - origin.lat))
        return x, y
    raise ValueError(f"unknown MOOS frame '{frame}' (one of {', '.join(FRAMES)})")


def _fmt(v: float, nd: int = 2) -> str:
    s = f"{v:.{nd}f}"
    return "0" if s.strip("-0.") == "" else (s.rstrip("0").rstrip(".") if "." in s else s)


def _clock(plan: Plan, t: float) -> str:
    from datetime import timedelta
    return (plan.epoch + timedelta(seconds=t)).strftime("%H:%M:%S.%f")[:-4] + "Z"


def _group_points(plan: Plan, vehicle: VehiclePlan, group: LegGroup, first: bool,
                  frame: str) -> list[tuple[float, float]]:
    """The points a group's behaviour steers through: each segment's end (and, for the first
    group, the start too, so a vehicle launched off the plan's start point goes there first)."""
    wps = [s.end for s in group.segments]
    if first:
        wps = [group.first.start, *wps]
    x, y = moos_xy([w.lat for w in wps], [w.lon for w in wps], plan.origin, frame)
    return list(zip(x.tolist(), y.tolist()))


def bhv_text(plan: Plan, vehicle: VehiclePlan, *, frame: str = "local", lead_m: float = DEFAULT_LEAD_M,
             capture_radius_m: float = CAPTURE_RADIUS_M, slip_radius_m: float = SLIP_RADIUS_M) -> str:
    groups = leg_groups(vehicle)
    if not groups:
        raise ValueError(f"vehicle {vehicle.name} has no leg that moves")
    n_legs = len(groups)
    o = plan.origin
    frame_note = {
        "local": "the plan's local north/east about the origin (plan.json); MOOS-IvP builds with "
                 "USE_UTM=OFF agree to centimetres; for a default USE_UTM=ON build export with frame=utm",
        "utm": "UTM offsets from the origin in its zone, as a default MOOS-IvP build "
               "(USE_UTM=ON) computes NAV_X/NAV_Y",
        "local_grid": "MOOSGeodesy LatLong2LocalGrid (a MOOS-IvP build with USE_UTM=OFF)"}[frame]
    out = [
        f"//---------- FILE: {vehicle.name}.bhv  (fleetplan export; edit the plan, not this file)",
        f"// Vehicle {vehicle.name}: {n_legs} legs from {len(vehicle.waypoints)} planned waypoints.",
        "// Points are in MOOS's local frame: x = east, y = north, metres about",
        f"//   LatOrigin = {o.lat:.9f}, LongOrigin = {o.lon:.9f} (the plan origin);",
        "//   the vehicle's .moos MUST set exactly this origin (see the NAME.moos fragment).",
        f"//   Frame: {frame_note}.",
        "// Depths in metres, positive down; speeds in m/s.",
        f"// Times are seconds after the plan epoch {plan.epoch.isoformat()} (UTC clock in brackets).",
        "// The helm has no clock: legs chain on completion, and the planned times hold when each",
        "// leg is flown at its speed from its planned start. Start it with DEPLOY = true",
        "// (and MOOS_MANUAL_OVERRIDE = false) at",
        f"// t = {groups[0].t_start:.1f} s [{_clock(plan, groups[0].t_start)}]; RETURN = true aborts to "
        "the recovery point.",
        "//",
        "// LEG  kind        t_start     t_end   speed  depth  pass lane  waypoints",
    ]
    for g in groups:
        p = "-" if g.pass_index is None else str(g.pass_index)
        ln = "-" if g.lane is None else str(g.lane)
        out.append(f"// {g.number:3d}  {g.kind:<10s} {g.t_start:9.1f} {g.t_end:9.1f} "
                   f"{g.speed_mps:7.3f} {g.depth_m:6.2f} {p:>5s} {ln:>4s}  "
                   f"{g.first.index}..{g.last.index + 1}")
    out += [
        "",
        "initialize   DEPLOY = false",
        "initialize   RETURN = false",
        "initialize   LEG    = 1",
        f"initialize   MISSION_LEGS = {n_legs}",
        "",
        "set MODE = ACTIVE {",
        "  DEPLOY = true",
        "} INACTIVE",
        "",
        "set MODE = RETURNING {",
        "  MODE = ACTIVE",
        "  RETURN = true",
        "} SURVEYING",
        "",
    ]
    for i, g in enumerate(groups):
        pts = _group_points(plan, vehicle, g, i == 0, frame)
        nxt = g.number + 1
        tag = f"pass {g.pass_index}, lane {g.lane}, " \
            if g.pass_index is not None else ""
        out += [
            "//----------------------------------------------",
            f"// LEG {g.number}: {g.kind}, {tag}t = {g.t_start:.2f} .. {g.t_end:.2f} s "
            f"[{_clock(plan, g.t_start)} .. {_clock(plan, g.t_end)}]",
            "Behavior = BHV_Waypoint",
            "{",
            f"  name      = leg{g.number:03d}_{g.kind}",
            "  pwt       = 100",
            "  condition = MODE == SURVEYING",
            f"  condition = LEG == {g.number}",
            f"  endflag   = LEG = {nxt}",
            # a shore-side process may re-time the leg: WPT_UPDATE_LEGn = speed=1.6
            f"  updates   = WPT_UPDATE_LEG{g.number}",
        ]
        if g.number == n_legs:
            out.append("  endflag   = MISSION = complete")
        out += [
            "",
            f"           speed = {_fmt(g.speed_mps, 3)}",
            f"  capture_radius = {_fmt(capture_radius_m)}",
            f"     slip_radius = {_fmt(slip_radius_m)}",
            "    capture_line = true",
            f"            lead = {_fmt(lead_m)}",
            "     lead_damper = 1",
            "          repeat = 0",
            f"          points = {':'.join(f'{_fmt(x)},{_fmt(y)}' for x, y in pts)}",
            "}",
            "",
            # Depth under the same conditions as its leg: in the one helm iteration between
            # legs nothing then runs, which pHelmIvP bridges silently ("NothingToDo" grace);
            # a depth objective alone would be "MissingDecVars" and a BHV_ERROR.
            "Behavior = BHV_ConstantDepth",
            "{",
            f"  name      = leg{g.number:03d}_depth",
            "  pwt       = 100",
            "  condition = MODE == SURVEYING",
            f"  condition = LEG == {g.number}",
            "  duration  = no-time-limit",
            "",
            f"       depth = {_fmt(g.depth_m)}",
            "}",
            "",
        ]
    last = groups[-1].last.end
    rx, ry = moos_xy([last.lat], [last.lon], plan.origin, frame)
    cruise = max(g.speed_mps for g in groups if g.kind in ("transit", "recover")) \
        if any(g.kind in ("transit", "recover") for g in groups) else groups[-1].speed_mps
    out += [
        "//----------------------------------------------",
        "// RETURN = true: abort to the recovery point at the planned recovery depth.",
        "Behavior = BHV_Waypoint",
        "{",
        "  name      = return_to_recovery",
        "  pwt       = 100",
        "  condition = MODE == RETURNING",
        "  endflag   = RETURN = false",
        "  endflag   = DEPLOY = false",
        "  endflag   = MISSION = returned",
        "",
        f"           speed = {_fmt(cruise, 3)}",
        f"  capture_radius = {_fmt(capture_radius_m)}",
        f"     slip_radius = {_fmt(slip_radius_m)}",
        f"          points = {_fmt(float(rx[0]))},{_fmt(float(ry[0]))}",
        "}",
        "",
        "Behavior = BHV_ConstantDepth",
        "{",
        "  name      = return_depth",
        "  pwt       = 100",
        "  condition = MODE == RETURNING",
        "  duration  = no-time-limit",
        "",
        f"       depth = {_fmt(last.depth)}",
        "}",
        "",
    ]
    return "\n".join(out)


def moos_text(plan: Plan, vehicle: VehiclePlan, *, server_port: int = 9000) -> str:
    groups = leg_groups(vehicle)
    max_speed = max([g.speed_mps for g in groups] + [0.1])
    max_depth = max([w.depth for w in vehicle.waypoints] + [1.0])
    spd_hi = math.ceil(max_speed * 1.2 * 10) / 10          # headroom: the helm clips to the domain
    dep_hi = math.ceil(max_depth * 1.5 + 5)
    return "\n".join([
        f"// FILE: {vehicle.name}.moos  (fleetplan export: a fragment; merge into the vehicle's mission file)",
        "// The origin MUST be the plan origin: the points in the .bhv are metres about it.",
        "",
        "ServerHost = localhost",
        f"ServerPort = {server_port}",
        f"Community  = {vehicle.name}",
        "",
        f"LatOrigin  = {plan.origin.lat:.9f}",
        f"LongOrigin = {plan.origin.lon:.9f}",
        "",
        "ProcessConfig = pHelmIvP",
        "{",
        "  AppTick    = 4",
        "  CommsTick  = 4",
        "",
        f"  behaviors  = {vehicle.name}.bhv",
        "  domain     = course:0:359:360",
        f"  domain     = speed:0:{_fmt(spd_hi, 1)}:{int(round(spd_hi / SPEED_STEP_MPS)) + 1}",
        f"  domain     = depth:0:{dep_hi}:{int(round(dep_hi / DEPTH_STEP_M)) + 1}",
        "}",
        "",
    ])


def write(plan: Plan, spec, directory: Path, *, frame: str = "local") -> list[Path]:
    radius = turn_radius_m(plan, spec)
    lead = DEFAULT_LEAD_M if radius is None else max(2.0, radius)
    written = []
    for k, v in enumerate(plan.vehicles):
        if not leg_groups(v):
            continue        # a vehicle that never moves has nothing for a helm to do
        bhv = Path(directory) / f"{v.name}.bhv"
        bhv.write_text(bhv_text(plan, v, frame=frame, lead_m=lead))
        moos = Path(directory) / f"{v.name}.moos"
        moos.write_text(moos_text(plan, v, server_port=9001 + k))
        written += [bhv, moos]
    return written
