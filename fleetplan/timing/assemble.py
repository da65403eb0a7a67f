"""Turn solved gaps back into waypoints: the optimised plan, in the plan's own format."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fleetplan.geodesy import ned_to_geodetic
from fleetplan.plan import Plan, VehiclePlan, Waypoint
from fleetplan.timing.gaps import VehicleLayout
from fleetplan.timing.paths import loiter_lap
from fleetplan.timing.problem import GapSolution


def _leg_times(pts: np.ndarray, t0: float, speed) -> np.ndarray:
    seg = np.hypot(*np.diff(pts, axis=0).T)
    return t0 + np.concatenate([[0.0], np.cumsum(seg / speed)])


def _gap_rows(sol: GapSolution, recover: bool) -> list[tuple]:
    """(t, north, east, depth, speed, leg) rows from the gap's start up to, not including, its end."""
    g = sol.gap
    if sol.rows:
        return list(sol.rows)
    pts = sol.points
    speed = np.asarray(sol.seg_speed, float)
    if g.kind == "between" and sol.laps == 0 and len(pts) > 1:
        # no loiter: the transit must end on the run-in start at its time; absorb rounding in the speeds
        speed = speed * (sol.transit_s / (g.end.t - sol.depart_t))
    t = _leg_times(pts, sol.depart_t, speed)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    frac = cum / cum[-1] if cum[-1] > 0 else np.zeros_like(cum)
    depth = g.start.depth + frac * (g.end.depth - g.start.depth)
    leg = "recover" if recover else "transit"
    # the label is the speed flown along the 3-D leg (a dive or climb adds to the horizontal)
    flown = np.sqrt(np.diff(pts[:, 0]) ** 2 + np.diff(pts[:, 1]) ** 2 + np.diff(depth) ** 2) / \
        np.maximum(np.diff(t), 1e-12)
    rows = [(t[i], pts[i, 0], pts[i, 1], depth[i], flown[i], leg) for i in range(len(pts) - 1)]
    if sol.laps > 0:
        lap = loiter_lap(g.end.north, g.end.east, g.end.heading_rad, sol.lap_radius_m, sol.side)
        lap_t = _leg_times(lap, 0.0, sol.loiter_speed_mps)
        t_arr = t[-1]
        # whole laps end exactly at the run-in start; spread the solve's rounding over them
        scale = (g.end.t - t_arr) / (sol.laps * lap_t[-1])
        for k in range(sol.laps):
            base = t_arr + k * lap_t[-1] * scale
            for i in range(len(lap) - 1):
                rows.append((base + lap_t[i] * scale, lap[i, 0], lap[i, 1], g.end.depth,
                             sol.loiter_speed_mps / scale, "loiter"))
    return rows


def assemble_vehicle(lay: VehicleLayout, sols: list[GapSolution], origin,
                     calibration_shift_s: float = 0.0) -> VehiclePlan:
    wps = lay.vehicle.waypoints
    by_kind = {"launch": None, "recover": None}
    between = {}
    for s in sols:
        if s.gap.kind == "between":
            between[(s.gap.start.t, s.gap.end.t)] = s
        else:
            by_kind[s.gap.kind] = s
    out: list = []   # Waypoints kept as planned, and new rows (tuples) to become waypoints

    kinds = {g.kind for g in lay.gaps}
    if by_kind["launch"] is not None:
        out.extend(_gap_rows(by_kind["launch"], recover=False))
    elif "launch" in kinds:
        out.extend(wps[:lay.blocks[0].first])   # kept as planned
    for bi, b in enumerate(lay.blocks):
        if b.pass_index is None and calibration_shift_s:
            out.extend(replace(w, t=w.t + calibration_shift_s) for w in wps[b.first:b.last])
        else:
            out.extend(wps[b.first:b.last])
        nxt = lay.blocks[bi + 1] if bi + 1 < len(lay.blocks) else None
        if nxt is not None and nxt.first != b.last:
            s = between.get((wps[b.last].t, wps[nxt.first].t))
            if s is None:
                out.extend(wps[b.last:nxt.first])   # kept as planned
            else:
                out.extend(_gap_rows(s, recover=False))
    if by_kind["recover"] is not None:
        s = by_kind["recover"]
        out.extend(_gap_rows(s, recover=True))
        out.append(replace(wps[-1], t=float(s.arrive_t), speed=0.0, leg=s.gap.recover_leg))
    elif lay.blocks:
        out.extend(wps[lay.blocks[-1].last:])   # no recovery transit, or kept as planned
    rows = [r for r in out if not isinstance(r, Waypoint)]
    if rows:
        arr = np.array([r[:5] for r in rows], float)
        lat, lon = ned_to_geodetic(arr[:, 1], arr[:, 2], origin)
        it = iter(zip(rows, np.atleast_1d(lat), np.atleast_1d(lon)))
        out = [w if isinstance(w, Waypoint) else _row_wp(*next(it)) for w in out]
    return VehiclePlan(lay.vehicle.name, tuple(out))


def _row_wp(r, la, lo) -> Waypoint:
    return Waypoint(float(r[0]), float(r[1]), float(r[2]), float(r[3]), float(la), float(lo), float(r[4]), r[5])


def assemble_plan(plan: Plan, layouts: tuple[VehicleLayout, ...], sols: tuple[GapSolution, ...],
                  calibration_shift_s: float = 0.0) -> Plan:
    by_vehicle: dict[str, list[GapSolution]] = {}
    for s in sols:
        by_vehicle.setdefault(s.gap.vehicle, []).append(s)
    vehicles = tuple(assemble_vehicle(lay, by_vehicle.get(lay.vehicle.name, []), plan.origin, calibration_shift_s)
                     if lay.gaps else lay.vehicle for lay in layouts)
    return replace(plan, vehicles=vehicles)
