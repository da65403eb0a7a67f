"""From fixes (times, positions, whatever heading and speed the file gave) to one ShipTrack.

Every reader ends here, so validation of coordinates and the choice of heading source are the
same for all formats.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime, timezone

import numpy as np
from pymap3d.vincenty import vdist

from fleetplan.errors import UserError
from fleetplan.track import RouteWaypoint, ShipTrack

KNOT_MPS = 1852.0 / 3600.0


def check_position(lat: float, lon: float, *, path, line: int | None, what: str = "") -> None:
    """Refuse NaN and out-of-range coordinates, naming the line."""
    prefix = f"{what}: " if what else ""
    if not (np.isfinite(lat) and np.isfinite(lon)):
        raise UserError(f"{prefix}latitude/longitude is not a number ({lat}, {lon})", path=path, line=line)
    if abs(lat) > 90.0:
        raise UserError(f"{prefix}latitude {lat} is outside [-90, 90]", path=path, line=line)
    if abs(lon) > 180.0:
        raise UserError(f"{prefix}longitude {lon} is outside [-180, 180]", path=path, line=line)


def as_utc(when: datetime) -> datetime:
    """Aware UTC datetime; a time without zone is taken as UTC (as NMEA and most loggers write)."""
    if when.tzinfo is None:
        return when.replace(tzinfo=timezone.utc)
    return when.astimezone(timezone.utc)


def parse_iso(text: str) -> datetime | None:
    """An ISO 8601 time as aware UTC (a trailing `z` too, as some ECDIS write), or None."""
    s = text.strip()
    if s[-1:] in ("z", "Z"):
        s = s[:-1] + "+00:00"
    try:
        return as_utc(datetime.fromisoformat(s))
    except ValueError:
        return None


def fill_circular(t: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Fill NaN headings by shortest-arc interpolation in time between the known ones."""
    ok = np.isfinite(deg)
    if ok.all():
        return np.mod(deg, 360.0)
    unwrapped = np.degrees(np.unwrap(np.radians(deg[ok])))
    return np.mod(np.interp(t, t[ok], unwrapped), 360.0)


GAP_S = 10.0   # heading or speed is interpolated across gaps up to this long
HOLD_S = 2.0   # and held this long past the first or last reading


def covered(t: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Samples whose value may be interpolated from `known` ones: short gaps only.

    A gyro that stops talking for a minute must not lend its last heading to that minute.
    """
    n = len(t)
    idx = np.arange(n)
    prev = np.where(known, idx, -1)
    np.maximum.accumulate(prev, out=prev)
    nxt = np.where(known, idx, n)
    nxt = np.minimum.accumulate(nxt[::-1])[::-1]
    has_prev, has_next = prev >= 0, nxt < n
    tp = np.where(has_prev, t[np.clip(prev, 0, n - 1)], -np.inf)
    tn = np.where(has_next, t[np.clip(nxt, 0, n - 1)], np.inf)
    return known | (has_prev & has_next & (tn - tp <= GAP_S)) | (t - tp <= HOLD_S) | (tn - t <= HOLD_S)


def fill_linear(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    ok = np.isfinite(values)
    if ok.all():
        return values
    return np.interp(t, t[ok], values[ok])


TRAVEL_WINDOW_S = 10.0   # baseline for the direction of travel: a ship cannot turn much in it,
                         # and 1-3 m of fix noise over a 1 s step would swing it by tens of degrees


def travel(lat: np.ndarray, lon: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(direction of travel deg, speed m/s) from positions, over a centred `TRAVEL_WINDOW_S`.

    Each fix takes the geodesic from the first fix within half a window before it to the last
    within half a window after (at least its neighbours). Where the ship does not move the
    direction is undefined; the last defined one is held.
    """
    n = len(t)
    if n < 2:
        return np.zeros(n), np.zeros(n)
    idx = np.arange(n)
    i0 = np.minimum(np.searchsorted(t, t - TRAVEL_WINDOW_S / 2, side="left"), np.maximum(idx - 1, 0))
    i1 = np.maximum(np.searchsorted(t, t + TRAVEL_WINDOW_S / 2, side="right") - 1, np.minimum(idx + 1, n - 1))
    dist, az = vdist(lat[i0], lon[i0], lat[i1], lon[i1])
    dist = np.atleast_1d(np.asarray(dist, float))
    az = np.atleast_1d(np.asarray(az, float))
    speed = dist / (t[i1] - t[i0])
    moving = dist > 1e-3
    heading = np.where(moving, az, np.nan)
    if not moving.any():
        return np.zeros(n), speed
    # hold the last defined direction through stops (and the first one before any motion)
    hold = np.where(moving, idx, 0)
    np.maximum.accumulate(hold, out=hold)
    first = int(np.argmax(moving))
    hold[:first] = first
    return np.mod(heading[hold], 360.0), speed


def build_track(path, times: Sequence[datetime], lat, lon, *, lines: Sequence[int | None] | None = None,
                gyro_deg=None, cog_deg=None, file_heading_deg=None, speed_mps=None,
                report: Sequence[str] = (), route: tuple[RouteWaypoint, ...] | None = None) -> ShipTrack:
    """Validate fixes and assemble the ShipTrack (times strictly increasing, already checked)."""
    n = len(times)
    lat = np.asarray(lat, float)
    lon = np.asarray(lon, float)
    lines = list(lines) if lines is not None else [None] * n
    for i in range(n):
        check_position(lat[i], lon[i], path=path, line=lines[i])
    if n == 0:
        raise UserError("no usable fixes in the file" + _why(report), path=path)
    if n == 1:
        raise UserError("only one usable fix; a ship track needs at least two" + _why(report), path=path)
    utc = [as_utc(x) for x in times]
    epoch = utc[0]
    t = np.array([(x - epoch).total_seconds() for x in utc])
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:  # readers drop these first; reaching here is a reader bug, said plainly
        i = int(bad[0]) + 1
        raise UserError(f"time does not increase ({utc[i].isoformat()} after {utc[i - 1].isoformat()})",
                        path=path, line=lines[i])
    travel_deg, travel_mps = travel(lat, lon, t)

    def known(x):
        if x is None:
            return None
        a = np.asarray(x, float)
        return a if np.isfinite(a).any() else None

    report = list(report)
    # the best heading the file has, then the next best where it falls silent
    heading = np.full(n, np.nan)
    used: dict[str, int] = {}
    for name, values in (("file", known(file_heading_deg)), ("gyro", known(gyro_deg)),
                         ("cog", known(cog_deg)), ("travel", travel_deg)):
        if values is None:
            continue
        ok = covered(t, np.isfinite(values))
        take = ok & ~np.isfinite(heading)
        if take.any():
            heading[take] = fill_circular(t, values)[take]
            used[name] = int(take.sum())
        if np.isfinite(heading).all():
            break
    source = max(used, key=used.get)
    if len(used) > 1:
        report.append("heading from " + ", ".join(f"{k} for {v} fixes" for k, v in used.items())
                      + f" (each where the one before has no reading within {GAP_S:g} s)")
    sog = known(speed_mps)
    speed = travel_mps.copy()
    if sog is not None:
        ok = covered(t, np.isfinite(sog))
        speed[ok] = fill_linear(t, sog)[ok]
    return ShipTrack(epoch=epoch, t=t, lat=lat, lon=lon, heading_deg=heading, speed_mps=speed,
                     source=str(path), heading_source=source, report=tuple(report), route=route)


LEAP_S = 30 * 86400.0   # a receiver without time starts at its default date (1980-01-06, 2000-01-01...)


def longest_run(times: Sequence[datetime]) -> tuple[slice, str | None]:
    """The run of fixes between time leaps of more than 30 days holding most fixes.

    A receiver that has no time yet reports a default date, then leaps to the true one; a
    ship's log does not pause for a month. Returns the slice to keep and a report line.
    """
    if len(times) < 2:
        return slice(0, len(times)), None
    gaps = np.array([(b - a).total_seconds() for a, b in zip(times[:-1], times[1:])])
    cuts = [0, *(np.flatnonzero(gaps > LEAP_S) + 1).tolist(), len(times)]
    if len(cuts) == 2:
        return slice(0, len(times)), None
    runs = [(b - a, a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    _, start, stop = max(runs)
    dropped = len(times) - (stop - start)
    return slice(start, stop), (f"dropped {dropped} fixes separated from the rest by a leap in time of more "
                                f"than 30 days (a receiver's default date); kept {times[start].isoformat()} "
                                f"to {times[stop - 1].isoformat()}")


def _why(report: Sequence[str]) -> str:
    return f" ({'; '.join(report)})" if report else ""
