"""A free ship schedule: the ship's speeds between passes chosen for the shortest survey.

When the track came from an untimed route (GPX route, RTZ without a schedule) the closed-form
plan assumed a speed. The passes themselves keep that speed, because the intercept geometry
and the grid were computed for it; between passes (and on the approach to the first) the ship
may steam at any constant speed within `[ship] speed_mps = [min, max]`. A pass then simply
moves in time by Δ_k: the ship reaches the same places at the same speed Δ_k later, so every
grid point keeps its ship-frame position and every measurement leg its geometry.

Variables: the duration of each stretch of route between passes. Constraints: every
vehicle's transit from one pass to the next still fits at its top speed, launch is no earlier
than the plan's start, and endurance holds. Objective: the end of the last pass. That is a
linear programme; it is solved with the same CasADi/IPOPT stack as the rest.
"""

from __future__ import annotations

import time
from dataclasses import replace

import casadi as ca
import numpy as np

from fleetplan.errors import UserError
from fleetplan.plan import Plan, VehiclePlan
from fleetplan.spec import SurveySpec
from fleetplan.track import LocalTrack
from fleetplan.timing.gaps import plan_layouts
from fleetplan.timing.problem import build_units, build_warp, fastest_s, rigid_groups
from fleetplan.timing.zones import zones_ne

SLACK_S = 1.0  # s of margin per transit so the energy stage is never on a knife edge


def pass_windows(plan: Plan) -> dict[int, tuple[float, float]]:
    """Pass index -> (first run-in start, last run-out end) over the fleet."""
    win: dict[int, list[float]] = {}
    for lay in plan_layouts(plan):
        w = lay.vehicle.waypoints
        for b in lay.blocks:
            if b.pass_index is None:
                continue
            lo, hi = w[b.first].t, w[b.last].t
            cur = win.setdefault(b.pass_index, [lo, hi])
            cur[0], cur[1] = min(cur[0], lo), max(cur[1], hi)
    for p in plan.passes:
        if p.index in win:
            win[p.index][0] = min(win[p.index][0], p.t_gate)
            win[p.index][1] = max(win[p.index][1], p.t_gate)
    return {k: (v[0], v[1]) for k, v in sorted(win.items())}


def _arc_length(track: LocalTrack) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(track.north), np.diff(track.east)))])


def shift_plan(plan: Plan, shifts: dict[int, float], track: LocalTrack | None = None) -> Plan:
    """The plan with pass k's legs, gate and grid moved by shifts[k] seconds (and a new ship track).

    A launch moves with the block it leads to, a recovery with the block it leaves; the
    waypoints of a transit between two blocks are spread linearly over its new duration (the
    optimiser re-times them anyway; they only need to stay in order).
    """
    vehicles = []
    for lay in plan_layouts(plan):
        wps = list(lay.vehicle.waypoints)
        if not lay.blocks:
            vehicles.append(lay.vehicle)
            continue
        d = [shifts.get(b.pass_index, 0.0) if b.pass_index is not None else 0.0 for b in lay.blocks]
        new_t = [w.t for w in wps]
        for i in range(0, lay.blocks[0].first):
            new_t[i] = wps[i].t + d[0]
        for k, b in enumerate(lay.blocks):
            for i in range(b.first, b.last + 1):
                new_t[i] = wps[i].t + d[k]
            if k + 1 < len(lay.blocks):
                nb = lay.blocks[k + 1]
                a0, a1 = wps[b.last].t, wps[nb.first].t
                b0, b1 = a0 + d[k], a1 + d[k + 1]
                for i in range(b.last + 1, nb.first):
                    new_t[i] = b0 + (wps[i].t - a0) * (b1 - b0) / (a1 - a0)
        for i in range(lay.blocks[-1].last + 1, len(wps)):
            new_t[i] = wps[i].t + d[-1]
        vehicles.append(VehiclePlan(lay.vehicle.name, tuple(replace(w, t=t) for w, t in zip(wps, new_t))))
    passes = tuple(replace(p, t_gate=p.t_gate + shifts.get(p.index, 0.0),
                           extra=shift_extra_times(p.extra, shifts.get(p.index, 0.0))) for p in plan.passes)
    grid = tuple(replace(g, t=g.t + shifts.get(g.pass_index, 0.0)) for g in plan.grid)
    return replace(plan, vehicles=tuple(vehicles), passes=passes, grid=grid,
                   ship_track=track if track is not None else plan.ship_track)


def shift_extra_times(extra: dict, d: float) -> dict:
    """Times kept in a pass's extra fields (t_*, *_t, t0/t1, nested) move with the pass."""
    out = {}
    for k, v in extra.items():
        timed = k.startswith("t_") or k.endswith("_t") or k in ("t0", "t1")
        if isinstance(v, dict):
            out[k] = shift_extra_times(v, d)
        elif timed and isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = v + d
        elif timed and isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v):
            out[k] = [x + d for x in v]
        else:
            out[k] = v
    return out


def free_schedule(plan: Plan, spec: SurveySpec) -> tuple[Plan, dict]:
    """(plan with the passes moved to the fastest schedule the fleet supports, summary)."""
    smin, smax = spec.ship.speed_mps
    fleet = spec.fleet
    track = plan.ship_track
    win = pass_windows(plan)
    if not win:
        return plan, {"free": False, "reason": "no passes"}
    order = list(win)
    s_of_t = _arc_length(track)
    s_at = lambda t: float(np.interp(t, track.t, s_of_t))  # noqa: E731
    # stretches: approach to the first pass, then between consecutive passes
    bounds = []  # (t_from, t_to) in the old schedule
    prev_end = float(track.t[0])
    for k in order:
        bounds.append((prev_end, win[k][0]))
        prev_end = win[k][1]
    dist = [max(0.0, s_at(b) - s_at(a)) for a, b in bounds]
    old = [b - a for a, b in bounds]

    opti = ca.Opti()
    tau = [opti.variable() for _ in bounds]
    shift = {}
    acc = 0
    for i, k in enumerate(order):
        if dist[i] > 0 and old[i] > 0:
            opti.subject_to(opti.bounded(dist[i] / smax * (1 + 1e-6), tau[i], dist[i] / smin * (1 - 1e-6)))
            opti.set_initial(tau[i], old[i])
        else:
            opti.subject_to(tau[i] == old[i])  # a stretch the ship does not move along keeps its time
            opti.set_initial(tau[i], old[i])
        acc = acc + (tau[i] - old[i])
        shift[k] = acc
    layouts = plan_layouts(plan)
    zones = zones_ne(spec, plan.origin)
    blocked: set = set()
    live = tuple(lay for lay in layouts if lay.gaps)
    units = build_units(live, fleet, frozenset(rigid_groups(live)[1]), zones, blocked)
    # gaps that must keep their planned path (no clear shortest path, or crossing paths): their
    # fastest is that path at the top speed the plan's speeds allow
    kept: dict[tuple, list] = {}
    for lay in live:
        for g in lay.gaps:
            if g.group in blocked or g.group in rigid_groups(live)[1]:
                kept.setdefault(g.group, []).append(g)
    warps = [w for w in (build_warp(gs, live) for gs in kept.values()) if w is not None]
    t_earliest = min(v.waypoints[0].t for v in plan.vehicles if v.waypoints)
    named = []
    for u in units:
        g = u.gaps[0]
        fast = fastest_s(u, fleet)
        d_next = shift[g.next_pass] if g.next_pass in shift else 0
        d_prev = shift[g.prev_pass] if g.prev_pass in shift else 0
        _gap_room(opti, named, g, fast, d_next, d_prev, t_earliest)
    vmax = fleet.speed_mps[2]
    for w in warps:
        g = w.gaps[0]
        act = ~np.isnan(w.speed)
        fastest = np.where(act.any(0), np.nanmax(np.where(act, w.speed, np.nan), axis=0) / vmax, 0.0)
        fast = float(np.sum(np.diff(w.s) * np.minimum(fastest, 1.0)))
        d_next = shift[g.next_pass] if g.next_pass in shift else 0
        d_prev = shift[g.prev_pass] if g.prev_pass in shift else 0
        _gap_room(opti, named, g, fast, d_next, d_prev, t_earliest)
    for lay in layouts:
        if not lay.blocks:
            continue
        w = lay.vehicle.waypoints
        first = lay.blocks[0]
        last = lay.blocks[-1]
        t0 = w[first.first].t + (shift.get(first.pass_index, 0) if first.pass_index is not None else 0)
        t1 = w[last.last].t + (shift.get(last.pass_index, 0) if last.pass_index is not None else 0)
        for u in units:
            if u.gaps[0].vehicle == lay.vehicle.name and u.kind == "launch":
                t0 = t0 - fastest_s(u, fleet)
            if u.gaps[0].vehicle == lay.vehicle.name and u.kind == "recover":
                t1 = t1 + fastest_s(u, fleet)
        c = fleet.endurance_s - (t1 - t0)
        if not isinstance(c, float):
            opti.subject_to(c >= 0)
            named.append((c, f"{lay.vehicle.name} would exceed its endurance of {fleet.endurance_s:g} s"))
    end = win[order[-1]][1] + shift[order[-1]]
    opti.minimize((end - track.t[0]) / max(1.0, win[order[-1]][1] - track.t[0]))
    opti.solver("ipopt", {"expand": True, "print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    t_w = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError:
        worst = min(named, key=lambda x: float(opti.debug.value(x[0])), default=(None, "no constraint"))
        raise UserError(f"no ship schedule within [ship] speed_mps = [{smin:g}, {smax:g}] works: "
                        f"{worst[1]}", key="ship.speed_mps") from None
    solve_s = time.perf_counter() - t_w
    d = {k: float(sol.value(v)) if isinstance(v, ca.MX) else float(v) for k, v in shift.items()}
    taus = [float(sol.value(t)) for t in tau]
    new_track = _retime_track(track, bounds, taus, win, order, d, s_of_t)
    shifted = shift_plan(plan, d, new_track)
    old_survey = win[order[-1]][1] - float(track.t[0])
    new_survey = old_survey + d[order[-1]]
    speeds = [dist[i] / taus[i] if taus[i] > 0 and dist[i] > 0 else None for i in range(len(bounds))]
    summary = {"free": True, "speed_bounds_mps": [smin, smax],
               "stretch_speeds_mps": speeds, "pass_shift_s": {str(k): v for k, v in d.items()},
               "survey_s": new_survey, "closed_form_survey_s": old_survey,
               "survey_shorter_s": old_survey - new_survey,
               "status": str(opti.stats().get("return_status")), "iterations": int(opti.stats().get("iter_count", 0)),
               "solve_s": solve_s}
    shifted = replace(shifted, summary={**shifted.summary, "survey_s": new_survey})
    return shifted, summary


def _gap_room(opti, named, g, fast, d_next, d_prev, t_earliest) -> None:
    """Constrain gap `g` to keep at least its fastest time (plus slack) under the new schedule."""
    if g.kind == "between":
        c = g.duration_s + d_next - d_prev - fast - SLACK_S
        what = f"{g.describe()} needs {fast:.0f} s at top speed"
    elif g.kind == "launch":
        c = g.end.t + d_next - fast - SLACK_S - t_earliest
        what = f"{g.describe()} needs {fast:.0f} s at top speed after the plan starts"
    else:
        return
    if isinstance(c, (int, float)):
        return  # a gap the ship's schedule does not move
    opti.subject_to(c >= 0)
    named.append((c, what))


def _retime_track(track: LocalTrack, bounds, taus, win, order, shifts, s_of_t) -> LocalTrack:
    """Ship times under the new schedule: constant speed along each stretch, shifted in passes."""
    t = np.asarray(track.t, float)
    new = t.copy()
    speed = np.asarray(track.speed_mps, float).copy() if len(track.speed_mps) == len(t) else np.zeros_like(t)
    prev_shift = 0.0
    for i, k in enumerate(order):
        a, b = bounds[i]
        a_new = a + prev_shift
        m = (t >= a) & (t < b)
        if b > a and np.any(m):
            sa, sb = np.interp(a, t, s_of_t), np.interp(b, t, s_of_t)
            frac = (s_of_t[m] - sa) / (sb - sa) if sb > sa else (t[m] - a) / (b - a)
            new[m] = a_new + frac * taus[i]
            if sb > sa and taus[i] > 0:
                speed[m] = (sb - sa) / taus[i]
        w0, w1 = win[k]
        mw = (t >= w0) & (t <= w1)
        new[mw] = t[mw] + shifts[k]
        prev_shift = shifts[k]
    tail = t > win[order[-1]][1]
    new[tail] = t[tail] + shifts[order[-1]]
    keep = np.concatenate([[True], np.diff(new) > 1e-9])
    return LocalTrack(new[keep], np.asarray(track.north)[keep], np.asarray(track.east)[keep],
                      np.asarray(track.heading_deg)[keep], speed[keep] if len(speed) else speed)
