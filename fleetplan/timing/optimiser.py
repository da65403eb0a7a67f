"""`optimise(plan, spec, track)`: the closed-form plan made least-energy, with lazy separation.

1. When the ship's track is an untimed route and `[ship] speed_mps` is given, the ship's speeds
   between passes are chosen first (`schedule.free_schedule`): the shortest survey the fleet
   can support; the passes move in time, their geometry does not.
2. The fleet's timing problem (`problem.TimingProblem`) is solved for the (new) schedule, in
   rounds. Between passes each vehicle first gets its own shortest path; a group whose
   vehicles then come too close flies as the rigid formation; one that still does, or whose
   every path crosses a zone, keeps its planned path and is only re-timed.
3. Every pair of vehicles is checked for `min_separation_m`; where a solve brought two
   vehicles too close on their launch or recovery transits, an ordering constraint for that
   pair only is added and the problem solved again (all pairs up front would be slow and
   almost never active).
4. The last resort keeps every planned path and re-times them all, which cannot bring two
   vehicles closer than the closed-form plan did; only if even that cannot be flown is the
   request refused, with the first constraint that failed, in the user's words.
"""

from __future__ import annotations

import time
from dataclasses import replace

from fleetplan.errors import UserError
from fleetplan.plan import Plan
from fleetplan.spec import SurveySpec
from fleetplan.timing.assemble import assemble_plan
from fleetplan.timing.energy import plan_energy_j
from fleetplan.timing.gaps import plan_layouts
from fleetplan.timing.problem import TimingProblem, rigid_groups
from fleetplan.timing.separation import conflicts
from fleetplan.timing.zones import groups_outside, zones_ne

MAX_ROUNDS = 12
MAX_ORDER_ROUNDS = 2   # rounds of lazy ordering a launch or recovery group gets before it is kept as planned


CAL_STEP_S = 10.0
CAL_RANGE_S = 1800.0


def calibration_shift_bounds(plan: Plan, layouts, spec: SurveySpec) -> tuple[float, float] | None:
    """How far in time the calibration circles may move and stay clear of the ship.

    Clearance as the closed-form planner asks (100 m or two ship lengths), or the plan's own
    clearance if that was less; scanned in CAL_STEP_S steps either side of the planned time.
    None when the vehicles do not calibrate together.
    """
    import numpy as np
    cal = []
    for lay in layouts:
        blocks = [b for b in lay.blocks if b.pass_index is None]
        if len(blocks) != 1:
            return None if cal or any(b.pass_index is None for la in layouts for b in la.blocks) else None
        cal.append(lay.vehicle.waypoints[blocks[0].first:blocks[0].last + 1])
    if not cal or np.ptp([c[0].t for c in cal]) > 1e-6:
        return None
    t = np.concatenate([[w.t for w in c] for c in cal])
    ne = np.concatenate([[[w.north, w.east] for w in c] for c in cal])
    track = plan.ship_track

    def clearance(shift: float) -> float:
        sn, se, _ = track.at(t + shift)
        return float(np.min(np.hypot(sn - ne[:, 0], se - ne[:, 1])))

    need = min(max(100.0, 2.0 * spec.ship.length_m), clearance(0.0))
    lo = hi = 0.0
    while lo - CAL_STEP_S >= -CAL_RANGE_S and clearance(lo - CAL_STEP_S) >= need:
        lo -= CAL_STEP_S
    while hi + CAL_STEP_S <= CAL_RANGE_S and clearance(hi + CAL_STEP_S) >= need:
        hi += CAL_STEP_S
    # a shift that the ship track does not cover says nothing about clearance
    lo = max(lo, float(track.t[0]) - float(t.min()))
    hi = min(hi, float(track.t[-1]) - float(t.max()))
    return (min(lo, 0.0), max(hi, 0.0))


def _reshape_blocked(layouts, fleet, zones, rigid: set) -> dict:
    """{group: [GapSolution]} for rigid formation transits with no clear Dubins path, flown as a
    formation OCP from the planned (clear) path; groups where that fails are left out."""
    import numpy as np
    from fleetplan.timing.problem import GapSolution, _rigid_slots, build_units
    from fleetplan.timing.transit_ocp import plan_formation_transit
    if zones is None:
        return {}
    blocked: set = set()
    build_units(layouts, fleet, frozenset(), zones, blocked)
    area, keep = zones
    convex = [z for z in keep if abs(z.convex_hull.area - z.area) < 1e-6 * max(z.area, 1.0)]
    if len(convex) != len(keep) or (area is not None and abs(area.convex_hull.area - area.area) > 1e-6 * area.area):
        return {}   # the OCP takes convex zones only
    out = {}
    vmin, _, vmax = fleet.speed_mps
    for grp in sorted(blocked & rigid, key=str):
        gaps = [g for lay in layouts for g in lay.gaps if g.group == grp]
        slots = _rigid_slots(gaps)
        if slots is None or grp[0] != "between":
            continue
        g0 = gaps[0]
        by_name = {lay.vehicle.name: lay.vehicle for lay in layouts}
        t = np.linspace(g0.start.t, g0.end.t, 200)
        centre = np.mean([np.column_stack(by_name[g.vehicle].position_at(t)[:2]) for g in gaps], axis=0)
        A = np.mean([[g.start.north, g.start.east] for g in gaps], axis=0)
        B = np.mean([[g.end.north, g.end.east] for g in gaps], axis=0)
        try:
            res = plan_formation_transit((A[0], A[1], g0.start.heading_rad), (B[0], B[1], g0.end.heading_rad),
                                         g0.duration_s, slots, fleet, centre, keep_out=keep, area=area)
        except Exception:   # noqa: BLE001 - a failed reshape only means the planned path is kept
            continue
        if not res.success:
            continue
        sols, ok = [], True
        from shapely.geometry import LineString
        for i, g in enumerate(gaps):
            pts = np.column_stack([res.north[i], res.east[i]])
            pts[0], pts[-1] = (g.start.north, g.start.east), (g.end.north, g.end.east)
            line = LineString(pts)
            if (area is not None and not area.covers(line)) or any(z.intersects(line) for z in keep):
                ok = False
                break
            tt = g0.start.t + res.t
            depth = np.linspace(g.start.depth, g.end.depth, len(tt))
            v = np.sqrt(np.sum(np.diff(pts, axis=0) ** 2, axis=1) + np.diff(depth) ** 2) / np.diff(tt)
            if v.min() < vmin or v.max() > vmax:
                ok = False
                break
            rows = tuple((float(tt[k]), float(pts[k, 0]), float(pts[k, 1]), float(depth[k]), float(v[k]), "transit")
                         for k in range(len(tt) - 1))
            sols.append(GapSolution(g, pts, v, float(tt[0]), rows=rows, rows_arrive_t=float(g.end.t)))
        if ok:
            out[grp] = sols
    return out


def _gap_at(layouts, name: str, t: float):
    """The gap vehicle `name` is flying at `t` (None on its fixed legs)."""
    for lay in layouts:
        if lay.vehicle.name != name:
            continue
        for g in lay.gaps:
            if (g.kind == "launch" and t <= g.end.t) or (g.kind == "recover" and t >= g.start.t) or \
                    (g.kind == "between" and g.start.t <= t <= g.end.t):
                return g
    return None


def _group_name(group: tuple) -> str:
    kind, a, b = group
    if kind == "launch":
        return "launch transits"
    if kind == "recover":
        return "recovery transits"
    return f"transits from {'calibration' if a is None else f'pass {a}'} to {'calibration' if b is None else f'pass {b}'}"


def optimise(plan: Plan, spec: SurveySpec, track=None, *, time_weight_w: float = 0.0,
             free_ship: bool | None = None, reshape: bool = False) -> Plan:
    """The least-energy plan with the same measurement legs (and, with a free ship, the shortest survey).

    `reshape` lets a formation transit that no Dubins path can fly clear of the zones be
    reshaped by the formation OCP (`transit_ocp.plan_formation_transit`) instead of keeping its
    planned path; off by default (it costs about a second per transit for a few percent).
    Raises `UserError` naming the vehicle, pass and constraint when the timing cannot be met.
    """
    fleet = spec.fleet
    t_wall = time.perf_counter()
    base_energy = plan_energy_j(plan, fleet)
    work, ship_summary = plan, None
    use_free = free_ship if free_ship is not None else (
        track is not None and getattr(track, "route", None) is not None and spec.ship.speed_mps is not None)
    if use_free:
        from fleetplan.timing.schedule import free_schedule
        try:
            work, ship_summary = free_schedule(plan, spec)
        except UserError as exc:
            # no faster schedule the fleet supports: keep the ship's planned one
            work, ship_summary = plan, {"free": False, "reason": exc.message}
    layouts = plan_layouts(work)
    zones = zones_ne(spec, plan.origin)
    cal_bounds = calibration_shift_bounds(work, layouts, spec)
    t_earliest = min(v.waypoints[0].t for v in plan.vehicles if v.waypoints)
    events: dict[tuple[str, str, str], float] = {}
    # several vehicles converging from unrelated poses (after their calibration circles, say)
    # on their own paths would cross: keep those paths and only re-time them
    rigid, loose = rigid_groups(layouts)
    frozen: set[tuple] = set(loose)
    # a formation transit whose every Dubins candidate crosses a zone: reshape it as a rigid
    # formation OCP (transit_ocp) round the zone instead of keeping the planned path
    reshaped = _reshape_blocked(layouts, fleet, zones, rigid) if reshape else {}
    frozen |= set(reshaped)
    if any(g[1] is None for g in reshaped):
        cal_bounds = None   # a reshaped transit from the calibration keeps its time
    # each vehicle on its own shortest path first; a group that then conflicts flies as the
    # rigid formation, and one that still conflicts keeps its planned path (re-timed)
    individual: set[tuple] = set(rigid)
    tries: dict[tuple, int] = {}   # rounds of lazy ordering spent on each group
    rounds, iterations, solve_s = 0, 0, 0.0
    first_error: UserError | None = None
    last_resort = False
    every_group = {g.group for lay in layouts for g in lay.gaps}

    def keep_all_paths() -> bool:
        """Last resort: every gap on its planned path, only re-timed (separation as planned)."""
        nonlocal last_resort, events
        if last_resort:
            return False
        last_resort = True
        reshaped.clear()
        frozen.update(every_group)
        individual.clear()
        events = {}
        return True

    while True:
        rounds += 1
        if rounds > MAX_ROUNDS and not keep_all_paths():
            raise first_error or UserError("the timing optimiser could not separate the vehicles; plan with "
                                           "--no-optimise", key="fleet.min_separation_m")
        try:
            problem = TimingProblem(layouts, fleet, t_earliest=t_earliest, time_weight_w=time_weight_w,
                                    ordered_events=tuple((a, b, k, dt) for (a, b, k), dt in events.items()),
                                    frozen=frozenset(frozen), zones=zones,
                                    calibration_shift_bounds=cal_bounds,
                                    individual=frozenset(individual))
            result = problem.solve()
        except UserError as exc:
            first_error = first_error or exc
            if last_resort:
                raise first_error from None
            grp = getattr(exc, "group", None)
            if grp is not None and grp not in frozen:
                # our shortest path does not fit where the planner's did: keep the planner's
                frozen.add(grp)
                individual.discard(grp)
                continue
            if individual:
                # own paths cannot all be timed (whole loiter laps, say): fly the formation
                individual.clear()
                continue
            # the lazy orderings cannot all be met: fly those launches (recoveries) on their
            # planned paths, re-timed, and optimise the rest
            kinds = {k for (_, _, k) in events}
            groups = {g.group for lay in layouts for g in lay.gaps if g.kind in kinds} - frozen
            if not groups:
                if keep_all_paths():
                    continue
                raise first_error from None
            frozen |= groups
            events = {key: dt for key, dt in events.items() if key[2] not in kinds}
            continue
        iterations += result.iterations
        solve_s += result.solve_s
        frozen |= problem.frozen            # groups with no path clear of the zones
        sols = tuple(x for x in result.gaps if x.gap.group not in reshaped) + \
            tuple(x for gs in reshaped.values() for x in gs)
        out = assemble_plan(work, layouts, sols, result.extra.get("calibration_shift_s", 0.0))
        outside = groups_outside(out, layouts, zones, frozen)   # loiter circles, mostly
        if outside:
            frozen |= outside
            continue
        found = conflicts(out, fleet.min_separation_m)
        if found:
            # each pair reports its worst approach only: look inside every group on its own paths
            # too, so all of them that conflict are found in this round
            for grp in individual:
                gs = [g for lay in layouts for g in lay.gaps if g.group == grp]
                if gs:
                    for c in conflicts(out, fleet.min_separation_m,
                                       window=(min(g.start.t for g in gs), max(g.end.t for g in gs))):
                        found.append(c)
            found = sorted(found, key=lambda c: c.distance_m)
        if not found:
            break
        added = False
        bumped: set[tuple] = set()
        demoted: set[tuple] = set()   # groups sent from own paths to the formation this round
        for c in found:
            ga, gb = _gap_at(layouts, c.a, c.t), _gap_at(layouts, c.b, c.t)
            live = [g for g in (ga, gb) if g is not None and g.group not in frozen]
            if not live:
                continue
            if ga is not None and gb is not None and ga.group == gb.group and ga.kind in ("launch", "recover") \
                    and tries.get(ga.group, 0) < MAX_ORDER_ROUNDS:
                kind = ga.kind
                bumped.add(ga.group)
                first, second = _order(plan, c.a, c.b, kind)
                key = (first, second, kind)
                now = _event_gap(out, first, second, kind)  # in the solution that conflicted
                need = max(now, 0.0) + (fleet.min_separation_m - c.distance_m + 1.0) / fleet.speed_mps[0]
                if need > events.get(key, 0.0) + 1e-6:
                    events[key] = need
                    added = True
                continue
            # a conflict timing alone cannot order: fly as a rigid formation, else keep the
            # closed-form geometry there
            for g in live:
                if g.group in individual:
                    individual.discard(g.group)
                    demoted.add(g.group)
                elif g.group not in demoted:
                    frozen.add(g.group)
            events = {key: dt for key, dt in events.items()
                      if not any(key[2] == g.kind for g in live if g.kind in ("launch", "recover"))}
            added = True
        for grp in bumped:
            tries[grp] = tries.get(grp, 0) + 1
        if not added:
            if keep_all_paths():
                continue
            c = found[0]
            raise UserError(
                f"{c.a} and {c.b} come within {c.distance_m:.2f} m of each other at t = {c.t:.0f} s "
                f"({_where(layouts, c.a, c.t)}), closer than min_separation_m = {fleet.min_separation_m:g}",
                key="fleet.min_separation_m")
    energy = result.energy_j
    total = {v.name: plan_energy_j(out, fleet)[v.name] for v in out.vehicles}
    solver = {
        "name": "ipopt (casadi opti, expand)",
        "objective": result.objective,
        "objective_terms": "vehicle energy (J)" + (f" + {time_weight_w:g} W x mission span (s)" if time_weight_w else ""),
        "status": result.status,
        "iterations": iterations,
        "solve_s": solve_s,
        "wall_s": time.perf_counter() - t_wall,
        "rounds": rounds,
        "lazy_separation_constraints": len(events),
        "calibration_shift_s": result.extra.get("calibration_shift_s", 0.0),
        "kept_as_planned": [_group_name(g) for g in sorted(frozen - set(reshaped), key=str)],
        "reshaped_round_zones": [_group_name(g) for g in sorted(reshaped, key=str)],
        "energy_j": total,
        "energy_total_j": float(sum(total.values())),
        "energy_gaps_j": energy,
        "closed_form_energy_total_j": float(sum(base_energy.values())),
        "energy_saving": 1.0 - float(sum(total.values())) / max(1e-9, float(sum(base_energy.values()))),
    }
    if ship_summary is not None:
        solver["ship_schedule"] = ship_summary
    shift = float(solver["calibration_shift_s"] or 0.0)
    extra = out.extra
    form = extra.get("formation") if isinstance(extra, dict) else None
    if shift and isinstance(form, dict) and isinstance(form.get("calibration_start_t"), (int, float)):
        extra = {**extra, "formation": {**form, "calibration_start_t": form["calibration_start_t"] + shift}}
        out = replace(out, extra=extra)
    summary = dict(out.summary)
    summary["duration_s"] = float(max(v.waypoints[-1].t for v in out.vehicles) -
                                  min(v.waypoints[0].t for v in out.vehicles))
    summary["optimised"] = True
    summary["timing"] = (f"optimised (IPOPT: {solver['energy_saving'] * 100:.1f}% less energy than the "
                         f"closed-form plan" + (f", survey {ship_summary['survey_shorter_s']:.0f} s shorter"
                                                 if ship_summary and ship_summary.get("free") else "") + ")")
    summary["solver"] = solver
    return replace(out, summary=summary)


def _event_t(plan: Plan, name: str, kind: str) -> float:
    w = plan.vehicle(name).waypoints
    return w[0].t if kind == "launch" else w[-1].t


def _order(plan: Plan, a: str, b: str, kind: str) -> tuple[str, str]:
    """The closed-form plan's order of departure (arrival): one total order, so the lazy
    constraints can never form a cycle."""
    names = [v.name for v in plan.vehicles]
    ka = (_event_t(plan, a, kind), names.index(a))
    kb = (_event_t(plan, b, kind), names.index(b))
    return (a, b) if ka <= kb else (b, a)


def _event_gap(plan: Plan, first: str, second: str, kind: str) -> float:
    return _event_t(plan, second, kind) - _event_t(plan, first, kind)


def _where(layouts, name: str, t: float) -> str:
    for lay in layouts:
        if lay.vehicle.name != name:
            continue
        for g in lay.gaps:
            if g.kind == "launch" and t <= g.end.t or g.kind == "recover" and t >= g.start.t or \
                    g.kind == "between" and g.start.t <= t <= g.end.t:
                return g.describe()
    return f"during {name}'s measurement legs"
