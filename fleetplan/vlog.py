"""Vehicle log directories (format `fleetplan.vlog/1`, CONTRACTS.md): one per vehicle.

`meta.json` plus optional CSV streams in the body frame (x forward, y starboard, z down).
A missing stream is simply absent from `VehicleLog.streams`; what is present is validated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from fleetplan.csvio import Table, read_csv, write_csv
from fleetplan.errors import UserError
from fleetplan.geodesy import Origin
from fleetplan.plan import parse_epoch

VLOG_FORMAT = "fleetplan.vlog/1"

# stream -> (columns, text columns); time must not decrease except in beacons.csv
STREAMS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "compass": (("t", "heading_deg"), ()),
    "attitude": (("t", "roll_deg", "pitch_deg"), ()),
    "depth": (("t", "depth_m"), ()),
    "speed": (("t", "speed_mps"), ()),
    "imu": (("t", "ax", "ay", "az", "wx", "wy", "wz"), ()),
    "ranges": (("t", "beacon", "range_m"), ("beacon",)),
    "beacons": (("beacon", "t", "north_m", "east_m", "depth_m"), ("beacon",)),
    "mag": (("t", "bx_nT", "by_nT", "bz_nT"), ()),
    "gps": (("t", "lat", "lon"), ()),
    "nav": (("t", "north_m", "east_m", "depth_m", "heading_deg"), ()),
    "truth": (("t", "north_m", "east_m", "depth_m", "roll_deg", "pitch_deg", "heading_deg", "speed_mps"), ()),
}
# columns kept when present: the ping time of a round-trip range lets a filter model the
# vehicle's motion during the round trip
OPTIONAL_COLUMNS: dict[str, tuple[str, ...]] = {"ranges": ("t_ping",)}


@dataclass(frozen=True, eq=False)
class VehicleLog:
    vehicle: str
    epoch: datetime
    origin: Origin
    streams: dict[str, Table] = field(default_factory=dict)
    sound_speed_mps: float | None = None
    declination_deg: float | None = None
    meta_extra: dict = field(default_factory=dict)
    source: str = ""

    def has(self, stream: str) -> bool:
        return stream in self.streams and len(self.streams[stream].get("t", ())) > 0

    def beacon_positions(self, beacon: str, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(north, east, depth) of a transponder at times `t`: fixed, or interpolated if it moves."""
        b = self.streams["beacons"]
        sel = b["beacon"] == beacon
        if not sel.any():
            raise KeyError(beacon)
        t = np.asarray(t, float)
        bt = b["t"][sel]
        order = np.argsort(bt, kind="stable")
        cols = [b[c][sel][order] for c in ("north_m", "east_m", "depth_m")]
        if sel.sum() == 1:
            return tuple(np.full(t.shape, c[0]) for c in cols)  # type: ignore[return-value]
        return tuple(np.interp(t, bt[order], c) for c in cols)  # type: ignore[return-value]


def read_vlog(directory: str | Path, *, streams: tuple[str, ...] | None = None) -> VehicleLog:
    directory = Path(directory)
    meta_path = directory / "meta.json"
    if not directory.is_dir():
        raise UserError("not a vehicle log directory", path=directory)
    try:
        meta = json.loads(meta_path.read_text())
    except OSError:
        raise UserError("missing meta.json (not a vehicle log directory)", path=meta_path) from None
    except json.JSONDecodeError as exc:
        raise UserError(f"invalid JSON: {exc.msg}", path=meta_path, line=exc.lineno) from None
    if not isinstance(meta, dict) or meta.get("format") != VLOG_FORMAT:
        raise UserError(f"'format' must be '{VLOG_FORMAT}'", path=meta_path, key="format")
    for key in ("vehicle", "epoch", "origin"):
        if key not in meta:
            raise UserError("missing", path=meta_path, key=key)
    try:
        origin = Origin(float(meta["origin"]["lat"]), float(meta["origin"]["lon"]))
    except (KeyError, TypeError, ValueError):
        raise UserError("must be {lat, lon} in degrees", path=meta_path, key="origin") from None
    tables: dict[str, Table] = {}
    for name, (cols, text) in STREAMS.items():
        if streams is not None and name not in streams:
            continue
        p = directory / f"{name}.csv"
        if p.exists():
            tables[name] = read_csv(p, required=cols, optional=OPTIONAL_COLUMNS.get(name, ()),
                                    text_columns=text,
                                    monotonic=None if name == "beacons" else "t")
    known = {"format", "vehicle", "epoch", "origin", "sound_speed_mps", "declination_deg"}

    def opt_float(key):
        v = meta.get(key)
        if v is None:
            return None
        try:
            return float(v)
        except (TypeError, ValueError):
            raise UserError(f"'{v}' is not a number", path=meta_path, key=key) from None

    return VehicleLog(vehicle=str(meta["vehicle"]), epoch=parse_epoch(meta["epoch"], path=meta_path),
                      origin=origin, streams=tables, sound_speed_mps=opt_float("sound_speed_mps"),
                      declination_deg=opt_float("declination_deg"),
                      meta_extra={k: v for k, v in meta.items() if k not in known},
                      source=str(directory))


def write_vlog(directory: str | Path, log: VehicleLog) -> None:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    meta = {"format": VLOG_FORMAT, "vehicle": log.vehicle,
            "epoch": log.epoch.astimezone(timezone.utc).isoformat().replace("+00:00", "Z"),
            "origin": log.origin.to_json(), **log.meta_extra}
    if log.sound_speed_mps is not None:
        meta["sound_speed_mps"] = log.sound_speed_mps
    if log.declination_deg is not None:
        meta["declination_deg"] = log.declination_deg
    (directory / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    for name, table in log.streams.items():
        cols = STREAMS.get(name, (tuple(table), ()))[0]
        ordered = {c: table[c] for c in cols if c in table}
        ordered.update({c: v for c, v in table.items() if c not in ordered})
        write_csv(directory / f"{name}.csv", ordered)
