"""GPX 1.0/1.1: a track with times, or a route (or an untimed track) sailed at a given speed."""

from __future__ import annotations

from pathlib import Path

import gpxpy
import numpy as np

from fleetplan.errors import UserError
from fleetplan.track import RouteWaypoint, ShipTrack
from fleetplan.tracks.route import Leg, sail_route
from fleetplan.tracks.trajectory import as_utc, build_track, check_position, longest_run


def read_gpx_track(path: Path, text: str, *, ship_speed_mps: float | None = None,
                   start_utc=None) -> ShipTrack:
    try:
        gpx = gpxpy.parse(text)
    except Exception as exc:  # noqa: BLE001 - gpxpy raises several kinds on malformed files
        raise UserError(f"not a valid GPX file: {exc}", path=path) from None
    points = [p for trk in gpx.tracks for seg in trk.segments for p in seg.points]
    timed = [p for p in points if p.time is not None]
    note = []
    if timed:
        track = _timed(path, points, timed)
        if track is not None:
            return track
        # a planned track saved with dummy times (one instant, or a default date) is a route
        note = [f"the track's {len(timed)} times do not give two usable fixes: read as a route"]
    if gpx.routes and any(r.points for r in gpx.routes):
        route = [p for r in gpx.routes for p in r.points]
        what = "GPX route"
    elif points:
        route, what = points, "GPX track" if note else "GPX track without times"
    else:
        extra = f" (its {len(gpx.waypoints)} <wpt> waypoints are places, not a route)" if gpx.waypoints else ""
        raise UserError(f"no track points or route points in the GPX file{extra}", path=path)
    waypoints = []
    for i, p in enumerate(route):
        check_position(p.latitude, p.longitude, path=path, line=None, what=f"point {i + 1}")
        waypoints.append(RouteWaypoint(lat=float(p.latitude), lon=float(p.longitude), name=p.name or ""))
    legs = [Leg(geometry="rhumb", speed_mps=None) for _ in waypoints[1:]]
    return sail_route(path, tuple(waypoints), legs, ship_speed_mps=ship_speed_mps, start_utc=start_utc,
                      report=[*note, f"{what} of {len(waypoints)} points, sailed along rhumb lines"])


def _timed(path: Path, points, timed) -> ShipTrack | None:
    """The timed track, or None when its times leave fewer than two fixes."""
    report = []
    if len(timed) < len(points):
        report.append(f"skipped {len(points) - len(timed)} track points without a time")
    kept = []
    backwards = repeats = 0
    for i, p in enumerate(points):
        check_position(p.latitude, p.longitude, path=path, line=None, what=f"track point {i + 1}")
    for p in timed:
        when = as_utc(p.time)
        if kept and when <= kept[-1][0]:
            if when == kept[-1][0]:
                repeats += 1
            else:
                backwards += 1
            continue
        kept.append((when, p))
    run, leap = longest_run([w for w, _ in kept])
    kept = kept[run]
    if len(kept) < 2:
        return None
    if leap:
        report.append(leap)
    if backwards:
        report.append(f"dropped {backwards} track points whose time went backwards")
    if repeats:
        report.append(f"dropped {repeats} track points repeating the time of the one before")
    speed = [np.nan if p.speed is None else float(p.speed) for _, p in kept]
    course = [np.nan if getattr(p, "course", None) is None else float(p.course) for _, p in kept]
    return build_track(path, [w for w, _ in kept], [p.latitude for _, p in kept],
                       [p.longitude for _, p in kept], cog_deg=course, speed_mps=speed, report=report)
