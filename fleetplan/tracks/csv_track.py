"""CSV ship tracks: `t` or `time` (ISO 8601), `lat`, `lon`, optional `heading_deg`, `speed_mps`."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from fleetplan.csvio import read_csv
from fleetplan.errors import UserError
from fleetplan.track import ShipTrack
from fleetplan.tracks.trajectory import build_track, parse_iso


def _row_lines(text: str) -> tuple[int, list[int]]:
    """(header line, data row lines), counting lines the way csvio does (blank and # skipped)."""
    kept = [n for n, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")]
    return kept[0], kept[1:]


def parse_time(cell: str, *, path, line: int, column: str) -> datetime:
    when = parse_iso(cell)
    if when is None:
        raise UserError(f"column '{column}': '{cell.strip()}' is not an ISO 8601 time "
                        "(e.g. 2026-12-14T09:30:00Z)", path=path, line=line)
    return when


def read_csv_track(path: Path, text: str) -> ShipTrack:
    table = read_csv(path, required=("lat", "lon"), optional=("t", "time", "heading_deg", "speed_mps"),
                     text_columns=("t", "time"))
    header_line, lines = _row_lines(text)
    column = "t" if "t" in table else "time" if "time" in table else None
    if column is None:
        raise UserError("missing time column 't' or 'time' (ISO 8601 UTC)", path=path, line=header_line)
    times = [parse_time(c, path=path, line=ln, column=column) for c, ln in zip(table[column], lines)]
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            how = "repeats" if times[i] == times[i - 1] else "goes backwards"
            raise UserError(f"time {how} ({times[i].isoformat()} after {times[i - 1].isoformat()})",
                            path=path, line=lines[i])
    speed = table.get("speed_mps")
    if speed is not None and (speed < 0).any():
        i = int(np.argmax(speed < 0))
        raise UserError(f"column 'speed_mps': negative speed {speed[i]}", path=path, line=lines[i])
    return build_track(path, times, table["lat"], table["lon"], lines=lines,
                       file_heading_deg=table.get("heading_deg"), speed_mps=speed)
