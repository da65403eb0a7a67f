"""The survey spec (TOML; tables [survey], [fleet], [ship], optional [area], [range]; CONTRACTS.md).

Domain types here; `load_spec(path)` reads and validates a file, naming the key of any problem.
Angles in degrees as in the file (names say so); everything else SI.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class LatLon:
    lat: float
    lon: float


@dataclass(frozen=True)
class Transponder:
    id: str
    x: float  # ship frame, m toward the bow
    y: float  # m to starboard
    z: float  # m down


@dataclass(frozen=True)
class SurveySection:
    headings_deg: tuple[float, ...]
    depth_m: float
    lane_spacing_m: float = 3.0
    lanes: int = 7
    sample_spacing_m: float = 1.0
    extent_m: tuple[float, float] = (-60.0, 60.0)  # [aft, fore] about the ship's reference point
    position_tolerance_m: float = 1.0
    depth_tolerance_m: float = 1.0
    direction: str = "reciprocal"                    # or "same"
    run_in_m: float = 40.0
    run_out_m: float = 20.0
    calibration: bool = False
    # additions documented in docs/inputs.md
    centre: LatLon | None = None                     # range centre each pass's gate must cross
    heading_tolerance_deg: float = 10.0              # how far a leg's heading may be from the requested one
    min_pass_separation_s: float = 0.0


@dataclass(frozen=True)
class FleetSection:
    vehicles: tuple[str, ...]
    speed_mps: tuple[float, float, float] = (0.8, 1.5, 2.0)  # min, cruise, max
    turn_radius_m: float = 8.0
    min_separation_m: float = 2.0
    endurance_s: float = 4 * 3600.0
    launch: LatLon | None = None
    # energy model for timing optimisation: P = hotel_power_w + drag_k * v**3 (W, v in m/s)
    hotel_power_w: float = 10.0
    drag_k: float = 4.0


@dataclass(frozen=True)
class ShipSection:
    length_m: float = 60.0
    beam_m: float = 10.0
    draft_m: float = 3.0
    transponders: tuple[Transponder, ...] = ()
    speed_mps: tuple[float, float] | None = None     # [min, max] when the ship's schedule is free


@dataclass(frozen=True)
class AreaSection:
    polygon: tuple[LatLon, ...] = ()
    keep_out: tuple[tuple[LatLon, ...], ...] = ()


@dataclass(frozen=True)
class BottomTransponder:
    """A fixed transponder on the range's bottom (geodetic, depth positive down)."""

    id: str
    lat: float
    lon: float
    depth_m: float


@dataclass(frozen=True)
class RangeSection:
    transponders: tuple[BottomTransponder, ...] = ()


@dataclass(frozen=True)
class SurveySpec:
    survey: SurveySection
    fleet: FleetSection
    ship: ShipSection = field(default_factory=ShipSection)
    area: AreaSection = field(default_factory=AreaSection)
    source: str = ""
    range: RangeSection = field(default_factory=RangeSection)



# ---------------------------------------------------------------------------------------------
# Reading and validating a spec file. Every problem names its key (and line, when it can be
# found) so the user can fix it; nothing is guessed silently.

import dataclasses
import difflib
import math
import re
import tomllib
from pathlib import Path

from fleetplan.errors import UserError

_NAME = re.compile(r"^[A-Za-z0-9_-]+$")  # vehicle names become file names and Zenoh key chunks


class _Reader:
    def __init__(self, path: Path, text: str) -> None:
        self.path, self.text = path, text
        self._lines = text.splitlines()

    def line_of(self, key: str) -> int | None:
        """Best-effort line of a dotted key (`survey.lanes`, `range.transponders[1].lat`).

        The `name =` line inside its table, trying the deepest table first so that arrays of
        tables (the second `[[range.transponders]]` for index 1) are found too; a bare table
        name gives its header line.
        """
        segs = [(m.group(1), int(m.group(2)) if m.group(2) else None)
                for m in re.finditer(r"([^.\[\]]+)(?:\[(\d+)\])*", key)]
        parts = [name for name, _ in segs]
        header = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?")
        if len(parts) == 1:
            for n, line in enumerate(self._lines, start=1):
                m = header.match(line)
                if m and m.group(2).strip("\"'") == parts[0]:
                    return n
            parts, segs = ["", parts[0]], [("", None), segs[0]]
        for k in range(len(parts) - 1, 0, -1):
            table, name = ".".join(parts[:k]), parts[k]
            index = segs[k - 1][1]
            assign = re.compile(rf"^\s*[\"']?{re.escape(name)}[\"']?\s*=")
            current, seen = "", -1
            for n, line in enumerate(self._lines, start=1):
                m = header.match(line)
                if m:
                    current = m.group(2).strip().strip("\"'")
                    if current == table and m.group(1) == "[[":
                        seen += 1
                elif current == table and assign.match(line) and (index is None or seen in (-1, index)):
                    return n
        return None

    def fail(self, key: str, message: str):
        raise UserError(message, path=self.path, line=self.line_of(key), key=key)

    # -- scalar types ------------------------------------------------------------------------
    def number(self, key: str, value) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {_show(value)}")
        if not math.isfinite(value):
            self.fail(key, f"must be a finite number, got {value}")
        return float(value)

    def positive(self, key: str, value) -> float:
        x = self.number(key, value)
        if x <= 0:
            self.fail(key, f"must be > 0, got {_show(value)}")
        return x

    def non_negative(self, key: str, value) -> float:
        x = self.number(key, value)
        if x < 0:
            self.fail(key, f"must be >= 0, got {_show(value)}")
        return x

    def integer(self, key: str, value) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer, got {_show(value)}")
        return int(value)

    def boolean(self, key: str, value) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {_show(value)}")
        return value

    def string(self, key: str, value) -> str:
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            self.fail(key, f"must be a string, got {_show(value)}")
        text = str(value).strip()
        if not text:
            self.fail(key, "must not be empty")
        return text

    def array(self, key: str, value, *, length: int | None = None, at_least: int = 0) -> list:
        if not isinstance(value, list):
            self.fail(key, f"must be a list, got {_show(value)}")
        if length is not None and len(value) != length:
            self.fail(key, f"must be a list of {length} values, got {len(value)}")
        if len(value) < at_least:
            self.fail(key, f"must have at least {at_least} entries, got {len(value)}")
        return value

    def table(self, key: str, value, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> dict:
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, got {_show(value)}")
        for k in value:
            if k not in allowed:
                self.unknown(f"{key}.{k}", k, allowed)
        for k in required:
            if k not in value:
                self.fail(f"{key}.{k}", "required key is missing")
        return value

    def unknown(self, full_key: str, name: str, allowed) -> None:
        near = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
        hint = f" (did you mean '{near[0]}'?)" if near else f" (known keys: {', '.join(allowed)})"
        raise UserError(f"unknown key '{full_key}'{hint}", path=self.path, line=self.line_of(full_key))

    # -- composite types ---------------------------------------------------------------------
    def latlon(self, key: str, value) -> LatLon:
        if isinstance(value, dict):
            self.table(key, value, ("lat", "lon"), ("lat", "lon"))
            lat, lon = value["lat"], value["lon"]
        elif isinstance(value, list):
            lat, lon = self.array(key, value, length=2)
        else:
            self.fail(key, f"must be {{lat = ..., lon = ...}} or [lat, lon], got {_show(value)}")
        lat, lon = self.number(f"{key}.lat", lat), self.number(f"{key}.lon", lon)
        if abs(lat) > 90:
            self.fail(key, f"latitude {lat} is outside [-90, 90]")
        if abs(lon) > 180:
            self.fail(key, f"longitude {lon} is outside [-180, 180]")
        return LatLon(lat, lon)

    def polygon(self, key: str, value) -> tuple[LatLon, ...]:
        from shapely.geometry import LinearRing, Polygon
        from shapely.validation import explain_validity

        pts = [self.latlon(f"{key}[{i}]", p) for i, p in enumerate(self.array(key, value))]
        if len(pts) > 1 and pts[0] == pts[-1]:
            pts = pts[:-1]  # a closing point repeating the first is customary in GIS files
        if len(pts) < 3:
            self.fail(key, f"a polygon needs at least 3 distinct points, got {len(pts)}")
        ring = LinearRing([(p.lon, p.lat) for p in pts])
        poly = Polygon(ring)
        if not ring.is_simple or not poly.is_valid:
            why = explain_validity(poly)
            m = re.match(r"^(.*?)\[(\S+) (\S+)\]$", why)  # shapely speaks (x, y) = (lon, lat)
            if m:
                why = f"{m.group(1).lower()} near [{float(m.group(3)):.6f}, {float(m.group(2)):.6f}]"
            self.fail(key, f"polygon is not simple: {why} (edges must not cross)")
        if poly.area <= 0:
            self.fail(key, "polygon has no area")
        return tuple(pts)


def _show(value) -> str:
    text = repr(value) if not isinstance(value, str) else f"'{value}'"
    return text if len(text) < 60 else text[:57] + "..."


def _fields(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def _required(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls)
                 if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)


_TABLES = {"survey": SurveySection, "fleet": FleetSection, "ship": ShipSection, "area": AreaSection,
           "range": RangeSection}


def _ordered_speeds(r: _Reader, key: str, value, names: tuple[str, ...]) -> tuple[float, ...]:
    vals = tuple(r.number(f"{key}[{i}]", v) for i, v in enumerate(r.array(key, value, length=len(names))))
    if any(v <= 0 for v in vals) or any(a > b for a, b in zip(vals, vals[1:])):
        order = " <= ".join(names)
        r.fail(key, f"speeds must be > 0 and ordered {order}, got {list(vals)}")
    return vals


def _survey(r: _Reader, t: dict) -> SurveySection:
    k = "survey"
    out: dict = {}
    for name, value in t.items():
        key = f"{k}.{name}"
        if name == "headings_deg":
            items = value if isinstance(value, list) else [value]
            heads = tuple(r.number(f"{key}[{i}]", h) for i, h in enumerate(items))
            if not heads:
                r.fail(key, "must list at least one heading")
            for h in heads:
                if not 0.0 <= h < 360.0:
                    r.fail(key, f"heading {h:g} is outside [0, 360) degrees")
            out[name] = heads
        elif name in ("depth_m", "lane_spacing_m", "sample_spacing_m", "position_tolerance_m",
                      "depth_tolerance_m"):
            out[name] = r.positive(key, value)
        elif name == "heading_tolerance_deg":
            out[name] = r.positive(key, value)
            if out[name] >= 90:
                r.fail(key, f"must be below 90 degrees, got {value}")
        elif name in ("run_in_m", "run_out_m", "min_pass_separation_s"):
            out[name] = r.non_negative(key, value)
        elif name == "lanes":
            out[name] = r.integer(key, value)
            if out[name] < 1:
                r.fail(key, f"must be at least 1, got {value}")
        elif name == "extent_m":
            aft, fore = (r.number(f"{key}[{i}]", v) for i, v in enumerate(r.array(key, value, length=2)))
            if aft >= fore:
                r.fail(key, f"must be [aft, fore] with aft < fore (aft negative), got [{aft:g}, {fore:g}]")
            out[name] = (aft, fore)
        elif name == "direction":
            if value not in ("reciprocal", "same"):
                r.fail(key, f"must be 'reciprocal' or 'same', got {_show(value)}")
            out[name] = value
        elif name == "calibration":
            out[name] = r.boolean(key, value)
        elif name == "centre":
            out[name] = r.latlon(key, value)
    return SurveySection(**out)


def _fleet(r: _Reader, t: dict) -> FleetSection:
    k = "fleet"
    out: dict = {}
    for name, value in t.items():
        key = f"{k}.{name}"
        if name == "vehicles":
            if isinstance(value, list):
                names = tuple(r.string(f"{key}[{i}]", v) for i, v in enumerate(value))
                if not names:
                    r.fail(key, "must name at least one vehicle")
                for v in names:
                    if not _NAME.match(v):
                        r.fail(key, f"vehicle name '{v}' may hold only letters, digits, '_' and '-'")
                dup = sorted({v for v in names if names.count(v) > 1})
                if dup:
                    r.fail(key, f"vehicle name '{dup[0]}' is used twice")
            else:
                if isinstance(value, bool) or not isinstance(value, int):
                    r.fail(key, f"must be a count of vehicles or a list of names, got {_show(value)}")
                count = value
                if count < 1:
                    r.fail(key, f"must be at least 1 vehicle, got {value}")
                if count > 1000:
                    r.fail(key, f"{count} vehicles is more than fleetplan plans for (1000)")
                names = tuple(f"auv{i}" for i in range(1, count + 1))
            out[name] = names
        elif name == "speed_mps":
            out[name] = _ordered_speeds(r, key, value, ("min", "cruise", "max"))
        elif name in ("turn_radius_m", "endurance_s", "drag_k"):
            out[name] = r.positive(key, value)
        elif name in ("min_separation_m", "hotel_power_w"):
            out[name] = r.non_negative(key, value)
        elif name == "launch":
            out[name] = r.latlon(key, value)
    return FleetSection(**out)


def _ship(r: _Reader, t: dict) -> ShipSection:
    out: dict = {}
    for name, value in t.items():
        key = f"ship.{name}"
        if name in ("length_m", "beam_m", "draft_m"):
            out[name] = r.positive(key, value)
        elif name == "speed_mps":
            out[name] = _ordered_speeds(r, key, value, ("min", "max"))
        elif name == "transponders":
            items = []
            for i, item in enumerate(r.array(key, value)):
                ik = f"{key}[{i}]"
                r.table(ik, item, ("id", "x", "y", "z"), ("id", "x", "y", "z"))
                items.append(Transponder(id=r.string(f"{ik}.id", item["id"]), x=r.number(f"{ik}.x", item["x"]),
                                         y=r.number(f"{ik}.y", item["y"]), z=r.number(f"{ik}.z", item["z"])))
            _unique_ids(r, key, items)
            out[name] = tuple(items)
    return ShipSection(**out)


def _area(r: _Reader, t: dict) -> AreaSection:
    out: dict = {}
    for name, value in t.items():
        key = f"area.{name}"
        if name == "polygon":
            out[name] = r.polygon(key, value)
        elif name == "keep_out":
            out[name] = tuple(r.polygon(f"{key}[{i}]", p) for i, p in enumerate(r.array(key, value)))
    return AreaSection(**out)


def _range(r: _Reader, t: dict) -> RangeSection:
    items = []
    if "transponders" in t:
        key = "range.transponders"
        for i, item in enumerate(r.array(key, t["transponders"])):
            ik = f"{key}[{i}]"
            r.table(ik, item, ("id", "lat", "lon", "depth_m"), ("id", "lat", "lon", "depth_m"))
            pos = r.latlon(ik, {"lat": item["lat"], "lon": item["lon"]})
            items.append(BottomTransponder(id=r.string(f"{ik}.id", item["id"]), lat=pos.lat, lon=pos.lon,
                                           depth_m=r.non_negative(f"{ik}.depth_m", item["depth_m"])))
        _unique_ids(r, key, items)
    return RangeSection(transponders=tuple(items))


def _unique_ids(r: _Reader, key: str, items) -> None:
    seen = set()
    for it in items:
        if it.id in seen:
            r.fail(key, f"transponder id '{it.id}' is used twice")
        seen.add(it.id)


def _cross_checks(r: _Reader, spec: SurveySpec) -> None:
    s, f, ship = spec.survey, spec.fleet, spec.ship
    if s.depth_m <= ship.draft_m:
        r.fail("survey.depth_m", f"depth {s.depth_m:g} m is not below the ship's keel "
                                 f"(ship.draft_m = {ship.draft_m:g} m): the vehicles pass beneath the hull")
    if s.centre is not None and (spec.area.polygon or spec.area.keep_out):
        from shapely.geometry import Point, Polygon

        here = Point(s.centre.lon, s.centre.lat)
        if spec.area.polygon and not Polygon([(p.lon, p.lat) for p in spec.area.polygon]).covers(here):
            r.fail("survey.centre", f"range centre ({s.centre.lat:g}, {s.centre.lon:g}) is outside area.polygon: "
                                    "the passes must cross it inside the operating area")
        for i, ring in enumerate(spec.area.keep_out):
            if Polygon([(p.lon, p.lat) for p in ring]).covers(here):
                r.fail("survey.centre", f"range centre ({s.centre.lat:g}, {s.centre.lon:g}) is inside "
                                        f"area.keep_out[{i}]")
    if len(f.vehicles) > 1 and s.lanes > 1 and f.min_separation_m >= s.lane_spacing_m:
        r.fail("fleet.min_separation_m", f"{f.min_separation_m:g} m is not less than survey.lane_spacing_m "
                                         f"({s.lane_spacing_m:g} m): vehicles on neighbouring lanes would be "
                                         "too close")


def load_spec(path) -> SurveySpec:
    """Read and validate a survey spec (TOML); every problem raises `UserError` naming its key."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UserError("no such file", path=path) from None
    except OSError as exc:
        raise UserError(f"cannot read survey spec: {exc.strerror or exc}", path=path) from None
    if b"\x00" in raw:
        raise UserError("binary file, expected a TOML survey spec", path=path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise UserError("not UTF-8 text, expected a TOML survey spec", path=path, line=line) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column \d+\)|\(at end of document\)", msg)
        line = int(m.group(1)) if m and m.group(1) else (len(text.splitlines()) or None) if m else None
        reason = msg[:m.start()].strip() if m else msg
        raise UserError(f"invalid TOML: {reason}", path=path, line=line) from None
    r = _Reader(path, text)
    all_keys = {f"{t}.{k}": k for t, cls in _TABLES.items() for k in _fields(cls)}
    for name, value in doc.items():
        if name in _TABLES:
            if not isinstance(value, dict):
                r.fail(name, f"'{name}' must be a table [{name}], got {_show(value)}")
            continue
        near = difflib.get_close_matches(name, list(_TABLES), n=1, cutoff=0.6)
        if isinstance(value, dict) and near:
            raise UserError(f"unknown table [{name}] (did you mean [{near[0]}]?)", path=path,
                            line=r.line_of(name))
        inside = [full for full, k in all_keys.items() if k == name]
        if inside:
            raise UserError(f"key '{name}' must be inside its table (did you mean '{inside[0]}'?)",
                            path=path, line=r.line_of(name))
        raise UserError(f"unknown {'table' if isinstance(value, dict) else 'key'} '{name}' "
                        f"(tables: {', '.join('[' + t + ']' for t in _TABLES)})", path=path,
                        line=r.line_of(name))
    for name in ("survey", "fleet"):
        if name not in doc:
            raise UserError(f"missing table [{name}]", path=path, key=name)
    for name, cls in _TABLES.items():
        if name in doc:
            r.table(name, doc[name], _fields(cls), _required(cls))
    spec = SurveySpec(survey=_survey(r, doc["survey"]), fleet=_fleet(r, doc["fleet"]),
                      ship=_ship(r, doc.get("ship", {})), area=_area(r, doc.get("area", {})),
                      source=str(path), range=_range(r, doc.get("range", {})))
    _cross_checks(r, spec)
    return spec
