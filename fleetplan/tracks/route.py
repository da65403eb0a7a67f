"""Untimed and scheduled routes sailed into a timed trajectory.

A route is waypoints joined by legs, each a rhumb line (constant heading; what a chart's
straight line is) or a great circle. Sailing it at the leg speeds, or to a schedule's
ETA/ETD, gives the ship's position every `dt` seconds; the waypoints are kept on the track as
`route` so the ship's schedule can be optimised later.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np
from pymap3d.lox import loxodrome_direct, loxodrome_inverse
from pymap3d.vincenty import vdist, vreckon

from fleetplan.errors import UserError
from fleetplan.track import RouteWaypoint, ShipTrack

NOMINAL_EPOCH = datetime(2000, 1, 1, tzinfo=timezone.utc)
DT_S = 1.0                  # resampling step, s (a survey leg's grid needs ~1 s)
MAX_SAMPLES = 200_000       # an ocean crossing is resampled coarser rather than fill memory


@dataclass(frozen=True)
class Leg:
    """The leg that ends at a waypoint."""

    geometry: str = "rhumb"            # "rhumb" | "great_circle"
    speed_mps: float | None = None     # planned speed from the file


def wrap_lon(lon_deg):
    return (np.asarray(lon_deg, float) + 180.0) % 360.0 - 180.0


def leg_inverse(lat1, lon1, lat2, lon2, geometry: str) -> tuple[float, float]:
    """(distance m, initial azimuth deg) of one leg, the short way across the date line."""
    lon2u = lon1 + float(wrap_lon(lon2 - lon1))
    if lat1 == lat2 and lon1 == lon2u:
        return 0.0, 0.0
    if geometry == "great_circle":
        d, az = vdist(lat1, lon1, lat2, lon2u)
    else:
        d, az = loxodrome_inverse(lat1, lon1, lat2, lon2u)
    return float(d), float(np.mod(az, 360.0))


def leg_points(lat1, lon1, lat2, lon2, geometry: str, az_deg: float, s_m: np.ndarray):
    """(lat, lon, heading) at distances `s_m` along the leg; rhumb heading is constant."""
    s_m = np.asarray(s_m, float)
    if s_m.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    if geometry == "great_circle":
        lat, lon = vreckon(lat1, lon1, s_m, az_deg)
        lat, lon = np.atleast_1d(np.asarray(lat, float)), np.atleast_1d(np.asarray(lon, float))
        lon2u = lon1 + float(wrap_lon(lon2 - lon1))
        # forward azimuth at each point toward the leg's end: a great circle turns as it goes
        _, head = vdist(lat, lon1 + wrap_lon(lon - lon1), np.full_like(lat, lat2), np.full_like(lat, lon2u))
        head = np.mod(np.atleast_1d(np.asarray(head, float)), 360.0)
    else:
        lat, lon = loxodrome_direct(lat1, lon1, s_m, az_deg)
        lat, lon = np.atleast_1d(np.asarray(lat, float)), np.atleast_1d(np.asarray(lon, float))
        head = np.full(s_m.shape, az_deg)
    return lat, wrap_lon(lon), head


def leg_speeds(path, waypoints: Sequence[RouteWaypoint], legs: Sequence[Leg], ship_speed_mps: float | None,
               lines: Sequence[int | None] | None) -> list[float]:
    if ship_speed_mps is not None:
        if not (np.isfinite(ship_speed_mps) and ship_speed_mps > 0):
            raise UserError(f"ship speed must be > 0 m/s, got {ship_speed_mps}", path=path)
        return [float(ship_speed_mps)] * len(legs)
    speeds = []
    for i, leg in enumerate(legs):
        if leg.speed_mps is None:
            name = waypoints[i + 1].name or f"#{i + 2}"
            raise UserError(f"the route gives no speed for the leg to waypoint {name} and no ship speed was "
                            "given: pass --ship-speed (m/s) or give the route leg speeds or a schedule",
                            path=path, line=None if lines is None else lines[i + 1])
        speeds.append(float(leg.speed_mps))
    return speeds


def sail_route(path, waypoints: tuple[RouteWaypoint, ...], legs: Sequence[Leg], *,
               ship_speed_mps: float | None = None, start_utc: datetime | None = None,
               times: Sequence[tuple[datetime, datetime]] | None = None,
               lines: Sequence[int | None] | None = None, report: Sequence[str] = (),
               dt_s: float = DT_S) -> ShipTrack:
    """The ship's timed trajectory along the route.

    `times` (arrive, depart) per waypoint, when a schedule fixes them; otherwise the legs are
    sailed at `ship_speed_mps` (when given, it wins over the file's leg speeds) from `start_utc`.
    """
    report = list(report)
    if len(waypoints) < 2:
        raise UserError(f"a route needs at least two waypoints, this one has {len(waypoints)}", path=path)
    geo = [leg_inverse(a.lat, a.lon, b.lat, b.lon, leg.geometry)
           for a, b, leg in zip(waypoints[:-1], waypoints[1:], legs)]
    if times is None:
        speeds = leg_speeds(path, waypoints, legs, ship_speed_mps, lines)
        epoch = start_utc or NOMINAL_EPOCH
        if start_utc is None:
            report.append(f"the route has no times: the ship leaves the first waypoint at the nominal "
                          f"epoch {epoch.isoformat()}")
        arrive = [0.0]
        for (d, _), v in zip(geo, speeds):
            arrive.append(arrive[-1] + d / v)
        depart = list(arrive)
    else:
        epoch = times[0][1]
        arrive = [(a - epoch).total_seconds() for a, _ in times]
        depart = [(d - epoch).total_seconds() for _, d in times]
    total_s = depart[-1] if times is None else arrive[-1]
    if total_s <= 0:
        raise UserError("the route takes no time (all waypoints at one place?)", path=path)
    dt_s = max(dt_s, total_s / MAX_SAMPLES)
    if dt_s > 2.0:
        report.append(f"long route ({total_s / 86400:.1f} days): resampled every {dt_s:.0f} s")
    parts: list[tuple[np.ndarray, ...]] = []   # (t, lat, lon, heading, speed) pieces in time order

    def hold(t, wp: RouteWaypoint, head: float) -> None:  # the ship at rest at a waypoint
        t = np.atleast_1d(np.asarray(t, float))
        parts.append((t, np.full(t.shape, wp.lat), np.full(t.shape, wp.lon), np.full(t.shape, head),
                      np.zeros(t.shape)))

    last_head = geo[0][1]
    last_speed = 0.0
    for i, ((d, az), leg) in enumerate(zip(geo, legs)):
        a, b = waypoints[i], waypoints[i + 1]
        t0, t1 = depart[i], arrive[i + 1]
        if t1 <= t0 and d > 0:
            raise UserError(f"the schedule leaves no time for the leg to waypoint {b.name or i + 2}",
                            path=path, line=None if lines is None else lines[i + 1])
        if d == 0.0 or t1 <= t0:
            if t1 > t0:  # at rest by the schedule
                hold(t0, a, last_head)
            continue
        last_speed = d / (t1 - t0)
        tk = np.arange(t0, t1, dt_s)
        lat, lon, head = leg_points(a.lat, a.lon, b.lat, b.lon, leg.geometry, az, last_speed * (tk - t0))
        parts.append((tk, lat, lon, head, np.full(tk.shape, last_speed)))
        last_head = float(head[-1])
        stay_end = depart[i + 1] if i + 1 < len(waypoints) - 1 else arrive[i + 1]
        if stay_end > t1:  # a stay: arrive, then wait at the waypoint until the ETD
            hold(np.r_[t1, np.arange(t1 + dt_s, stay_end, max(dt_s, (stay_end - t1) / 1000))], b, last_head)
    end = waypoints[-1]
    parts.append((np.array([arrive[-1]]), np.array([end.lat]), np.array([end.lon]), np.array([last_head]),
                  np.array([last_speed])))
    t, lat, lon, heading, speed = (np.concatenate(col) for col in zip(*parts))
    keep = np.r_[True, np.diff(t) > 1e-9]   # a sample a hair before the next leg's start
    return ShipTrack(epoch=epoch, t=t[keep] - t[0], lat=lat[keep], lon=wrap_lon(lon[keep]),
                     heading_deg=np.mod(heading[keep], 360.0), speed_mps=speed[keep], source=str(path),
                     heading_source="route", report=tuple(report),
                     # the waypoints go with the track only when its times are assumed (no schedule),
                     # as ShipTrack says: then the ship's schedule is free to be optimised
                     route=tuple(waypoints) if times is None else None)
