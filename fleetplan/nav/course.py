"""Navigation test courses (`fleetplan.course/1` TOML, e.g. missions/bayview/course.toml).

A course is a polyline flown at constant depth among fixed transponders: the form of the seed
paper's Bayview navigation experiment (section V.C, Fig. 10). The dry run and the navigation
benchmark fly it; the format is described in docs/navigation.md.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from fleetplan.errors import UserError
from fleetplan.geodesy import Origin
from fleetplan.plan import parse_epoch

COURSE_FORMAT = "fleetplan.course/1"


@dataclass(frozen=True)
class Transponder:
    id: str
    north_m: float
    east_m: float
    depth_m: float


@dataclass(frozen=True)
class Course:
    name: str
    epoch: datetime
    origin: Origin
    speed_mps: float
    depth_m: float
    start: tuple[float, float]
    legs: tuple[tuple[float, float], ...]          # (length_m, heading_deg)
    transponders: tuple[Transponder, ...]
    range_intervals_s: tuple[float, ...] = (30.0, 2.0)
    sound_speed_mps: float = 1480.0
    lookahead_m: float = 8.0

    def waypoints(self) -> list[tuple[float, float]]:
        """(north, east) of the start and the end of every leg."""
        pts = [self.start]
        n, e = self.start
        for length, heading in self.legs:
            h = math.radians(heading)
            n, e = n + length * math.cos(h), e + length * math.sin(h)
            pts.append((n, e))
        return pts

    @property
    def length_m(self) -> float:
        return sum(length for length, _ in self.legs)


def load_course(path: str | Path) -> Course:
    path = Path(path)
    if path.is_dir():
        path = path / "course.toml"
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"cannot read course: {exc.strerror or exc}", path=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"invalid TOML: {exc}", path=path) from None

    def num(table: dict, key: str, where: str, default=None, positive=False) -> float:
        if key not in table:
            if default is None:
                raise UserError("missing", path=path, key=f"{where}{key}")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise UserError(f"'{v}' is not a number", path=path, key=f"{where}{key}")
        if positive and v <= 0:
            raise UserError("must be positive", path=path, key=f"{where}{key}")
        return float(v)

    if doc.get("format") != COURSE_FORMAT:
        raise UserError(f"'format' must be '{COURSE_FORMAT}'", path=path, key="format")
    origin_t = doc.get("origin")
    if not isinstance(origin_t, dict):
        raise UserError("missing table [origin]", path=path, key="origin")
    origin = Origin(num(origin_t, "lat", "origin."), num(origin_t, "lon", "origin."))
    veh = doc.get("vehicle", {})
    start = veh.get("start", [0.0, 0.0])
    if not (isinstance(start, list) and len(start) == 2
            and all(isinstance(s, (int, float)) for s in start)):
        raise UserError("must be [north, east] in metres", path=path, key="vehicle.start")
    legs = []
    for i, leg in enumerate(doc.get("legs", [])):
        legs.append((num(leg, "length_m", f"legs[{i}].", positive=True),
                     num(leg, "heading_deg", f"legs[{i}].")))
    if not legs:
        raise UserError("a course needs at least one [[legs]]", path=path, key="legs")
    tps = []
    for i, tp in enumerate(doc.get("transponders", [])):
        if "id" not in tp:
            raise UserError("missing", path=path, key=f"transponders[{i}].id")
        tps.append(Transponder(str(tp["id"]), num(tp, "north_m", f"transponders[{i}]."),
                               num(tp, "east_m", f"transponders[{i}]."),
                               num(tp, "depth_m", f"transponders[{i}].")))
    ranging = doc.get("ranging", {})
    intervals = ranging.get("intervals_s", [30.0, 2.0])
    if not (isinstance(intervals, list) and intervals
            and all(isinstance(v, (int, float)) and v > 0 for v in intervals)):
        raise UserError("must be a list of positive seconds", path=path, key="ranging.intervals_s")
    return Course(name=str(doc.get("name", path.parent.name)),
                  epoch=parse_epoch(doc.get("epoch", "2009-10-01T18:00:00Z"), path=path),
                  origin=origin, speed_mps=num(veh, "speed_mps", "vehicle.", 1.5, positive=True),
                  depth_m=num(veh, "depth_m", "vehicle.", 3.0),
                  start=(float(start[0]), float(start[1])), legs=tuple(legs),
                  transponders=tuple(tps), range_intervals_s=tuple(float(v) for v in intervals),
                  sound_speed_mps=num(ranging, "sound_speed_mps", "ranging.", 1480.0, positive=True),
                  lookahead_m=num(veh, "lookahead_m", "vehicle.", 8.0, positive=True))
