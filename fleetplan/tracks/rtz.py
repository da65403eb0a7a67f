"""RTZ (IEC 61174 ECDIS route exchange, 1.0 and 1.1): waypoints, legs, schedules.

A waypoint's `<leg>` describes the leg that ends at it (the first waypoint's leg is unused);
`<defaultWaypoint>` gives defaults for every waypoint. Speeds are knots. A schedule element's
`speed` is for the leg ending at its waypoint, `eta`/`etd` are UTC. A calculated schedule is
preferred over a manual one: it is what the ECDIS worked out.
"""

from __future__ import annotations

import re
from datetime import datetime, timedelta
from pathlib import Path

import lxml.etree as ET

from fleetplan.errors import UserError
from fleetplan.track import RouteWaypoint, ShipTrack
from fleetplan.tracks.route import Leg, leg_inverse, sail_route
from fleetplan.tracks.trajectory import KNOT_MPS, check_position, parse_iso

_GEOMETRY = {"loxodrome": "rhumb", "orthodrome": "great_circle"}
_DURATION = re.compile(r"^P(?:(\d+(?:\.\d+)?)D)?(?:T(?:(\d+(?:\.\d+)?)H)?(?:(\d+(?:\.\d+)?)M)?"
                       r"(?:(\d+(?:\.\d+)?)S)?)?$")


def _local(el) -> str:
    tag = el.tag
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _children(el, name: str):
    return [c for c in el if _local(c) == name]


def _child(el, name: str):
    found = _children(el, name)
    return found[0] if found else None


def _float_attr(el, name: str, path, *, what: str) -> float | None:
    if el is None or el.get(name) is None:
        return None
    text = el.get(name).strip()
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"{what} {name}='{text}' is not a number", path=path, line=el.sourceline) from None
    return value


def _time_attr(el, name: str, path) -> datetime | None:
    text = el.get(name)
    if text is None or not text.strip():
        return None
    when = parse_iso(text)
    if when is None:
        raise UserError(f"{name}='{text}' is not an ISO 8601 time", path=path, line=el.sourceline)
    return when


def _duration_s(text: str | None) -> float | None:
    """An xs:duration (`PT6H`) or `HH:MM:SS`; None for anything else."""
    if text and (hms := re.match(r"^(\d+):(\d{2}):(\d{2}(?:\.\d+)?)$", text.strip())):
        h, mi, s = (float(x) for x in hms.groups())
        return (h * 60 + mi) * 60 + s
    m = _DURATION.match(text.strip()) if text else None
    if not m or not any(m.groups()):
        return None
    d, h, mi, s = (float(x) if x else 0.0 for x in m.groups())
    return ((d * 24 + h) * 60 + mi) * 60 + s


def _leg_speed_mps(leg, default, path) -> float | None:
    """Planned speed of a leg: the middle of its [min, max] planned speeds (1.1 planSpeed*, 1.0 speed*)."""
    for el in (leg, default):
        lo = hi = None
        for lo_name, hi_name in (("planSpeedMin", "planSpeedMax"), ("speedMin", "speedMax")):
            lo = lo if lo is not None else _float_attr(el, lo_name, path, what="leg")
            hi = hi if hi is not None else _float_attr(el, hi_name, path, what="leg")
        known = [v for v in (lo, hi) if v is not None and v > 0]
        if known:
            return sum(known) / len(known) * KNOT_MPS
    return None


def read_rtz_track(path: Path, raw: bytes, *, ship_speed_mps: float | None = None,
                   start_utc: datetime | None = None) -> ShipTrack:
    parser = ET.XMLParser(resolve_entities=False, no_network=True, remove_comments=True)
    try:
        root = ET.fromstring(raw, parser=parser)
    except ET.XMLSyntaxError as exc:
        raise UserError(f"invalid XML: {exc.msg}", path=path, line=exc.lineno) from None
    if _local(root) != "route":
        raise UserError(f"root element is <{_local(root)}>, expected an RTZ <route>", path=path,
                        line=root.sourceline)
    report = []
    ns = root.tag[1:].split("}")[0] if root.tag.startswith("{") else ""
    if "RTZ" not in ns:
        report.append(f"namespace '{ns}' is not an RTZ one; read as RTZ anyway")
    wps_el = _child(root, "waypoints")
    if wps_el is None:
        raise UserError("RTZ route has no <waypoints>", path=path, line=root.sourceline)
    default = _child(wps_el, "defaultWaypoint")
    default_leg = _child(default, "leg") if default is not None else None
    waypoints, legs, lines, ids = [], [], [], {}
    for el in _children(wps_el, "waypoint"):
        wid = (el.get("id") or "").strip()
        if not wid:
            raise UserError("waypoint without an id", path=path, line=el.sourceline)
        if wid in ids:
            raise UserError(f"duplicate waypoint id '{wid}' (first used at line {ids[wid]}); "
                            "RTZ waypoint ids must be unique", path=path, line=el.sourceline)
        ids[wid] = el.sourceline
        pos = _child(el, "position")
        lat = _float_attr(pos, "lat", path, what="position")
        lon = _float_attr(pos, "lon", path, what="position")
        if lat is None or lon is None:
            raise UserError(f"waypoint id '{wid}' has no <position lat= lon=>", path=path, line=el.sourceline)
        check_position(lat, lon, path=path, line=pos.sourceline, what=f"waypoint id '{wid}'")
        leg = _child(el, "leg")
        kind = (leg.get("geometryType") if leg is not None and leg.get("geometryType") else
                default_leg.get("geometryType") if default_leg is not None and default_leg.get("geometryType")
                else "Loxodrome")
        geometry = _GEOMETRY.get(kind.strip().lower())
        if geometry is None:
            raise UserError(f"geometryType '{kind}' is neither Loxodrome nor Orthodrome", path=path,
                            line=(leg if leg is not None else default_leg).sourceline)
        speed = _leg_speed_mps(leg, default_leg, path)
        waypoints.append(RouteWaypoint(lat=lat, lon=lon, name=el.get("name") or wid,
                                       speed_mps=speed if waypoints else None))
        legs.append(Leg(geometry=geometry, speed_mps=speed))
        lines.append(el.sourceline)
    if len(waypoints) < 2:
        raise UserError(f"an RTZ route needs at least two waypoints, this one has {len(waypoints)}",
                        path=path, line=wps_el.sourceline)
    legs = legs[1:]
    order = {wid: i for i, wid in enumerate(ids)}
    times = _schedule(path, root, waypoints, legs, order, report)
    if times is not None and ship_speed_mps is not None:
        report.append("ship speed ignored: the route's schedule gives the times")
    if times is None and ship_speed_mps is not None and any(l.speed_mps is not None for l in legs):
        report.append(f"ship speed {ship_speed_mps} m/s used instead of the route's leg speeds")
    info = _child(root, "routeInfo")
    valid_from = _time_attr(info, "validityPeriodStart", path) if info is not None else None
    if times is None and start_utc is None and valid_from is not None:
        start_utc = valid_from
        report.append(f"the route has no schedule: the ship leaves the first waypoint at its "
                      f"validityPeriodStart, {valid_from.isoformat()}")
    return sail_route(path, tuple(waypoints), legs, ship_speed_mps=None if times else ship_speed_mps,
                      start_utc=start_utc, times=times, lines=lines, report=report)


def _schedule(path, root, waypoints, legs, order, report):
    """(arrive, depart) per waypoint from the first usable schedule, or None."""
    schedules = _child(root, "schedules")
    if schedules is None:
        return None
    for sched in _children(schedules, "schedule"):
        for part in ("calculated", "manual"):
            el = _child(sched, part)
            if el is None:
                continue
            elems = _children(el, "scheduleElement")
            times = _resolve(path, elems, waypoints, legs, order, report)
            if times is not None:
                name = sched.get("name") or sched.get("id") or "?"
                report.append(f"times from schedule '{name}' ({part})")
                return times
    return None


def _resolve(path, elems, waypoints, legs, order, report):
    n = len(waypoints)
    arr: list[datetime | None] = [None] * n
    dep: list[datetime | None] = [None] * n
    stay = [timedelta(0)] * n
    # a schedule element's speed, else the route's own planned speed for that leg
    speed: list[float | None] = [None] + [leg.speed_mps for leg in legs]
    line_of = [None] * n
    for e in elems:
        wid = (e.get("waypointId") or "").strip()
        if wid not in order:
            raise UserError(f"schedule element refers to waypoint id '{wid}', which the route does not have",
                            path=path, line=e.sourceline)
        i = order[wid]
        line_of[i] = e.sourceline
        eta, etd = _time_attr(e, "eta", path), _time_attr(e, "etd", path)
        stay_s = _duration_s(e.get("stay"))
        if stay_s:
            stay[i] = timedelta(seconds=stay_s)
        elif e.get("stay") and etd is None:
            report.append(f"stay '{e.get('stay')}' at waypoint id '{wid}' is not a duration "
                          "(PT6H or 06:00:00); ignored")
        arr[i] = eta or (etd - stay[i] if etd else None)
        dep[i] = etd or (eta + stay[i] if eta else None)
        v = _float_attr(e, "speed", path, what="scheduleElement")
        if v is not None and v > 0:
            speed[i] = v * KNOT_MPS
    if not any(arr):
        return None
    dist = [0.0] + [leg_inverse(a.lat, a.lon, b.lat, b.lon, leg.geometry)[0]
                    for a, b, leg in zip(waypoints[:-1], waypoints[1:], legs)]
    for i in range(1, n):  # forward at the schedule's leg speeds
        if arr[i] is None and dep[i - 1] is not None and speed[i]:
            arr[i] = dep[i - 1] + timedelta(seconds=dist[i] / speed[i])
            dep[i] = arr[i] + stay[i]
    for i in range(n - 2, -1, -1):  # back from the first time given
        if dep[i] is None and arr[i + 1] is not None and speed[i + 1]:
            dep[i] = arr[i + 1] - timedelta(seconds=dist[i + 1] / speed[i + 1])
            arr[i] = dep[i] - stay[i]
    known = [i for i in range(n) if arr[i] is not None]
    for k0, k1 in zip(known[:-1], known[1:]):  # between two times: constant speed under way
        sailing = (arr[k1] - dep[k0]) - sum((stay[i] for i in range(k0 + 1, k1)), timedelta(0))
        span = sum(dist[k0 + 1:k1 + 1])
        clock = dep[k0]
        for i in range(k0 + 1, k1):
            frac = dist[i] / span if span > 0 else 1.0 / (k1 - k0)
            arr[i] = clock + sailing * frac
            dep[i] = clock = arr[i] + stay[i]
    missing = [i for i in range(n) if arr[i] is None]
    if missing:
        i = missing[0]
        raise UserError(f"the schedule gives no time or speed to reach waypoint '{waypoints[i].name}'",
                        path=path, line=line_of[i])
    for i in range(n - 1):
        if dep[i] < arr[i] or arr[i + 1] < dep[i]:
            raise UserError(f"schedule times go backwards at waypoint '{waypoints[i + 1].name}' "
                            f"({arr[i + 1].isoformat()} after {dep[i].isoformat()})", path=path,
                            line=line_of[i + 1])
    return list(zip(arr, dep))
