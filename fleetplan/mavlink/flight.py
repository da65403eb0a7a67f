"""A plan's vehicle flown headless by the simulated autopilot (no link, no bus): its true track
in the plan's local frame, with or without the bridge's schedule keeper. For dry runs that fold
MAVLink vehicles in without live processes, and for the benchmark of keeping time by speed."""

from __future__ import annotations

from fleetplan.geodesy import geodetic_to_ned, ned_to_geodetic
from fleetplan.mavlink.mission_items import plan_mission
from fleetplan.mavlink.schedule import Schedule
from fleetplan.mavlink.telemetry import plan_waypoint_of
from fleetplan.mavlink.vehicle import Limits, fly
from fleetplan.plan import Plan


def fly_plan_vehicle(plan: Plan, name: str, *, keep_schedule: bool = True, command_period_s: float = 1.0,
                     limits: Limits = Limits(), dt: float = 0.05, overrun_s: float = 600.0) -> dict:
    """truth.csv's columns (t, north_m, east_m, depth_m, heading_deg, speed_mps) in the plan frame,
    from the planned launch (MISSION_START at the first waypoint's time) to mission complete."""
    v = plan.vehicle(name)
    items = plan_mission(plan, v)
    sch = Schedule.for_plan(plan, v)
    hn, he, _ = geodetic_to_ned(items[0].lat, items[0].lon, plan.origin)
    hn, he = float(hn), float(he)
    last = {"t": -float("inf"), "v": None}

    def speed_at(t, s):
        if t - last["t"] >= command_period_s:        # the bridge commands once a second
            k = plan_waypoint_of(items, s.seq)
            cmd, _ = sch.speed_command(t, s.north + hn, s.east + he, s.depth,
                                       None if k is None else max(k - 1, 0))
            last.update(t=t, v=cmd)
        return last["v"]

    tr = fly(items, t0=v.waypoints[0].t, dt=dt, limits=limits, t_max=v.waypoints[-1].t + overrun_s,
             speed_at=speed_at if keep_schedule else None)
    lat, lon = ned_to_geodetic(tr["north_m"], tr["east_m"], tr["origin"])
    n, e, _ = geodetic_to_ned(lat, lon, plan.origin)
    out = {k: tr[k] for k in ("t", "depth_m", "heading_deg", "speed_mps")}
    out["north_m"], out["east_m"] = n, e
    return out
