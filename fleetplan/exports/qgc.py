"""QGroundControl export: `NAME.plan` (JSON plan file, fileType "Plan", version 1).

The mission is the same item list as the WPL export (wpl.mission_items): NAV_WAYPOINT items in
MAV_FRAME_GLOBAL_RELATIVE_ALT with depth as negative altitude, DO_CHANGE_SPEED where the leg
speed changes, for an ArduPilot (firmwareType 3) submarine (vehicleType 12). The geofence holds
the operating area as an inclusion polygon and each keep-out zone as an exclusion polygon; the
rally point is the recovery point at the surface.
"""

from __future__ import annotations

import json
from pathlib import Path

from fleetplan.exports.areas import operating_area
from fleetplan.exports.specfacts import cruise_speed_mps
from fleetplan.exports.wpl import MAV_CMD_NAV_WAYPOINT, home_position, mission_items
from fleetplan.plan import Plan, VehiclePlan

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SUBMARINE = 12
ALTITUDE_MODE_RELATIVE = 1      # QGC's QGroundControlQmlGlobal::AltitudeModeRelative
QGC_DEFAULT_FENCE_ACTION = 2


def _item(it, jump_id: int) -> dict:
    if it.command == MAV_CMD_NAV_WAYPOINT:
        # No Altitude/AltitudeMode/AMSLAltAboveTerrain keys: QGC versions disagree on their types
        # (AMSLAltAboveTerrain Double in some, Null in others); without them every version takes
        # the altitude from param 7 and the mode from the frame (relative).
        return {"autoContinue": True, "command": it.command, "doJumpId": jump_id, "frame": it.frame,
                # yaw null (NaN): keep the autopilot's own heading behaviour, as QGC writes it
                "params": [it.params[0], it.params[1], it.params[2], None, it.lat, it.lon, it.alt],
                "type": "SimpleItem"}
    return {"autoContinue": True, "command": it.command, "doJumpId": jump_id, "frame": it.frame,
            "params": [*it.params, 0, 0, 0], "type": "SimpleItem"}


def _fence(ring, *, inclusion: bool) -> dict:
    # fenceAction: QGC's default (2, hold); one QGC release required the key, later ones not
    return {"version": 1, "inclusion": inclusion, "fenceAction": QGC_DEFAULT_FENCE_ACTION,
            "polygon": [[float(lat), float(lon)] for lat, lon in ring]}


def plan_document(plan: Plan, vehicle: VehiclePlan, spec=None) -> dict:
    items = [_item(it, k) for k, it in enumerate(mission_items(vehicle), start=1)]
    cruise = cruise_speed_mps(plan, spec)
    if cruise is None:
        speeds = [w.speed for w in vehicle.waypoints if w.speed > 0]
        cruise = max(speeds) if speeds else 1.0
    area = operating_area(plan, spec)
    polygons = []
    if area.polygon:
        polygons.append(_fence(area.polygon, inclusion=True))
    for zone in area.keep_out:
        polygons.append(_fence(zone, inclusion=False))
    last = vehicle.waypoints[-1]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "fleetplan",
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": MAV_TYPE_SUBMARINE,
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "cruiseSpeed": cruise,
            "hoverSpeed": cruise,
            "plannedHomePosition": list(home_position(plan, vehicle, spec)),
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": polygons},
        "rallyPoints": {"version": 2, "points": [[last.lat, last.lon, 0.0]]},
    }


def write(plan: Plan, spec, directory: Path) -> list[Path]:
    written = []
    for v in plan.vehicles:
        if not v.waypoints:
            continue
        path = Path(directory) / f"{v.name}.plan"
        path.write_text(json.dumps(plan_document(plan, v, spec), indent=2) + "\n")
        written.append(path)
    return written
