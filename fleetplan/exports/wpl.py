"""MAVLink mission export: `NAME.waypoints` in the `QGC WPL 110` text format (ArduSub-style).

Sequence 0 is the home position (the launch point, at the surface); then the plan's waypoints
as MAV_CMD_NAV_WAYPOINT in MAV_FRAME_GLOBAL_RELATIVE_ALT with depth as negative altitude
(home is at the water surface), and a MAV_CMD_DO_CHANGE_SPEED wherever the leg speed changes.

ArduPilot starts the DO commands that follow a NAV command when it advances past that NAV
command (AP_Mission::advance_current_nav_cmd), so a speed change for the leg that starts at
waypoint k is placed after waypoint k's item and before waypoint k+1's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fleetplan.exports.legs import segments
from fleetplan.exports.specfacts import launch_point
from fleetplan.plan import Plan, VehiclePlan

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_MISSION = 2
SPEED_TYPE_GROUND = 1            # DO_CHANGE_SPEED param1: ground speed (through the water for a sub)
ACCEPTANCE_RADIUS_M = 2.0
SPEED_CHANGE_MPS = 1e-3          # speeds equal to this are not worth a command


@dataclass(frozen=True)
class MissionItem:
    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat: float
    lon: float
    alt: float
    waypoint: int | None = None   # index in the vehicle's plan, for NAV items


def mission_items(vehicle: VehiclePlan, *, acceptance_m: float = ACCEPTANCE_RADIUS_M) -> list[MissionItem]:
    """The mission after home: NAV_WAYPOINT per plan waypoint, DO_CHANGE_SPEED where speed changes."""
    segs = segments(vehicle)
    items: list[MissionItem] = []

    def speed_item(v: float) -> MissionItem:
        return MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                           (SPEED_TYPE_GROUND, float(v), -1.0, 0.0), 0.0, 0.0, 0.0)

    current = None
    if segs:
        current = segs[0].speed_mps
        items.append(speed_item(current))   # for the run to the first waypoint and its leg
    for k, w in enumerate(vehicle.waypoints):
        # a leg that does not move is a planned wait there: the autopilot's hold time (param1)
        hold = segs[k].duration_s if k < len(segs) and not segs[k].moves else 0.0
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 (max(hold, 0.0), acceptance_m, 0.0, 0.0), w.lat, w.lon, -w.depth if w.depth else 0.0,
                                 waypoint=k))
        if k < len(segs) and segs[k].moves:
            v = segs[k].speed_mps
            if current is None or abs(v - current) > SPEED_CHANGE_MPS:
                items.append(speed_item(v))
                current = v
    return items


def home_position(plan: Plan, vehicle: VehiclePlan, spec=None) -> tuple[float, float, float]:
    """Home (lat, lon, alt): the spec's launch point (from `spec`, else as plan.json records the
    spec), else the vehicle's first waypoint; at the surface."""
    launch = launch_point(plan, spec)
    if launch is not None:
        return launch[0], launch[1], 0.0
    w = vehicle.waypoints[0]
    return w.lat, w.lon, 0.0


def wpl_text(plan: Plan, vehicle: VehiclePlan, spec=None) -> str:
    lat0, lon0, alt0 = home_position(plan, vehicle, spec)
    rows = [(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0), lat0, lon0, alt0)]
    for seq, it in enumerate(mission_items(vehicle), start=1):
        rows.append((seq, 0, it.frame, it.command, it.params, it.lat, it.lon, it.alt))
    lines = ["QGC WPL 110"]
    for seq, cur, frame, cmd, p, lat, lon, alt in rows:
        lines.append("\t".join([str(seq), str(cur), str(frame), str(cmd),
                                *(f"{v:.6f}" for v in p), f"{lat:.9f}", f"{lon:.9f}", f"{alt:.3f}", "1"]))
    return "\n".join(lines) + "\n"


def write(plan: Plan, spec, directory: Path) -> list[Path]:
    written = []
    for v in plan.vehicles:
        if not v.waypoints:
            continue
        path = Path(directory) / f"{v.name}.waypoints"
        path.write_text(wpl_text(plan, v, spec))
        written.append(path)
    return written
