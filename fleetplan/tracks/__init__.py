"""Ship track readers: CSV, NMEA 0183, GPX, RTZ -> one timed `ShipTrack`.

    from fleetplan.tracks import read_track
    track = read_track("ship.nmea")                      # format from the content
    route = read_track("route.gpx", ship_speed_mps=3.0)  # an untimed route at 3 m/s

`track.report` lists what was skipped or dropped; formats and keys are in docs/inputs.md.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

from fleetplan.errors import UserError
from fleetplan.track import ShipTrack
from fleetplan.tracks.source import FORMATS, decode, read_bytes, sniff
from fleetplan.tracks.trajectory import as_utc

__all__ = ["read_track", "detect_format", "FORMATS"]


def detect_format(path: str | Path) -> str:
    """'csv', 'nmea', 'gpx' or 'rtz', from the file's content (extension only as a hint)."""
    path = Path(path)
    return sniff(read_bytes(path), path)


def read_track(path: str | Path, *, ship_speed_mps: float | None = None,
               start_utc: datetime | None = None) -> ShipTrack:
    """Read a ship track or route file into one timed trajectory.

    `ship_speed_mps` sails an untimed route (GPX route, RTZ without schedule) at that speed,
    overriding the route's own leg speeds; a schedule's or a track's times always win.
    `start_utc` is when the ship leaves the first waypoint of an untimed route (default: a
    nominal epoch, reported). Bad input raises `UserError` naming the file and line.
    """
    path = Path(path)
    if ship_speed_mps is not None and not (ship_speed_mps > 0 and ship_speed_mps < 100):
        raise UserError(f"ship speed must be in (0, 100) m/s, got {ship_speed_mps}", path=path)
    if start_utc is not None:
        start_utc = as_utc(start_utc)
    raw = read_bytes(path)
    kind = sniff(raw, path)
    if kind == "rtz":
        from fleetplan.tracks.rtz import read_rtz_track
        return read_rtz_track(path, raw, ship_speed_mps=ship_speed_mps, start_utc=start_utc)
    text = decode(raw)
    if kind == "gpx":
        from fleetplan.tracks.gpx import read_gpx_track
        return read_gpx_track(path, text, ship_speed_mps=ship_speed_mps, start_utc=start_utc)
    if kind == "nmea":
        from fleetplan.tracks.nmea import read_nmea_track
        return read_nmea_track(path, text)
    from fleetplan.tracks.csv_track import read_csv_track
    return read_csv_track(path, text)
