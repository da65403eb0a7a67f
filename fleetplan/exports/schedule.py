"""`schedule.csv`: every vehicle's legs (one row per segment between consecutive waypoints).

Times are seconds after the plan epoch (and as UTC clock times); positions in the plan's local
NED frame about the origin and in WGS-84; `length_m` is over the ground, `path_m` through the
water (dives included), so `path_m / speed_mps = duration_s`. `bhv_leg` is the `LEG` counter value of the MOOS
behaviour that flies the row (empty for a leg that does not move), so a log of LEG maps back
to the schedule.
"""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path

from fleetplan.csvio import write_csv
from fleetplan.exports.legs import group_of_segment, segments
from fleetplan.plan import Plan

COLUMNS = ("vehicle", "seq", "leg", "pass", "lane", "bhv_leg", "t_start", "t_end", "duration_s",
           "speed_mps", "length_m", "path_m", "start_north", "start_east", "start_depth", "end_north",
           "end_east", "end_depth", "start_lat", "start_lon", "end_lat", "end_lon",
           "utc_start", "utc_end")


def _opt(v) -> str:
    return "" if v is None else str(v)


def schedule_rows(plan: Plan) -> dict[str, list[str]]:
    cols: dict[str, list[str]] = {c: [] for c in COLUMNS}

    def utc(t: float) -> str:
        return (plan.epoch + timedelta(seconds=t)).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"

    for v in plan.vehicles:
        leg_no = group_of_segment(v)
        for s in segments(v):
            a, b = s.start, s.end
            row = {"vehicle": v.name, "seq": str(s.index), "leg": s.kind, "pass": _opt(a.pass_index),
                   "lane": _opt(a.lane), "bhv_leg": _opt(leg_no.get(s.index)),
                   "t_start": f"{a.t:.3f}", "t_end": f"{b.t:.3f}", "duration_s": f"{s.duration_s:.3f}",
                   "speed_mps": f"{s.speed_mps:.4f}", "length_m": f"{s.length_m:.3f}", "path_m": f"{s.path_m:.3f}",
                   "start_north": f"{a.north:.3f}", "start_east": f"{a.east:.3f}",
                   "start_depth": f"{a.depth:.3f}", "end_north": f"{b.north:.3f}",
                   "end_east": f"{b.east:.3f}", "end_depth": f"{b.depth:.3f}",
                   "start_lat": f"{a.lat:.9f}", "start_lon": f"{a.lon:.9f}",
                   "end_lat": f"{b.lat:.9f}", "end_lon": f"{b.lon:.9f}",
                   "utc_start": utc(a.t), "utc_end": utc(b.t)}
            for c in COLUMNS:
                cols[c].append(row[c])
    return cols


def write(plan: Plan, spec, directory: Path) -> list[Path]:
    path = Path(directory) / "schedule.csv"
    epoch = plan.epoch.isoformat().replace("+00:00", "Z")
    write_csv(path, schedule_rows(plan),
              comment=(f"fleetplan schedule: one row per leg (segment between waypoints) per vehicle\n"
                       f"epoch {epoch}; t in s after it; north/east/depth in m about origin "
                       f"{plan.origin.lat:.9f}, {plan.origin.lon:.9f} (depth positive down)"))
    return [path]
