"""A run directory (CONTRACTS.md): what `dryrun` writes and `process` reads.

`plan.json`, `ship.csv` (the ship's reference point as recorded), `vehicles/<name>/` (vehicle
log directories), optional `reference.csv` (a scalar reference magnetometer) and, from a dry
run, `summary.json`. Real mission logs gathered in the same layout read the same way.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fleetplan.csvio import read_csv
from fleetplan.errors import UserError
from fleetplan.plan import Plan, read_plan
from fleetplan.track import LocalTrack
from fleetplan.vlog import STREAMS, VehicleLog, read_vlog

# numeric streams large enough to be worth a C parser (the text ones go through csvio)
_FAST = ("imu", "mag", "compass", "attitude", "depth", "speed", "gps", "nav", "truth")


@dataclass(frozen=True, eq=False)
class RunDir:
    path: Path
    plan: Plan
    ship: LocalTrack                       # as recorded
    vehicles: dict[str, VehicleLog]       # meta.json only when read with lazy=True
    reference: tuple[np.ndarray, np.ndarray] | None = None   # (t, b_total_nT)
    summary: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    vehicle_dirs: dict[str, Path] = field(default_factory=dict)


def read_ship_csv(path: Path) -> LocalTrack:
    tab = read_csv(path, required=("t", "north_m", "east_m", "heading_deg"), monotonic="t")
    t = tab["t"]
    keep = np.concatenate([[True], np.diff(t) > 0])  # a repeated time stamp adds nothing
    return LocalTrack(t=t[keep], north=tab["north_m"][keep], east=tab["east_m"][keep],
                      heading_deg=tab["heading_deg"][keep])


def _fast_numeric(path: Path, cols: tuple[str, ...]) -> dict | None:
    """numpy's C parser for a plain numeric CSV; None when anything is unusual (then csvio
    reads it and names the file and line of the problem)."""
    try:
        with open(path, "rb") as fh:
            head = b""
            skip = 0
            for line in fh:
                skip += 1
                if line.strip() and not line.lstrip().startswith(b"#"):
                    head = line
                    break
        header = [h.strip() for h in head.decode("utf-8").split(",")]
        if any(c not in header for c in cols):
            return None
        data = np.loadtxt(path, delimiter=",", comments="#", skiprows=skip, ndmin=2, dtype=float)
        if data.shape[0] == 0 or data.shape[1] != len(header) or not np.isfinite(data).all():
            return None
        out = {c: np.ascontiguousarray(data[:, header.index(c)]) for c in cols}
        if np.any(np.diff(out["t"]) < 0):
            return None
        return out
    except (OSError, ValueError, UnicodeDecodeError):
        return None


def read_vlog_fast(directory: str | Path) -> VehicleLog:
    """`read_vlog` with a fast path for the big numeric streams (same validation, same errors)."""
    directory = Path(directory)
    base = read_vlog(directory, streams=("ranges", "beacons"))
    tables = dict(base.streams)
    for name in _FAST:
        p = directory / f"{name}.csv"
        if not p.exists():
            continue
        cols = STREAMS[name][0]
        tab = _fast_numeric(p, cols)
        if tab is None:
            tab = read_csv(p, required=cols, monotonic="t")
        tables[name] = tab
    return replace(base, streams={k: tables[k] for k in STREAMS if k in tables})


def read_rundir(path: str | Path, *, streams: tuple[str, ...] | None = None, lazy: bool = False) -> RunDir:
    """Read a run directory; `lazy`: vehicles' meta.json only (read their logs with read_vlog_fast)."""
    path = Path(path)
    if not path.is_dir():
        raise UserError("not a run directory", path=path)
    plan = read_plan(path / "plan.json")
    ship_path = path / "ship.csv"
    notes = []
    if ship_path.exists():
        ship = read_ship_csv(ship_path)
        if len(ship.t) < 2:
            raise UserError("the ship track needs at least two rows", path=ship_path)
    else:
        notes.append("no ship.csv: the ship is placed on its planned track")
        ship = plan.ship_track
    vdir = path / "vehicles"
    if not vdir.is_dir():
        raise UserError("missing vehicles/ (one log directory per vehicle)", path=vdir)
    vehicles = {}
    dirs = {}
    for d in sorted(p for p in vdir.iterdir() if p.is_dir()):
        log = read_vlog(d, streams=() if lazy else streams)
        if log.vehicle in vehicles:
            raise UserError(f"vehicle '{log.vehicle}' also logged in {dirs[log.vehicle]}", path=d / "meta.json",
                            key="vehicle")
        vehicles[log.vehicle] = log
        dirs[log.vehicle] = d
    if not vehicles:
        raise UserError("no vehicle log directories", path=vdir)
    reference = None
    ref_path = path / "reference.csv"
    if ref_path.exists():
        tab = read_csv(ref_path, required=("t", "b_total_nT"), monotonic="t")
        reference = (tab["t"], tab["b_total_nT"])
    summary = {}
    sp = path / "summary.json"
    if sp.exists():
        try:
            summary = json.loads(sp.read_text())
        except json.JSONDecodeError as exc:
            raise UserError(f"invalid JSON: {exc.msg}", path=sp, line=exc.lineno) from None
    return RunDir(path, plan, ship, vehicles, reference, summary, tuple(notes), dirs)
