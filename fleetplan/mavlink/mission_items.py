"""A vehicle's plan as the MAVLink mission it flies: MISSION_ITEM_INT rows, sequence 0 = home.

Built on the WPL export's item generation (fleetplan.exports.wpl.mission_items, home_position),
so the mission uploaded over a link is the one in `NAME.waypoints`: NAV_WAYPOINT in
MAV_FRAME_GLOBAL_RELATIVE_ALT with depth as negative altitude, DO_CHANGE_SPEED where the leg
speed changes, home (the launch point, at the surface) at sequence 0.

Items are kept in their wire form: lat/lon as int32 degrees x 1e7 and params/z as float32, so
comparing what was sent with what a vehicle returns is exact for MISSION_ITEM_INT. The legacy
MISSION_ITEM carries lat/lon as float32 (about 0.6 m of resolution at 116 deg of longitude),
which `differences(..., legacy=True)` allows for.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from fleetplan.exports import wpl
from fleetplan.plan import Plan, VehiclePlan

GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})   # frames whose x, y are lat, lon
MAV_MISSION_TYPE_MISSION = 0


def f32(v: float) -> float:
    """What a float survives as in a MAVLink float field."""
    return float(np.float32(v))


@dataclass(frozen=True)
class WireItem:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int            # lat deg x 1e7 for global frames (param5 otherwise)
    y: int            # lon deg x 1e7
    z: float          # alt m (negative = depth) for NAV items
    waypoint: int | None = None   # index in the vehicle's plan, for NAV items (not on the wire)

    @property
    def lat(self) -> float:
        return self.x * 1e-7

    @property
    def lon(self) -> float:
        return self.y * 1e-7

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES


def wire_item(seq: int, frame: int, command: int, params, lat: float, lon: float, alt: float, *,
              current: int = 0, autocontinue: int = 1, waypoint: int | None = None) -> WireItem:
    """From degrees (global frames) or raw param5/6 values, rounded as MISSION_ITEM_INT carries them."""
    scale = 1e7 if frame in GLOBAL_FRAMES else 1.0
    return WireItem(seq, int(frame), int(command), int(current), int(autocontinue),
                    tuple(f32(p) for p in params), int(round(lat * scale)), int(round(lon * scale)),
                    f32(alt), waypoint)


def home_of(plan: Plan, vehicle: VehiclePlan) -> tuple[float, float, float]:
    """The launch point recorded in plan.json's `survey.fleet.launch` (as the exports use the
    spec's), else the vehicle's first waypoint: what `NAME.waypoints` has at sequence 0."""
    launch = ((plan.survey or {}).get("fleet") or {}).get("launch")
    spec = None
    if isinstance(launch, dict) and "lat" in launch and "lon" in launch:
        spec = SimpleNamespace(fleet=SimpleNamespace(
            launch=SimpleNamespace(lat=float(launch["lat"]), lon=float(launch["lon"]))))
    return wpl.home_position(plan, vehicle, spec)


def plan_mission(plan: Plan, vehicle: VehiclePlan | str) -> list[WireItem]:
    """The whole mission for one vehicle: home at seq 0, then the export's items."""
    if isinstance(vehicle, str):
        vehicle = plan.vehicle(vehicle)
    lat0, lon0, alt0 = home_of(plan, vehicle)
    items = [wire_item(0, wpl.MAV_FRAME_GLOBAL, wpl.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 0), lat0, lon0, alt0,
                       current=1)]
    for seq, it in enumerate(wpl.mission_items(vehicle), start=1):
        items.append(wire_item(seq, it.frame, it.command, it.params, it.lat, it.lon, it.alt,
                               waypoint=it.waypoint))
    return items


def from_message(msg) -> WireItem:
    """A received MISSION_ITEM_INT or legacy MISSION_ITEM as a WireItem."""
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    if msg.get_type() == "MISSION_ITEM_INT":
        return WireItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                        tuple(f32(p) for p in params), int(msg.x), int(msg.y), f32(msg.z))
    return wire_item(msg.seq, msg.frame, msg.command, params, msg.x, msg.y, msg.z,
                     current=msg.current, autocontinue=msg.autocontinue)


def legacy_xy(item: WireItem) -> tuple[float, float]:
    """x, y as MISSION_ITEM's float fields carry them (degrees for global frames)."""
    if item.is_global:
        return item.x * 1e-7, item.y * 1e-7
    return float(item.x), float(item.y)


def differences(sent: list[WireItem], got: list[WireItem], *, legacy: bool = False,
                ignore_home: bool = True) -> list[str]:
    """What differs between the mission sent and the one read back, one line per item.

    Home (seq 0) is the vehicle's own on ArduPilot, which overwrites it with where it was
    armed, so it is not compared unless asked."""
    out = []
    if len(sent) != len(got):
        out.append(f"vehicle holds {len(got)} items, {len(sent)} were sent")
    for a, b in zip(sent, got):
        if ignore_home and a.seq == 0:
            continue
        bad = []
        for name in ("seq", "frame", "command", "autocontinue"):
            if getattr(a, name) != getattr(b, name):
                bad.append(f"{name} {getattr(a, name)} != {getattr(b, name)}")
        if any(f32(p) != f32(q) for p, q in zip(a.params, b.params)):
            bad.append(f"params {a.params} != {b.params}")
        if f32(a.z) != f32(b.z):
            bad.append(f"z {a.z} != {b.z}")
        for name in ("x", "y"):
            va, vb = getattr(a, name), getattr(b, name)
            # float32 degrees: 24-bit mantissa, plus rounding to 1e-7 on the way back
            tol = (abs(va) * 2.0 ** -23 + 1.0) if legacy and a.is_global else 0
            if abs(va - vb) > tol:
                bad.append(f"{name} {va} != {vb}")
        if bad:
            out.append(f"item {a.seq}: " + ", ".join(bad))
    return out

