"""The plan: domain types and `plan.json` (format `fleetplan.plan/1`, CONTRACTS.md).

Between consecutive waypoints a vehicle moves in a straight line at constant speed, so a
vehicle's planned position at any time is a linear interpolation of its waypoints.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from fleetplan.errors import UserError
from fleetplan.geodesy import Origin
from fleetplan.track import LocalTrack

PLAN_FORMAT = "fleetplan.plan/1"
LEGS = ("transit", "calibrate", "run_in", "measure", "run_out", "loiter", "recover")


@dataclass(frozen=True)
class Waypoint:
    t: float          # s since epoch
    north: float      # m
    east: float       # m
    depth: float      # m, positive down
    lat: float        # deg
    lon: float        # deg
    speed: float      # m/s on the leg that starts here (0 at the final waypoint)
    leg: str          # the leg that starts here, one of LEGS
    pass_index: int | None = None
    lane: int | None = None

    def to_json(self) -> dict:
        return {"t": self.t, "north": self.north, "east": self.east, "depth": self.depth,
                "lat": self.lat, "lon": self.lon, "speed": self.speed, "leg": self.leg,
                "pass": self.pass_index, "lane": self.lane}


@dataclass(frozen=True, eq=False)
class VehiclePlan:
    name: str
    waypoints: tuple[Waypoint, ...]

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.array([getattr(w, k) for w in self.waypoints], float)
                for k in ("t", "north", "east", "depth", "speed")}

    def position_at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planned (north, east, depth) at times `t` (held at the ends)."""
        a = self.arrays()
        t = np.asarray(t, float)
        return (np.interp(t, a["t"], a["north"]), np.interp(t, a["t"], a["east"]),
                np.interp(t, a["t"], a["depth"]))

    def leg_at(self, t: float) -> Waypoint:
        """The waypoint whose leg is being flown at time `t`."""
        i = max(0, int(np.searchsorted([w.t for w in self.waypoints], t, side="right")) - 1)
        return self.waypoints[min(i, len(self.waypoints) - 1)]


@dataclass(frozen=True)
class Pass:
    index: int
    heading_deg: float   # ship heading on the pass
    t_gate: float        # ship reference point over the formation centre
    direction: str       # "reciprocal" or "same"
    extra: dict = field(default_factory=dict, compare=False)  # gate position, measure window, ...

    def to_json(self) -> dict:
        return {"index": self.index, "heading_deg": self.heading_deg, "t_gate": self.t_gate,
                "direction": self.direction, **self.extra}


@dataclass(frozen=True)
class GridPoint:
    pass_index: int
    lane: int
    vehicle: str
    x: float      # ship frame, m toward the bow
    y: float      # ship frame, m to starboard
    depth: float  # m
    t: float      # when it is measured

    def to_json(self) -> dict:
        return {"pass": self.pass_index, "lane": self.lane, "vehicle": self.vehicle,
                "x": self.x, "y": self.y, "depth": self.depth, "t": self.t}


@dataclass(frozen=True, eq=False)
class Plan:
    epoch: datetime
    origin: Origin
    ship_track: LocalTrack
    passes: tuple[Pass, ...]
    vehicles: tuple[VehiclePlan, ...]
    grid: tuple[GridPoint, ...]
    summary: dict = field(default_factory=dict)
    ship: dict = field(default_factory=dict)      # [ship] of the spec: length, beam, transponders...
    survey: dict = field(default_factory=dict)    # the spec as planned, for the record
    extra: dict = field(default_factory=dict)     # other top-level keys, kept on round trip

    def vehicle(self, name: str) -> VehiclePlan:
        for v in self.vehicles:
            if v.name == name:
                return v
        raise KeyError(name)

    def to_json(self) -> dict:
        tr = self.ship_track
        ship = dict(self.ship)
        ship["track"] = [[float(t), float(n), float(e), float(h)]
                         for t, n, e, h in zip(tr.t, tr.north, tr.east, tr.heading_deg)]
        return {"format": PLAN_FORMAT,
                "epoch": self.epoch.astimezone(timezone.utc).isoformat().replace("+00:00", "Z"),
                "origin": self.origin.to_json(), "ship": ship,
                "passes": [p.to_json() for p in self.passes],
                "vehicles": [{"name": v.name, "waypoints": [w.to_json() for w in v.waypoints]}
                             for v in self.vehicles],
                "grid": [g.to_json() for g in self.grid],
                "summary": self.summary, "survey": self.survey, **self.extra}


def _clean(obj: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats refused (they would corrupt the file)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        if not math.isfinite(f):
            raise ValueError("non-finite number in plan")
        return f
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_plan(path: str | Path, plan: Plan) -> None:
    Path(path).write_text(json.dumps(_clean(plan.to_json()), indent=1) + "\n")


def parse_epoch(text: str, *, path=None, key="epoch") -> datetime:
    try:
        dt = datetime.fromisoformat(str(text).replace("Z", "+00:00"))
    except ValueError:
        raise UserError(f"'{text}' is not an ISO 8601 time", path=path, key=key) from None
    return dt if dt.tzinfo else dt.replace(tzinfo=timezone.utc)


def read_plan(path: str | Path) -> Plan:
    """Read and validate a plan.json (a directory means its plan.json)."""
    path = Path(path)
    if path.is_dir():
        path = path / "plan.json"
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"cannot read plan: {exc.strerror or exc}", path=path) from None
    except json.JSONDecodeError as exc:
        raise UserError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    if not isinstance(doc, dict) or doc.get("format") != PLAN_FORMAT:
        raise UserError(f"not a plan: 'format' must be '{PLAN_FORMAT}'", path=path, key="format")

    def need(obj: dict, key: str, where: str):
        if key not in obj:
            raise UserError("missing", path=path, key=f"{where}{key}")
        return obj[key]

    try:
        epoch = parse_epoch(need(doc, "epoch", ""), path=path)
        o = need(doc, "origin", "")
        origin = Origin(float(need(o, "lat", "origin.")), float(need(o, "lon", "origin.")))
        ship = dict(need(doc, "ship", ""))
        track = np.array(need(ship, "track", "ship."), float).reshape(-1, 4)
        ship.pop("track")
        local = LocalTrack(t=track[:, 0], north=track[:, 1], east=track[:, 2], heading_deg=track[:, 3])
        passes = []
        for i, p in enumerate(need(doc, "passes", "")):
            extra = {k: v for k, v in p.items() if k not in ("index", "heading_deg", "t_gate", "direction")}
            passes.append(Pass(int(need(p, "index", f"passes[{i}].")), float(need(p, "heading_deg", f"passes[{i}].")),
                               float(need(p, "t_gate", f"passes[{i}].")), str(need(p, "direction", f"passes[{i}].")),
                               extra))
        vehicles = []
        for i, v in enumerate(need(doc, "vehicles", "")):
            wps = []
            for j, w in enumerate(need(v, "waypoints", f"vehicles[{i}].")):
                where = f"vehicles[{i}].waypoints[{j}]."
                leg = str(need(w, "leg", where))
                if leg not in LEGS:
                    raise UserError(f"unknown leg '{leg}'", path=path, key=f"{where}leg")
                wps.append(Waypoint(*(float(need(w, k, where)) for k in
                                      ("t", "north", "east", "depth", "lat", "lon", "speed")),
                                    leg=leg,
                                    pass_index=None if w.get("pass") is None else int(w["pass"]),
                                    lane=None if w.get("lane") is None else int(w["lane"])))
            vehicles.append(VehiclePlan(str(need(v, "name", f"vehicles[{i}]." )), tuple(wps)))
        grid = tuple(GridPoint(int(g["pass"]), int(g["lane"]), str(g["vehicle"]), float(g["x"]),
                               float(g["y"]), float(g["depth"]), float(g["t"]))
                     for g in need(doc, "grid", ""))
    except (TypeError, ValueError, AttributeError) as exc:
        raise UserError(f"malformed plan: {exc}", path=path) from None
    known = {"format", "epoch", "origin", "ship", "passes", "vehicles", "grid", "summary", "survey"}
    return Plan(epoch=epoch, origin=origin, ship_track=local, passes=tuple(passes),
                vehicles=tuple(vehicles), grid=grid, summary=dict(doc.get("summary", {})),
                ship=ship, survey=dict(doc.get("survey", {})),
                extra={k: v for k, v in doc.items() if k not in known})
